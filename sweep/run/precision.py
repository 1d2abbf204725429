"""Studies that stop when precise: a run that grows in rounds until its answer's intervals
are as narrow as asked (docs/studies.md#studies-that-stop-when-precise).

Two targets, one per run:

* ``[sweep.sample] precision = {quantity, half_width, max_n, min_index}`` (a prefix-stable
  design, random or sobol): round j runs the scenario with ``sweep.sample.n`` = n_j (n,
  2n, 4n, ... up to ``max_n``), then analyses its sensitivity (`sweep.stats.sensitivity`,
  the design's default method); it stops when, in every group (speed, method, ...), every
  total index ST above ``min_index`` has a 95 % interval of half-width <= ``half_width``,
  or at ``max_n``. A group without ST (too few ok samples, a surrogate that does not
  represent the model) is not precise.
* ``[irregularity] precision = {quantity, comparison, half_width, max_realisations}``
  (stochastic realisations): round j runs ``irregularity.n_realisations`` = n_j; it stops
  when the paired difference's 95 % interval (`sweep.run.comparison`, the speed rows) has a
  half-width <= ``half_width`` at every speed, defect set, train and pantograph, or at
  ``max_realisations``.

The rounds are prefixes of one run: sample k and realisation k are the same for any n
(`sweep.study.design.PREFIX_STABLE`, `sweep.irregularity.stochastic.realisation_rng`), and
the case ids are those of a run of ``max_n`` samples or ``max_realisations`` realisations
(the irregularity's dump says ``max_realisations``; a sample's n is not in any id), so each
round resumes the last (`sweep.run.driver.run_sweep` with ``resume``) and computes only its
new cases; a stopped precision run resumes like any run, its finished rounds instant.
``DIR/precision.json`` records the target and every round (n, cases, the widest interval
and where, the decision), and run.json each round's invocation (``precision_round``, ``n``).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pandas as pd

from sweep.errors import ScenarioError
from sweep.io.atomic import write_text_atomic
from sweep.run.store import CASE_COLUMNS

PRECISION_FILE = "precision.json"
# The statistics of cases.parquet a sample's precision may target: its columns from the mean
# to the steady-arm uplift (`sweep.run.store.CASE_COLUMNS`; the target force, the time and the
# bookkeeping are not statistics).
SAMPLE_QUANTITIES = CASE_COLUMNS[CASE_COLUMNS.index("mean_N"): CASE_COLUMNS.index("max_uplift_mm") + 1]
_PAIRS = {"tcud_vs_ideal": ("tcud", "ideal"), "rigid_vs_tcud": ("rigid", "tcud")}


@dataclass(frozen=True)
class Target:
    """What a precision-targeted run aims at: ``kind`` "sample" or "realisations", the key
    its rounds set (``key``) from ``start`` up to ``maximum``, the ``quantity`` and the
    ``half_width`` its intervals must reach."""

    kind: str
    key: str
    start: int
    maximum: int
    quantity: str
    half_width: float
    min_index: float = 0.0
    comparison: str = ""

    def rounds(self) -> list[int]:
        """n of every round: start, 2 start, ... up to maximum (the last capped at it)."""
        out = [self.start]
        while out[-1] < self.maximum:
            out.append(min(2 * out[-1], self.maximum))
        return out

    def describe(self) -> dict[str, Any]:
        out = {"kind": self.kind, "key": self.key, "start": self.start, "max": self.maximum,
               "quantity": self.quantity, "half_width": self.half_width}
        if self.kind == "sample":
            out["min_index"] = self.min_index
        else:
            out["comparison"] = self.comparison
        return out


def precision_target(scn) -> Target | None:
    """The scenario's precision target (None without one), checked: ScenarioError naming
    the key for a quantity the run does not have, two targets, a sample paired with too few
    realisations for its largest round, a comparison whose methods the sweep lacks."""
    sample = scn.sweep.sample
    sp = sample.precision if sample is not None else None
    rp = scn.irregularity.precision
    if sp is not None and rp is not None:
        raise ScenarioError(scn.path, "irregularity.precision", "a table",
                            "one precision target per run: [sweep.sample] precision is set too")
    if sp is not None:
        if sp.quantity not in SAMPLE_QUANTITIES:
            raise ScenarioError(scn.path, "sweep.sample.precision.quantity", sp.quantity,
                                f"a statistic of cases.parquet: one of {', '.join(SAMPLE_QUANTITIES)}")
        if sample.pair_with_realisations:
            n_real = scn.irregularity.n_realisations if scn.irregularity.source == "stochastic" else 1
            if n_real < sp.max_n:
                raise ScenarioError(scn.path, "sweep.sample.precision.max_n", sp.max_n,
                                    f"at most irregularity.n_realisations = {n_real}: the sample is paired with the "
                                    "realisations, and its largest round needs one per sample")
        return Target("sample", "sweep.sample.n", sample.n, sp.max_n, sp.quantity, sp.half_width, sp.min_index)
    if rp is not None:
        a, b = _PAIRS[rp.comparison]
        missing = [m for m in (a, b) if m not in scn.sweep.methods]
        if missing:
            raise ScenarioError(scn.path, "irregularity.precision.comparison", rp.comparison,
                                f"a comparison of the sweep's methods ({', '.join(scn.sweep.methods)}): "
                                f"{rp.comparison} needs {' and '.join(missing)} in sweep.methods")
        return Target("realisations", "irregularity.n_realisations", scn.irregularity.n_realisations,
                      rp.max_realisations, rp.quantity, rp.half_width, comparison=rp.comparison)
    return None


@dataclass(frozen=True)
class Widest:
    """A round's widest interval that matters: its half-width (inf where a group has no
    interval at all), where it is, and how many intervals were checked."""

    half_width: float
    where: str
    n_checked: int


def widest_sample(out_dir: Path, target: Target, seed: int = 0, n_resamples: int = 200) -> Widest:
    """The widest 95 % half-width of the total indices above ``target.min_index`` over the
    groups of the run's sensitivity analysis (`sweep.stats.sensitivity`); a group with no
    ST is inf (the note says why)."""
    from sweep.stats.sensitivity import GROUP_COLUMNS, grid_keys, group_label, load_study_run, sensitivity_analysis

    cases, study, _ = load_study_run(out_dir)
    res = sensitivity_analysis(cases, study, [target.quantity], seed=seed, n_resamples=n_resamples)
    cols = [c for c in (*GROUP_COLUMNS, *grid_keys(study)) if c in cases.columns]
    st = res.table[res.table["measure"] == "ST"]
    shown = [c for c in cols if c in ("speed_kmh", "method") or cases[c].nunique(dropna=False) > 1]
    worst, where, n = 0.0, "", 0
    for gkey, _ in cases.groupby(cols, dropna=False, sort=True):
        key = dict(zip(cols, gkey if isinstance(gkey, tuple) else (gkey,)))
        rows = st[np.logical_and.reduce([st[c] == v for c, v in key.items()])] if len(st) else st
        label = group_label(key, shown)
        if rows.empty:
            why = next((x["text"].split(": ", 1)[-1] for x in res.notes
                        if all(x.get(c) == v for c, v in key.items())), "no total indices")
            return Widest(math.inf, f"{label}: {why}", n)
        big = rows[rows["value"] > target.min_index]
        half = ((big["ci_high"] - big["ci_low"]) / 2).to_numpy(float)
        n += len(half)
        if len(half) and not np.all(np.isfinite(half)):
            return Widest(math.inf, f"{label}: an interval that is not finite", n)
        if len(half) and half.max() > worst:
            j = int(np.argmax(half))
            worst, where = float(half[j]), f"{label}: {big['parameter'].iloc[j]}"
    return Widest(worst, where, n)


def widest_realisations(out_dir: Path, target: Target) -> Widest:
    """The widest 95 % half-width of the paired difference ``target.quantity`` of
    ``target.comparison`` over the speed rows of comparison.parquet (inf where an interval
    is NaN: fewer than 2 pairs ok)."""
    comp = pd.read_parquet(Path(out_dir) / "comparison.parquet")
    rows = comp[(comp["level"] == "speed") & (comp["comparison"] == target.comparison)
                & (comp["quantity"] == target.quantity)]
    if rows.empty:
        return Widest(math.inf, f"no {target.comparison} rows of {target.quantity}", 0)
    half = ((rows["ci95_high"] - rows["ci95_low"]) / 2).to_numpy(float)
    half = np.where(np.isfinite(half), half, math.inf)
    j = int(np.argmax(half))
    r = rows.iloc[j]
    where = f"speed {float(r['speed_kmh']):g}" + ("" if r["defect_set"] == "none" else f", defect set {r['defect_set']}")
    return Widest(float(half[j]), where, len(half))


def run_precise(scenario_path: str | Path, out_dir: str | Path, target: Target,
                on_round: Callable[[dict[str, Any]], None] | None = None, resume: bool = False,
                overwrite: bool = False, accept_code_change: bool = False, **run_kw: Any):
    """Run ``target``'s rounds (module docstring) with `run_sweep`; ``on_round(record)``
    after each round's decision. Returns ``(the last round's RunSummary, the rounds)``."""
    from sweep.run.driver import run_sweep

    out_dir = Path(out_dir)
    rounds: list[dict[str, Any]] = []
    summary = None
    for j, n in enumerate(target.rounds()):
        first = j == 0
        summary = run_sweep(scenario_path, out_dir, resume=resume or not first, overwrite=overwrite and first,
                            accept_code_change=accept_code_change and first, overrides={target.key: n},
                            invocation={"precision_round": j + 1, target.key: n}, **run_kw)
        widest = widest_sample(out_dir, target) if target.kind == "sample" else widest_realisations(out_dir, target)
        precise = widest.half_width <= target.half_width
        last = n >= target.maximum
        decision = "precise" if precise else ("stopped at the maximum" if last else "continue")
        record = {"round": j + 1, "n": n, "cases": summary.n_cases, "computed": summary.n_computed,
                  "widest_half_width": widest.half_width if math.isfinite(widest.half_width) else None,
                  "where": widest.where, "intervals_checked": widest.n_checked, "decision": decision}
        rounds.append(record)
        write_text_atomic(out_dir / PRECISION_FILE,
                          json.dumps({"target": target.describe(), "rounds": rounds}, indent=2) + "\n")
        if on_round is not None:
            on_round(record)
        if precise or last:
            break
    return summary, rounds


def round_line(target: Target, r: dict[str, Any]) -> str:
    """One line of a round for the terminal."""
    what = "total index" if target.kind == "sample" else f"{target.quantity} ({target.comparison})"
    width = "none (not every group has one)" if r["widest_half_width"] is None else f"±{r['widest_half_width']:.3g}"
    nxt = {"continue": f"continue with {target.key} = {min(2 * r['n'], target.maximum)}",
           "precise": "precise: stop", "stopped at the maximum": f"stop at the maximum ({target.maximum})"}
    at = f" at {r['where']}" if r["where"] else ""
    return (f"round {r['round']}: {target.key} = {r['n']} ({r['cases']} cases, {r['computed']} computed now); "
            f"widest {what} interval {width}{at}; target ±{target.half_width:g}: {nxt[r['decision']]}")
