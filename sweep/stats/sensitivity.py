"""Global sensitivity of a run with a sampled design (``[sweep.sample]``): Sobol indices
(Saltelli's estimator on a Saltelli design, or those of a polynomial chaos expansion fitted to
any design, `sweep.stats.pce`), Morris elementary effects (Morris design), and for every
design Spearman rank correlations and standardised regression coefficients.

Input: the cases table of `pantosweep run` (``DIR/cases.parquet``) and the ``study`` block
of its provenance::

    study = {"keys": [...], "grid": {KEY: [values]}, "n_points": int,
             "sample": None | {"design": "random"|"lhs"|"sobol"|"saltelli"|"morris", "n", "seed",
                               "n_points", "names": [sampled keys, design column order],
                               "parameters": {KEY: {...}}, "second_order": bool, "levels": int, ...}}

Every sampled and gridded key is a column of the cases table, named by its dotted key;
``sample`` is the design's sample index k (0 .. n_points - 1).

Groups. The indices are computed per group of rows with the same speed_kmh, method,
defect_set, pantograph_positions_m, pantograph and value of each grid key (a sample crossed
with a grid is analysed per grid point). Within a group the output of sample k is

    Y[k] = mean of the quantity over the rows of sample k with status "ok" (and a finite value),

i.e. the mean over that sample's realisations (one row when the design is paired with the
realisations), where every one of its rows is ok: a sample with fewer ok realisations than
planned (its rows in the group) has no Y and a note (``incomplete_samples``), since the mean
of the ok ones alone is another quantity. Saltelli and Morris need every design point: a
group where a sample has no Y gets no S1/ST (mu_star/sigma) rows but a note
(`SensitivityResult.notes`); its correlation measures are computed on the samples that
have one.

Method (``method``): ``saltelli``, ``morris``, ``pce`` or ``correlation`` (`METHODS`); the
default follows the design (`DEFAULT_METHOD`): saltelli and morris for theirs, pce for random,
lhs and sobol. ``saltelli`` and ``morris`` need their own design (`InputError` else); pce and
correlation take any. Every method adds the correlation measures (correlation has only them).

Measures (column ``measure``) and their intervals (``ci_low``, ``ci_high`` at ``conf_level``):

* ``S1``, ``ST`` (saltelli): `SALib.analyze.sobol.analyze`; SALib's ``S1_conf``/``ST_conf``
  is the half-width z·sd of ``num_resamples`` bootstrap replicates (resampling the N base
  rows), so the interval is value ± conf (a normal-approximation bootstrap interval).
* ``S1``, ``ST`` (pce): the indices of a sparse PCE of Y on the ok samples' parameters
  (`sweep.stats.pce.pce_sobol`: LARS, degree and terms by corrected leave-one-out error), its
  leave-one-out ``q2`` and total ``degree`` in their columns (NaN on the other rows); interval:
  percentile bootstrap, each of ``n_resamples`` resamples of the samples refitted. A group whose
  Q² is below `PCE_MIN_Q2` gets no S1/ST rows but a note (``low_q2``). The PCE's inputs are
  distributed as their marginals in the provenance (``study.sample.parameters``); a relative
  marginal is one of factors on the key's own value, which the run does not record: its column
  is divided by the group's own value, estimated as the column's mean over the factor
  distribution's (over the mean of the level quantiles on a Morris design), and a note
  (``relative_scale``) says so. The estimate is exact up to the sample's mean: O(1/n) for lhs
  and sobol, O(sd/√n) for random.
* ``mu_star`` (morris): `SALib.analyze.morris.analyze`; the interval is mu_star ±
  ``mu_star_conf`` (z · sd of bootstrap replicates of the elementary effects).
  ``sigma``: the standard deviation of the elementary effects, no interval (NaN).
* ``spearman`` (every design): `scipy.stats.spearmanr` of Y against each parameter over the
  samples used; interval by the Fisher z transform with the Bonett-Wright (2000) standard
  error for a rank correlation, sqrt((1 + r²/2) / (n - 3)): tanh(atanh(r) ± z·se).
* ``src`` (every design): standardised regression coefficients, least squares of z-scored Y
  on the z-scored parameters (all at once, no intercept needed); interval: percentile
  bootstrap over ``n_resamples`` resamples of the samples (with replacement, each resample
  z-scored anew), seeded.

Correlation measures assume independent samples; on a Saltelli or Morris design (whose
points share coordinates by construction) they are descriptive, their intervals approximate;
so are a PCE's Q² and bootstrap there.

Everything is deterministic given ``seed``: each group draws from its own stream,
``SeedSequence([seed, crc32(group)])``, so a group's numbers do not depend on the others
(the PCE's bootstrap draws from its first spawned child, so the SRC's intervals are those
without it).
"""

from __future__ import annotations

import warnings
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import numpy as np
import pandas as pd
from scipy import stats as sps

from sweep.errors import InputError
from sweep.io.parquet import read_provenance
from sweep.io.run_files import missing_tables
from sweep.stats import pce

# The group columns of the cases table (then the grid keys, in the study's order).
GROUP_COLUMNS = ("speed_kmh", "method", "defect_set", "pantograph_positions_m", "pantograph")
# The output table: quantity, GROUP_COLUMNS, <grid keys...>, then RESULT_COLUMNS.
RESULT_COLUMNS = ("parameter", "measure", "value", "ci_low", "ci_high", "n_samples", "design", "q2", "degree")
DEFAULT_QUANTITIES = ("std_N", "max_N")
DEFAULT_RESAMPLES = 500
DESIGNS = ("random", "lhs", "sobol", "saltelli", "morris")
METHODS = ("saltelli", "morris", "pce", "correlation")
DEFAULT_METHOD = {"saltelli": "saltelli", "morris": "morris", "random": "pce", "lhs": "pce", "sobol": "pce"}
PCE_MIN_Q2 = pce.PCE_MIN_Q2
# Measures per method (its own, before the correlation measures every method adds), and the
# measures parameters are ranked by, the first a group has (`rank_measure`).
PRIMARY_MEASURES = {"saltelli": ("S1", "ST"), "morris": ("mu_star", "sigma"), "pce": ("S1", "ST")}
CORRELATION_MEASURES = ("spearman", "src")
RANK_MEASURES = ("ST", "mu_star", "spearman")  # spearman by its absolute value
# Numeric columns of cases.parquet that are bookkeeping, not a quantity to analyse.
NOT_QUANTITIES = ("point", "sample", "realisation", "seed", "pantograph", "pantograph_offset_m", "speed_kmh")
_NEEDS_EVERY_SAMPLE = {"saltelli": "Sobol indices need every sample",
                       "morris": "Morris elementary effects need every sample"}
_NO_DESIGN = "the run has no [sweep.sample] design; pantosweep sensitivity needs one"
_OWN_DESIGN = {"saltelli": "Saltelli's estimator reads the rows A, B and AB_i of its base samples",
               "morris": "the elementary effects are the steps of its trajectories"}


@dataclass
class SensitivityResult:
    """The index table and the notes on groups that could not be (fully) analysed: each
    note a dict with ``quantity``, the group columns, ``n_failed``, ``n_samples``,
    ``reason`` and ``text`` (one line: "speed 300, tcud: 3 of 160 samples failed; Sobol
    indices need every sample")."""

    table: pd.DataFrame
    notes: list[dict[str, Any]] = field(default_factory=list)
    method: str = ""  # the method used (`METHODS`)

    def note_lines(self) -> list[str]:
        """The notes' texts, each once, with the quantities it applies to when not all."""
        quantities = list(dict.fromkeys(self.table["quantity"])) if not self.table.empty else []
        by_text: dict[str, list[str]] = {}
        for n in self.notes:
            by_text.setdefault(n["text"], []).append(n["quantity"])
        all_q = set(quantities) | {n["quantity"] for n in self.notes}
        return [t if set(q) == all_q else f"{', '.join(dict.fromkeys(q))}: {t}" for t, q in by_text.items()]


# -- reading a run ----------------------------------------------------------------------------------------


def sampled_design(study: Any) -> dict[str, Any] | None:
    """The ``sample`` block of a provenance's ``study`` (None when there is none)."""
    if not isinstance(study, dict):
        return None
    s = study.get("sample")
    return s if isinstance(s, dict) and s.get("names") else None


def grid_keys(study: dict[str, Any]) -> list[str]:
    grid = study.get("grid") or {}
    return list(grid) if isinstance(grid, dict) else []


def load_study_run(run_dir: str | Path) -> tuple[pd.DataFrame, dict[str, Any], Path]:
    """``(cases, study, cases_path)`` of a run directory with a sampled design;
    `InputError` (naming the file) when there is no readable cases.parquet or no design."""
    run_dir = Path(run_dir)
    path = run_dir / "cases.parquet"
    if not run_dir.is_dir():
        raise InputError(f"{run_dir}: not a directory; expected the output directory of `pantosweep run`")
    if not path.is_file():
        raise InputError(missing_tables(run_dir))
    try:
        meta = read_provenance(path) or {}
        cases = pd.read_parquet(path)
    except Exception as err:  # noqa: BLE001 - any read failure is the user's file
        raise InputError(f"{path}: not a readable Parquet table ({type(err).__name__}: {err})") from err
    study = meta.get("study") if isinstance(meta, dict) else None
    if sampled_design(study) is None:
        raise InputError(f"{path}: {_NO_DESIGN}")
    return cases, study, path


def analyse_run(run_dir: str | Path, quantities: Iterable[str] = DEFAULT_QUANTITIES, seed: int = 0,
                n_resamples: int = DEFAULT_RESAMPLES, conf_level: float = 0.95,
                method: str | None = None) -> pd.DataFrame:
    """`sensitivity_table` of ``run_dir/cases.parquet`` and its provenance's study (the
    notes in ``.attrs["notes"]``). `InputError` when the file is missing or the run has no
    sampled design."""
    cases, study, path = load_study_run(run_dir)
    return sensitivity_table(cases, study, quantities, seed=seed, n_resamples=n_resamples,
                             conf_level=conf_level, source=str(path), method=method)


def analysis_method(design: str, method: str | None = None) -> str:
    """The method for a design: ``method``, or the design's default (`DEFAULT_METHOD`);
    `InputError` for an unknown one, or saltelli (morris) on another design."""
    if method is None:
        return DEFAULT_METHOD[design]
    if method not in METHODS:
        raise InputError(f"method {method!r}: expected one of {', '.join(METHODS)}")
    if method in _OWN_DESIGN and design != method:
        raise InputError(f"method {method!r} needs a {method} design ({_OWN_DESIGN[method]}); the run's design is "
                         f"{design!r}: use pce or correlation")
    return method


# -- the analysis -----------------------------------------------------------------------------------------


def quantity_columns(cases: pd.DataFrame, study: dict[str, Any]) -> list[str]:
    """The numeric columns of ``cases`` that can be analysed (statistics, not the design's
    parameters or bookkeeping)."""
    skip = set(NOT_QUANTITIES) | set(study.get("keys") or ()) | set(grid_keys(study)) \
        | set((sampled_design(study) or {}).get("names") or ())
    return [c for c in cases.columns if c not in skip and pd.api.types.is_numeric_dtype(cases[c])
            and not pd.api.types.is_bool_dtype(cases[c])]


def check_quantities(cases: pd.DataFrame, study: dict[str, Any], quantities: Iterable[str],
                     source: str = "cases.parquet", option: str = "quantity") -> list[str]:
    """``quantities`` as a list; `InputError` naming the valid columns for one that is not
    a numeric statistic of ``cases``."""
    qs = list(dict.fromkeys(quantities))
    if not qs:
        raise InputError(f"{option}: no quantity given")
    valid = quantity_columns(cases, study)
    for q in qs:
        if q not in valid:
            raise InputError(f"{option} {q!r}: not a numeric column of {source}; valid: {', '.join(valid)}")
    return qs


def _prepare(cases: pd.DataFrame, study: dict[str, Any], source: str) -> tuple[pd.DataFrame, list[str]]:
    design = sampled_design(study)
    if design is None:
        raise InputError(f"{source}: {_NO_DESIGN}")
    if design.get("design") not in DESIGNS:
        raise InputError(f"{source}: study.sample.design = {design.get('design')!r}: expected one of "
                         f"{', '.join(DESIGNS)}")
    cases = cases.copy()
    defaults = {"defect_set": "none", "pantograph_positions_m": "0", "pantograph": 0}  # runs before those
    for c, v in defaults.items():
        if c not in cases.columns:
            cases[c] = v
    grid = grid_keys(study)
    need = ["speed_kmh", "method", "status", "sample", *grid, *design["names"]]
    missing = [c for c in need if c not in cases.columns]
    if missing:
        raise InputError(f"{source}: lacks the columns {missing} of its study design")
    cases["speed_kmh"] = cases["speed_kmh"].astype(float)
    cases["sample"] = cases["sample"].astype("int64")
    return cases, [*GROUP_COLUMNS, *grid]


def _group_seed(seed: int, key: dict[str, Any]) -> np.random.SeedSequence:
    text = "|".join(f"{k}={v}" for k, v in key.items())
    return np.random.SeedSequence([int(seed) & 0xFFFFFFFF, zlib.crc32(text.encode())])


def _varying(cases: pd.DataFrame, columns: list[str]) -> list[str]:
    """speed and method always, the other group columns where the run has several values."""
    return [c for c in columns if c in ("speed_kmh", "method") or cases[c].nunique(dropna=False) > 1]


def group_label(key: dict[str, Any], shown: Iterable[str]) -> str:
    """``speed 300, tcud`` (and ``defect set X``, ``train 0,20 m``, ``pantograph 1``,
    ``KEY=value`` for the group columns in ``shown``)."""
    parts = []
    for c in shown:
        v = key[c]
        if c == "speed_kmh":
            parts.append(f"speed {float(v):g}")
        elif c == "method":
            parts.append(str(v))
        elif c == "defect_set":
            parts.append(f"defect set {v}")
        elif c == "pantograph_positions_m":
            parts.append(f"train {v} m")
        elif c == "pantograph":
            parts.append(f"pantograph {v}")
        else:
            parts.append(f"{c}={v:g}" if isinstance(v, (float, np.floating)) else f"{c}={v}")
    return ", ".join(parts)


def per_sample(cases: pd.DataFrame, study: dict[str, Any], quantity: str) -> pd.DataFrame:
    """One row per group and sample: the group columns, ``sample``, the sampled parameters
    and ``y`` = the mean of ``quantity`` over the sample's rows (NaN unless every one is ok),
    ``n_ok`` the number of ok rows, ``n_rows`` of rows."""
    cases, group_cols = _prepare(cases, study, "cases")
    names = list(sampled_design(study)["names"])
    return _per_sample(cases, group_cols, names, quantity)


def _per_sample(cases: pd.DataFrame, group_cols: list[str], names: list[str], quantity: str) -> pd.DataFrame:
    keys = [*group_cols, "sample"]
    value = pd.to_numeric(cases[quantity], errors="coerce").astype(float)
    good = (cases["status"] == "ok") & np.isfinite(value)
    base = cases[keys + names].groupby(keys, dropna=False, sort=True).first()  # parameters: every row of k
    y = value.where(good).groupby([cases[k] for k in keys], dropna=False, sort=True).agg(["mean", "count", "size"])
    out = base.join(y.rename(columns={"mean": "y", "count": "n_ok", "size": "n_rows"})).reset_index()
    out["n_ok"] = out["n_ok"].fillna(0).astype(int)
    out["n_rows"] = out["n_rows"].fillna(0).astype(int)
    # A sample is its realisations' mean only where every one of them is ok: the mean of the
    # ok ones alone is another quantity (a sample with 3 of 4 realisations failed would enter
    # as one realisation), so an incomplete sample has no y and is left out, with a note.
    out.loc[out["n_ok"] < out["n_rows"], "y"] = np.nan
    return out


def _rows(meta: dict[str, Any], names: list[str], measure: str, value, low, high, n: int) -> list[dict[str, Any]]:
    value, low, high = (np.broadcast_to(np.asarray(a, dtype=float), (len(names),)) for a in (value, low, high))
    return [meta | {"parameter": p, "measure": measure, "value": float(v), "ci_low": float(lo),
                    "ci_high": float(hi), "n_samples": int(n)} for p, v, lo, hi in zip(names, value, low, high)]


def _unit_problem(names: list[str]) -> dict[str, Any]:
    return {"num_vars": len(names), "names": list(names), "bounds": [[0.0, 1.0]] * len(names)}


def _sobol(y: np.ndarray, names: list[str], design: dict[str, Any], n_resamples: int, conf_level: float,
           seed: int) -> dict[str, np.ndarray]:
    from SALib.analyze import sobol

    second = bool(design.get("second_order", True))
    d = len(names)
    per_base = 2 * d + 2 if second else d + 2
    if y.size % per_base:
        raise InputError(f"saltelli design: {y.size} samples is not a multiple of {per_base} (N(2D+2) with "
                         f"second_order, else N(D+2), D = {d})")
    si = sobol.analyze(_unit_problem(names), y, calc_second_order=second, num_resamples=n_resamples,
                       conf_level=conf_level, seed=seed)
    return {k: np.asarray(si[k], dtype=float) for k in ("S1", "S1_conf", "ST", "ST_conf")}


def _morris(x: np.ndarray, y: np.ndarray, names: list[str], design: dict[str, Any], n_resamples: int,
            conf_level: float, seed: int) -> dict[str, np.ndarray]:
    from SALib.analyze import morris

    d = len(names)
    if y.size % (d + 1):
        raise InputError(f"morris design: {y.size} samples is not a multiple of D + 1 = {d + 1}")
    # X holds the parameters' actual values (in sample order), not the unit-cube design:
    # SALib finds the variable a trajectory step changed, and its direction, from the sign
    # of the difference of consecutive rows only, and divides the output change by the
    # unit-cube step delta = levels / (2 (levels - 1)) it computes from num_levels (not by
    # the step in X), so any strictly increasing map of the unit design (the marginals'
    # inverse CDFs) gives the same elementary effects: dY per unit-cube step.
    si = morris.analyze(_unit_problem(names), x, y, num_resamples=n_resamples, conf_level=conf_level,
                        num_levels=int(design.get("levels", 4)), seed=seed)
    return {k: np.asarray(np.ma.filled(np.ma.asarray(si[k], dtype=float), np.nan), dtype=float)
            for k in ("mu_star", "mu_star_conf", "sigma")}


def spearman_ci(x: np.ndarray, y: np.ndarray, conf_level: float) -> tuple[float, float, float]:
    """Spearman's r of ``x``, ``y`` and its Fisher-z interval (Bonett-Wright standard
    error sqrt((1 + r²/2)/(n - 3)))."""
    n = y.size
    if np.ptp(x) == 0 or np.ptp(y) == 0:
        return np.nan, np.nan, np.nan
    r = float(sps.spearmanr(x, y).statistic)
    zc = sps.norm.ppf(0.5 + conf_level / 2)
    se = np.sqrt((1 + r * r / 2) / (n - 3))
    with np.errstate(divide="ignore"):
        z = np.arctanh(np.clip(r, -1.0, 1.0))
    return r, float(np.tanh(z - zc * se)), float(np.tanh(z + zc * se))


def _src(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Standardised regression coefficients (NaN for a constant parameter)."""
    sx, sy = x.std(axis=0), y.std()
    out = np.full(x.shape[1], np.nan)
    live = sx > 0
    if sy == 0 or not live.any():
        return out
    xz = (x[:, live] - x[:, live].mean(axis=0)) / sx[live]
    out[live] = np.linalg.lstsq(xz, (y - y.mean()) / sy, rcond=None)[0]
    return out


def src_ci(x: np.ndarray, y: np.ndarray, conf_level: float, n_resamples: int,
           rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """SRCs of ``y`` on the columns of ``x`` and their percentile bootstrap interval."""
    value = _src(x, y)
    n = y.size
    boot = np.empty((n_resamples, x.shape[1]))
    for b in range(n_resamples):
        idx = rng.integers(0, n, n)
        boot[b] = _src(x[idx], y[idx])
    alpha = 1 - conf_level
    if n_resamples < 2 or np.isnan(boot).all():
        return value, np.full_like(value, np.nan), np.full_like(value, np.nan)
    with warnings.catch_warnings():  # a parameter with no finite replicate: NaN interval
        warnings.simplefilter("ignore", RuntimeWarning)
        low, high = np.nanquantile(boot, [alpha / 2, 1 - alpha / 2], axis=0)
    return value, low, high


def sensitivity_analysis(cases: pd.DataFrame, study: dict[str, Any], quantities: Iterable[str] = DEFAULT_QUANTITIES,
                         seed: int = 0, n_resamples: int = DEFAULT_RESAMPLES, conf_level: float = 0.95,
                         source: str = "cases.parquet", method: str | None = None) -> SensitivityResult:
    """The index table (columns `output_columns`) and notes; see the module docstring.
    ``method``: one of `METHODS` (None: the design's default)."""
    if not 0 < conf_level < 1:
        raise InputError(f"conf_level {conf_level!r}: expected a number between 0 and 1")
    if int(n_resamples) < 1:
        raise InputError(f"n_resamples {n_resamples!r}: expected a positive integer")
    n_resamples = int(n_resamples)
    cases, group_cols = _prepare(cases, study, source)
    qs = check_quantities(cases, study, quantities, source)
    design = sampled_design(study)
    kind = design["design"]
    analysis = analysis_method(kind, method)
    names = list(design["names"])
    d = len(names)
    marginals = _pce_marginals(design, names, source) if analysis == "pce" else []
    n_points = int(design.get("n_points") or study.get("n_points") or cases["sample"].max() + 1)
    shown = _varying(cases, group_cols)
    rows: list[dict[str, Any]] = []
    notes: list[dict[str, Any]] = []
    for q in qs:
        ps = _per_sample(cases, group_cols, names, q)
        for gkey, g in ps.groupby(group_cols, dropna=False, sort=True):
            key = dict(zip(group_cols, gkey if isinstance(gkey, tuple) else (gkey,)))
            meta = {"quantity": q} | key | {"design": kind}
            label = group_label(key, shown)
            ss = _group_seed(seed, key)
            salib_seed = int(ss.generate_state(1)[0])
            rng = np.random.default_rng(ss)
            pce_rng = np.random.default_rng(ss.spawn(1)[0])
            g = g.set_index("sample").reindex(range(n_points))
            ok = g["y"].notna().to_numpy()
            n_ok = int(ok.sum())

            def note(reason: str, text: str, n_failed: int = 0) -> None:
                notes.append({"quantity": q, **key, "n_failed": n_failed, "n_samples": n_points,
                              "reason": reason, "text": f"{label}: {text}"})

            partial = g[(g["n_ok"] > 0) & (g["n_ok"] < g["n_rows"])]
            if len(partial):
                worst = partial.iloc[int(np.argmin(partial["n_ok"].to_numpy() / partial["n_rows"].to_numpy()))]
                note("incomplete_samples", f"{len(partial)} of {n_points} samples have fewer ok realisations than "
                     f"planned (as few as {int(worst['n_ok'])} of {int(worst['n_rows'])}, sample "
                     f"{int(worst.name)}); they are left out of the indices (a mean over the ok realisations alone "
                     "is not the sample's output)", len(partial))

            y_ok = g["y"].to_numpy(float)[ok]
            if n_ok and np.ptp(y_ok) == 0:
                note("constant", f"{q} is the same ({y_ok[0]:g}) in every ok sample; no sensitivity to measure",
                     n_points - n_ok)
                continue
            if analysis in _NEEDS_EVERY_SAMPLE:
                if n_ok < n_points:
                    k = n_points - n_ok
                    note("failed_samples", f"{k} of {n_points} samples failed; {_NEEDS_EVERY_SAMPLE[analysis]}", k)
                else:
                    y = g["y"].to_numpy(float)
                    if analysis == "saltelli":
                        si = _sobol(y, names, design, n_resamples, conf_level, salib_seed)
                        for m in ("S1", "ST"):
                            v, c = si[m], si[f"{m}_conf"]
                            rows += _rows(meta, names, m, v, v - c, v + c, n_points)
                    else:
                        x = g[names].to_numpy(float)
                        mi = _morris(x, y, names, design, n_resamples, conf_level, salib_seed)
                        v, c = mi["mu_star"], mi["mu_star_conf"]
                        rows += _rows(meta, names, "mu_star", v, v - c, v + c, n_points)
                        rows += _rows(meta, names, "sigma", mi["sigma"], np.nan, np.nan, n_points)
            measures = "the PCE and the correlation measures" if analysis == "pce" else "the correlation measures"
            if n_ok < max(4, d + 2):
                note("too_few", f"{n_ok} of {n_points} samples ok; {measures} need at least "
                     f"{max(4, d + 2)}", n_points - n_ok)
                continue
            if analysis not in _NEEDS_EVERY_SAMPLE and n_ok < n_points:
                k = n_points - n_ok
                note("failed_samples", f"{k} of {n_points} samples failed; {measures} use the "
                     f"{n_ok} ok samples", k)
            x = g[names].to_numpy(float)[ok]
            if analysis == "pce":
                pce_rows, pce_notes = _pce_rows(x, y_ok, names, marginals, kind, design, meta, n_resamples,
                                                conf_level, pce_rng)
                rows += pce_rows
                for reason, text, labelled in pce_notes:
                    if labelled:
                        note(reason, text)
                    else:  # the same line for every group
                        notes.append({"quantity": q, **key, "n_failed": 0, "n_samples": n_points, "reason": reason,
                                      "text": text})
            sp = np.array([spearman_ci(x[:, j], y_ok, conf_level) for j in range(d)]).reshape(d, 3)
            rows += _rows(meta, names, "spearman", sp[:, 0], sp[:, 1], sp[:, 2], n_ok)
            rows += _rows(meta, names, "src", *src_ci(x, y_ok, conf_level, n_resamples, rng), n_ok)
        rows += _irregularity_shares(cases, study, group_cols, q, kind, shown, seed, n_resamples, conf_level, notes)
    columns = output_columns(study)
    table = pd.DataFrame(rows, columns=columns)
    if not rows:
        table = table.astype({"value": float, "ci_low": float, "ci_high": float, "n_samples": "int64"})
    table = table.astype({"q2": float, "degree": "Int64"})
    return SensitivityResult(table, notes, analysis)


def _pce_marginals(design: dict[str, Any], names: list[str], source: str) -> list[tuple[str, dict[str, Any], bool]]:
    """(distribution, params, relative) of each sampled key, from the provenance."""
    params = design.get("parameters") or {}
    out = []
    for k in names:
        m = params.get(k)
        if not isinstance(m, dict) or m.get("distribution") not in pce.DISTRIBUTIONS:
            raise InputError(f"{source}: study.sample.parameters has no distribution for {k!r}; the PCE needs "
                             "each input's marginal")
        dist = m["distribution"]
        out.append((dist, {p: m[p] for p in pce.DISTRIBUTIONS[dist]}, bool(m.get("relative"))))
    return out


def _pce_rows(x: np.ndarray, y: np.ndarray, names: list[str], marginals: list[tuple[str, dict[str, Any], bool]],
              kind: str, design: dict[str, Any], meta: dict[str, Any], n_resamples: int, conf_level: float,
              rng: np.random.Generator) -> tuple[list[dict[str, Any]], list[tuple[str, str, bool]]]:
    """The S1 and ST rows of a group's PCE (none below `PCE_MIN_Q2`) and its notes
    ``(reason, text, labelled)`` (labelled: to be prefixed with the group's label)."""
    notes: list[tuple[str, str, bool]] = []
    x = x.copy()
    relative = [j for j, m in enumerate(marginals) if m[2]]
    levels = int(design.get("levels", 4)) if kind == "morris" else None
    for j in relative:  # the factors: the column over the group's own value (see the module docstring)
        x[:, j] /= pce.own_value(x[:, j], *marginals[j][:2], levels=levels)
    if relative:
        notes.append(("relative_scale", f"{', '.join(names[j] for j in relative)}: relative marginals; the PCE "
                      "divides each column by the key's own value, which the run does not record, estimated as the "
                      "column's mean over the factor distribution's", False))
    try:
        fit = pce.pce_sobol(x, y, [m[:2] for m in marginals], n_resamples, conf_level, rng)
    except pce.OT_ERRORS as err:  # OpenTURNS' errors (a degenerate design)
        notes.append(("pce_failed", f"the PCE could not be fitted (OpenTURNS: {str(err).splitlines()[0][:200]})",
                      True))
        return [], notes
    if fit is None:
        notes.append(("pce_unsupported", "the samples support no PCE (a parameter takes a single value, or there are "
                      f"no more samples than the {len(names) + 1} terms of degree 1)", True))
        return [], notes
    if not fit.q2 >= PCE_MIN_Q2:
        notes.append(("low_q2", f"the surrogate does not represent the model: Q² = {fit.q2:.3g} < {PCE_MIN_Q2:g} "
                      f"(PCE of degree {fit.degree}, {y.size} samples); no PCE indices", True))
        return [], notes
    meta = meta | {"q2": fit.q2, "degree": fit.degree}
    return (_rows(meta, names, "S1", fit.s1, fit.s1_low, fit.s1_high, y.size)
            + _rows(meta, names, "ST", fit.st, fit.st_low, fit.st_high, y.size)), notes


def _irregularity_shares(cases: pd.DataFrame, study: dict[str, Any], group_cols: list[str], q: str, kind: str,
                         shown: list[str], seed: int, n_resamples: int, conf_level: float,
                         notes: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The parameters' and the irregularity's share of ``q``'s variance per group, where the
    sample is crossed with two or more realisations (`sweep.stats.variance_share`); notes
    where a group has too few complete samples."""
    from sweep.stats import variance_share as vs

    paired = bool((sampled_design(study) or {}).get("pair_with_realisations"))
    if paired or "realisation" not in cases.columns or cases["realisation"].nunique() < vs.MIN_REALISATIONS:
        return []
    rows: list[dict[str, Any]] = []
    for gkey, g in cases.groupby(group_cols, dropna=False, sort=True):
        key = dict(zip(group_cols, gkey if isinstance(gkey, tuple) else (gkey,)))
        y, left_out = vs.table_of(g, q)
        if y.shape[0] < vs.MIN_SAMPLES or y.shape[1] < vs.MIN_REALISATIONS:
            notes.append({"quantity": q, **key, "n_failed": left_out, "n_samples": y.shape[0] + left_out,
                          "reason": "too_few_for_shares",
                          "text": f"{group_label(key, shown)}: {y.shape[0]} complete samples of {y.shape[1]} "
                                  f"realisations; the irregularity's share needs at least {vs.MIN_SAMPLES} samples "
                                  f"of {vs.MIN_REALISATIONS} realisations"})
            continue
        rng = np.random.default_rng(_group_seed(seed, key | {"measure": "variance_share"}))
        rows += vs.variance_share_rows(y, {"quantity": q} | key | {"design": kind}, conf_level, n_resamples, rng)
    return rows


def output_columns(study: dict[str, Any]) -> list[str]:
    """``quantity, speed_kmh, method, defect_set, pantograph_positions_m, pantograph,
    <grid keys...>, parameter, measure, value, ci_low, ci_high, n_samples, design, q2, degree``."""
    return ["quantity", *GROUP_COLUMNS, *grid_keys(study), *RESULT_COLUMNS]


def sensitivity_table(cases: pd.DataFrame, study: dict[str, Any], quantities: Iterable[str] = DEFAULT_QUANTITIES,
                      seed: int = 0, n_resamples: int = DEFAULT_RESAMPLES, conf_level: float = 0.95,
                      source: str = "cases.parquet", method: str | None = None) -> pd.DataFrame:
    """`sensitivity_analysis`'s table, its notes (list of dicts) in ``.attrs["notes"]``."""
    res = sensitivity_analysis(cases, study, quantities, seed=seed, n_resamples=n_resamples,
                               conf_level=conf_level, source=source, method=method)
    res.table.attrs["notes"] = res.notes
    return res.table


def rank_measure(design: str, table: pd.DataFrame) -> str:
    """The measure parameters are ranked by: ST (saltelli or pce), mu_star (morris), else
    spearman (by its absolute value), the first of these that ``table`` (one group) has;
    ``design`` is not needed (kept for the callers)."""
    present = set(table["measure"])
    return next((m for m in RANK_MEASURES if m in present), "spearman")


def top_parameters(table: pd.DataFrame, k: int = 3) -> pd.DataFrame:
    """Per quantity and group the ``k`` parameters with the largest `rank_measure`
    (ST, mu_star or |spearman|): the table's rows, in that order, with a ``rank`` column."""
    if table.empty:
        return table.assign(rank=pd.Series(dtype="int64"))
    fixed = [c for c in table.columns if c not in RESULT_COLUMNS]  # quantity, group and grid columns
    out = []
    for _, g in table.groupby(fixed, dropna=False, sort=False):
        m = rank_measure(str(g["design"].iloc[0]), g)
        r = g[g["measure"] == m]
        r = r.assign(_key=r["value"].abs()).sort_values("_key", ascending=False, kind="stable").head(k)
        out.append(r.drop(columns="_key").assign(rank=np.arange(1, len(r) + 1)))
    return pd.concat(out, ignore_index=True) if out else table.assign(rank=pd.Series(dtype="int64"))
