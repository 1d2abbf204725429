"""The sensitivity study `scenarios/uq_paper.toml` and its check against Saltelli
(`scenarios/uq_paper_check.toml`): run both, analyse them, write docs/uq_paper.md.

    .venv/bin/python benchmarks/uq_paper.py [--run results/uq_paper] [--check results/uq_paper_check]
                                            [--out docs/uq_paper.md] [--resamples 1000] [--no-compute]

Runs the study into ``--run`` in its precision rounds (`pantosweep run`'s; resumed where it
has cases) and the check into ``--check`` (``--no-compute``: only analyse what is there),
then writes the tables between the markers ``<!-- tables:begin -->`` and
``<!-- tables:end -->`` of ``--out`` (the hand-written text around them is kept; a missing
file gets the tables only):

- the study's rounds (precision.json), its PCE indices of σ (``std_N``) and the maximum
  (``max_N``) of the 20 Hz filtered force per speed, their irregularity's share, and the
  rank correlation of σ with the contact wire's tension at 300 km/h on this section and on
  the check's 7 spans;
- the check: Saltelli's estimator on the first N base samples of its N = 512 design
  (N = 64 ... 512: the design is the first N base rows of the larger one) against a PCE
  fitted to the A points of the first n base samples (n = 16 ... 512: a scrambled Sobol'
  sequence's projection, so the PCE reads n of the same runs); whether each index's two
  intervals overlap; the runs and core-hours each needs for the interval width of Saltelli
  at N = 512 (core-hours: the runs times the run's wall time per computed case, one worker).

The readings under the tables are generated from the numbers.
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import platform
import re
import time
from pathlib import Path

import numpy as np
import pandas as pd

REPO = Path(__file__).resolve().parents[1]
SCENARIO = REPO / "scenarios" / "uq_paper.toml"
CHECK = REPO / "scenarios" / "uq_paper_check.toml"
QUANTITIES = {"std_N": "σ of the filtered force", "max_N": "maximum of the filtered force"}
TENSION = "catenary.contact_wire.tension_N"
BEGIN, END = "<!-- tables:begin -->", "<!-- tables:end -->"
# A total index whose whole interval lies above this share of the variance "matters" in the
# reading: the usual screening threshold of Sobol' studies (1 %).
MATTERS = 0.01
SALTELLI_N = (64, 128, 256, 512)
PCE_N = (16, 32, 64, 128, 256, 512)


def _run(scenario: Path, run_dir: Path) -> None:
    from sweep.run.driver import run_sweep
    from sweep.run.precision import precision_target, round_line, run_precise
    from sweep.scenario.loader import load_scenario

    t0 = time.perf_counter()
    resume = (run_dir / "run.json").exists()
    target = precision_target(load_scenario(scenario))
    if target is None:
        s = run_sweep(scenario, run_dir, resume=resume)
    else:
        s, _ = run_precise(scenario, run_dir, target, resume=resume,
                           on_round=lambda r: print(round_line(target, r), flush=True))
    print(f"{scenario.name}: {s.n_cases} cases ({s.n_failed} failed, {s.n_computed} computed now) in "
          f"{time.perf_counter() - t0:.0f} s", flush=True)


def _facts(run_dir: Path) -> dict:
    info = json.loads((run_dir / "run.json").read_text())
    inv = info["invocations"]
    cases = pd.read_parquet(run_dir / "cases.parquet")
    wall = sum(i.get("wall_s", 0.0) for i in inv)
    computed = sum(i.get("computations", 0) for i in inv)
    return {"wall_s": wall, "invocations": len(inv), "finished": inv[-1].get("finished_utc", "?"),
            "workers": inv[-1].get("workers"), "rows": len(cases), "cases": cases["case_id"].nunique(),
            "failed": int((cases["status"] != "ok").sum()), "computed": computed,
            "core_s_per_case": wall * int(inv[-1].get("workers") or 1) / max(computed, 1),
            "static_states": max((i.get("static_states", 0) for i in inv), default=0)}


def _fmt(v: float, lo: float, hi: float) -> str:
    return f"{v:.3f} [{lo:.3f}, {hi:.3f}]"


def _pick(t: pd.DataFrame, **eq) -> pd.DataFrame:
    for k, v in eq.items():
        t = t[t[k] == v]
    return t


def _study_tables(table: pd.DataFrame, check_table: pd.DataFrame | None, n_real: int) -> str:
    out = []
    for q, label in QUANTITIES.items():
        for v in sorted(table["speed_kmh"].unique()):
            t = _pick(table, quantity=q, speed_kmh=v)
            idx = t[~t["parameter"].str.startswith("(")]
            wide = {m: idx[idx["measure"] == m].set_index("parameter") for m in ("S1", "ST", "spearman")}
            out.append(f"### {label} at {v:g} km/h\n")
            if wide["ST"].empty:
                out.append("No PCE indices (see the notes).\n")
                continue
            st = wide["ST"].sort_values("value", ascending=False)
            r0 = st.iloc[0]
            out.append(f"PCE of degree {int(r0['degree'])}, Q² = {r0['q2']:.3f}, {int(r0['n_samples'])} samples "
                       "(each the mean over its realisations).\n")
            out.append("| parameter | ST (total) [95 % CI] | S1 (first order) [95 % CI] | Spearman ρ [95 % CI] |")
            out.append("|---|---|---|---|")
            for p, r in st.iterrows():
                s1, rho = wide["S1"].loc[p], wide["spearman"].loc[p]
                out.append(f"| `{p}` | {_fmt(r.value, r.ci_low, r.ci_high)} | {_fmt(s1.value, s1.ci_low, s1.ci_high)} | "
                           f"{_fmt(rho.value, rho.ci_low, rho.ci_high)} |")
            share = _pick(t, parameter="(irregularity)", measure="variance_share")
            clear = [p for p, r in st.iterrows() if r.ci_low > MATTERS]
            s1_sum = wide["S1"]["value"].sum()
            out.append("")
            text = (f"Reading: `{st.index[0]}` leads (ST = {r0.value:.2f}); {len(clear)} of {len(st)} parameters have "
                    f"an ST interval above {MATTERS:g}" + (f" ({', '.join(f'`{p}`' for p in clear)})" if clear else "")
                    + f"; ΣS1 = {s1_sum:.2f}")
            if len(share):
                s = share.iloc[0]
                var = _pick(t, parameter="(irregularity)", measure="variance").iloc[0]
                pvar = _pick(t, parameter="(parameters)", measure="variance").iloc[0]
                text += (f". The irregularity's share of the variance: {_fmt(s.value, s.ci_low, s.ci_high)} "
                         f"(E[Var(Y | θ)] = {var.value:.3g}, Var(E[Y | θ]) = {pvar.value:.3g} N², "
                         f"{int(s.n_samples)} complete samples)")
            out.append(text + ".\n")
    # The irregularity's share, per quantity and speed.
    share = table[(table["parameter"] == "(irregularity)") & (table["measure"] == "variance_share")]
    if len(share):
        out.append("### The irregularity's share of the variance\n")
        out.append("| quantity | speed (km/h) | irregularity's share [95 % CI] | E[Var(Y \\| θ)] | Var(E[Y \\| θ]) | "
                   "complete samples × realisations |")
        out.append("|---|---|---|---|---|---|")
        for _, r in share.sort_values(["quantity", "speed_kmh"]).iterrows():
            t = _pick(table, quantity=r.quantity, speed_kmh=r.speed_kmh, measure="variance")
            irr = _pick(t, parameter="(irregularity)").iloc[0]
            par = _pick(t, parameter="(parameters)").iloc[0]
            out.append(f"| {QUANTITIES.get(r.quantity, r.quantity)} | {r.speed_kmh:g} | {_fmt(r.value, r.ci_low, r.ci_high)} "
                       f"| {irr.value:.3g} N² | {par.value:.3g} N² | {int(r.n_samples)} × {n_real} |")
        out.append("")
    # σ against the contact wire's tension at 300 km/h, on both sections.
    out.append("### σ against the contact wire's tension at 300 km/h\n")
    out.append("| section | samples | Spearman ρ [95 % CI] | SRC [95 % CI] | σ with the tension |")
    out.append("|---|---|---|---|---|")
    for name, t in (("14 spans, 4 span-locked realisations (the study)", table),
                    ("7 spans, the record (the check)", check_table)):
        if t is None:
            continue
        rows = _pick(t, quantity="std_N", speed_kmh=300.0, parameter=TENSION)
        if rows.empty:
            continue
        rho, src = _pick(rows, measure="spearman").iloc[0], _pick(rows, measure="src").iloc[0]
        trend = ("rises" if rho.ci_low > 0 else "falls" if rho.ci_high < 0
                 else "no trend clear of the interval")
        out.append(f"| {name} | {int(rho.n_samples)} | {_fmt(rho.value, rho.ci_low, rho.ci_high)} | "
                   f"{_fmt(src.value, src.ci_low, src.ci_high)} | {trend} |")
    out.append("")
    return "\n".join(out)


def _rounds(run_dir: Path) -> str:
    path = run_dir / "precision.json"
    if not path.exists():
        return ""
    p = json.loads(path.read_text())
    t = p["target"]
    out = [f"Precision target: {json.dumps(t)}.\n", "| round | n | cases | computed | widest ST half-width | where | decision |",
           "|---|---|---|---|---|---|---|"]
    for r in p["rounds"]:
        w = "none" if r["widest_half_width"] is None else f"±{r['widest_half_width']:.3f}"
        out.append(f"| {r['round']} | {r['n']} | {r['cases']} | {r['computed']} | {w} | {r['where']} | {r['decision']} |")
    return "\n".join(out) + "\n"


# -- the check -----------------------------------------------------------------------------------------------


def _saltelli_prefix(cases: pd.DataFrame, study: dict, n_base: int, resamples: int) -> pd.DataFrame:
    from sweep.stats.sensitivity import sensitivity_analysis

    d = len(study["sample"]["names"])
    n_points = n_base * (2 * d + 2)
    s = copy.deepcopy(study)
    s["sample"]["n"], s["sample"]["n_points"], s["n_points"] = n_base, n_points, n_points
    sub = cases[cases["sample"] < n_points]
    return sensitivity_analysis(sub, s, ["std_N"], n_resamples=resamples, method="saltelli").table


def _pce_on_a_points(cases: pd.DataFrame, study: dict, n: int, resamples: int) -> pd.DataFrame:
    """A PCE on the A points of the first ``n`` base samples: rows k (2D + 2), renumbered 0..n-1."""
    from sweep.stats.sensitivity import sensitivity_analysis

    d = len(study["sample"]["names"])
    per = 2 * d + 2
    sub = cases[(cases["sample"] % per == 0) & (cases["sample"] < n * per)].copy()
    sub["sample"] = sub["sample"] // per
    s = copy.deepcopy(study)
    s["sample"]["design"], s["sample"]["n"], s["sample"]["n_points"], s["n_points"] = "sobol", n, n, n
    return sensitivity_analysis(sub, s, ["std_N"], n_resamples=resamples, method="pce").table


def _widest(t: pd.DataFrame) -> float:
    idx = t[t["measure"].isin(["S1", "ST"])]
    return float(((idx["ci_high"] - idx["ci_low"]) / 2).max()) if len(idx) else math.inf


def _check_tables(check_dir: Path, resamples: int, facts: dict) -> str:
    from sweep.stats.sensitivity import load_study_run

    cases, study, _ = load_study_run(check_dir)
    names = list(study["sample"]["names"])
    d = len(names)
    sal = {n: _saltelli_prefix(cases, study, n, resamples) for n in SALTELLI_N if n <= study["sample"]["n"]}
    pce = {n: _pce_on_a_points(cases, study, n, resamples) for n in PCE_N if n <= study["sample"]["n"]}
    out = ["### The check: PCE against Saltelli (σ at 300 km/h, 7 spans, the record)\n",
           "| estimator | runs (design points) | parameter | S1 [95 % CI] | ST [95 % CI] | Q² |",
           "|---|---|---|---|---|---|"]

    def rows(label: str, runs: str, t: pd.DataFrame) -> None:
        for p in names:
            s1 = _pick(t, parameter=p, measure="S1")
            st = _pick(t, parameter=p, measure="ST")
            if s1.empty or st.empty:
                out.append(f"| {label} | {runs} | `{p}` | – | – | – |")
                continue
            s1, st = s1.iloc[0], st.iloc[0]
            q2 = "" if pd.isna(st.q2) else f"{st.q2:.4f}"
            out.append(f"| {label} | {runs} | `{p}` | {_fmt(s1.value, s1.ci_low, s1.ci_high)} | "
                       f"{_fmt(st.value, st.ci_low, st.ci_high)} | {q2} |")

    for n, t in sal.items():
        rows(f"Saltelli, N = {n}", f"{n * (2 * d + 2)}", t)
    for n, t in pce.items():
        rows(f"PCE on the A points, n = {n}", f"{n}", t)
    out.append("")
    if not sal or not pce:
        return "\n".join(out)
    n_top = max(sal)
    ref = sal[n_top]
    w_ref = _widest(ref)
    # Agreement: every index's PCE interval (at each n) overlaps Saltelli's at N = n_top.
    agree = []
    for n, t in pce.items():
        bad = []
        for p in names:
            for m in ("S1", "ST"):
                a, b = _pick(ref, parameter=p, measure=m), _pick(t, parameter=p, measure=m)
                if a.empty or b.empty:
                    bad.append(f"{p} {m}: missing")
                    continue
                a, b = a.iloc[0], b.iloc[0]
                if a.ci_high < b.ci_low or b.ci_high < a.ci_low:
                    bad.append(f"{m} of `{p}`")
        agree.append((n, bad))
    same = next((n for n, t in pce.items() if _widest(t) <= w_ref), None)

    def half(t, p, m):
        r = _pick(t, parameter=p, measure=m)
        return float((r.ci_high - r.ci_low).iloc[0] / 2) if len(r) else math.inf

    # Stricter: every index's PCE interval at most as wide as Saltelli's own for that index.
    each = next((n for n, t in pce.items()
                 if all(half(t, p, m) <= half(ref, p, m) for p in names for m in ("S1", "ST"))), None)
    per_case = facts["core_s_per_case"]
    runs_sal = n_top * (2 * d + 2)
    out.append("| estimator | widest half-width (S1, ST) | runs | core-hours |")
    out.append("|---|---|---|---|")
    out.append(f"| Saltelli, N = {n_top} | ±{w_ref:.3f} | {runs_sal} design points ({facts['cases']} distinct cases "
               f"run) | {runs_sal * per_case / 3600:.2f} ({facts['cases'] * per_case / 3600:.2f} for the distinct cases) |")
    if same is not None:
        out.append(f"| PCE, n = {same} (the first n tried, from {min(pce)}, whose widest interval is as narrow) | "
                   f"±{_widest(pce[same]):.3f} | {same} | {same * per_case / 3600:.3f} |")
    if each is not None:
        out.append(f"| PCE, n = {each} (the first n tried whose every interval is as narrow as Saltelli's for that "
                   f"index) | ±{_widest(pce[each]):.3f} | {each} | {each * per_case / 3600:.3f} |")
    out.append("")
    text = [f"Reading: the run costs {per_case:.2f} core-s per case (one worker, this machine)."]
    agreeing = [n for n, bad in agree if not bad]
    if len(agreeing) == len(agree):
        text.append(f"At every n ({', '.join(str(n) for n, _ in agree)}) each PCE interval overlaps Saltelli's at "
                    f"N = {n_top} (S1 and ST of both inputs): the two estimators agree.")
    else:
        for n, bad in agree:
            text.append(f"n = {n}: " + ("every PCE interval overlaps Saltelli's at N = " + str(n_top) if not bad
                                        else "no overlap for " + ", ".join(bad)) + ".")
    if same is not None:
        text.append(f"For Saltelli's interval width at N = {n_top} (±{w_ref:.3f}) the PCE needs {same} runs against "
                    f"{runs_sal}: {runs_sal / same:.0f}× fewer ({facts['cases'] / same:.0f}× fewer than the "
                    f"{facts['cases']} distinct cases).")
    else:
        text.append(f"No PCE fit up to n = {max(pce)} reaches Saltelli's width ±{w_ref:.3f}.")
    if each is not None:
        text.append(f"Index by index (each PCE interval at most as wide as Saltelli's for the same index) it needs "
                    f"{each} runs: {runs_sal / each:.0f}× fewer.")
    out.append(" ".join(text) + "\n")
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", type=Path, default=REPO / "results" / "uq_paper")
    ap.add_argument("--check", type=Path, default=REPO / "results" / "uq_paper_check")
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "uq_paper.md")
    ap.add_argument("--resamples", type=int, default=1000)
    ap.add_argument("--no-compute", action="store_true")
    args = ap.parse_args()
    if not args.no_compute:
        _run(SCENARIO, args.run)
        _run(CHECK, args.check)
    from sweep.stats.sensitivity import analyse_run

    t0 = time.perf_counter()
    table = analyse_run(args.run, tuple(QUANTITIES), n_resamples=args.resamples)
    facts = _facts(args.run)
    has_check = (args.check / "cases.parquet").exists()
    check_table = analyse_run(args.check, ("std_N",), n_resamples=args.resamples) if has_check else None
    cfacts = _facts(args.check) if has_check else None
    notes = table.attrs.get("notes", [])
    parts = [
        BEGIN,
        f"Generated by `.venv/bin/python benchmarks/uq_paper.py` on {time.strftime('%Y-%m-%d')} "
        f"({platform.machine()}, {platform.python_version()}, the project's 2-core build machine); intervals from "
        f"{args.resamples} bootstrap resamples.\n",
        f"**The study** (`results/uq_paper`): finished {facts['finished']}, {facts['cases']} cases "
        f"({facts['failed']} failed), {facts['static_states']} static states in its last round, "
        f"{facts['wall_s'] / 60:.1f} min of run time over {facts['invocations']} invocation(s) (one per round) with "
        f"{facts['workers']} worker(s): {facts['core_s_per_case']:.2f} core-s per case.\n",
        _rounds(args.run),
    ]
    if notes:
        parts.append("Notes of the analysis: " + "; ".join(sorted({n["text"] for n in notes})) + ".\n")
    n_real = pd.read_parquet(args.run / "cases.parquet", columns=["realisation"])["realisation"].nunique()
    parts.append(_study_tables(table, check_table, n_real))
    if has_check:
        parts.append(f"**The check** (`results/uq_paper_check`): finished {cfacts['finished']}, {cfacts['rows']} design "
                     f"points, {cfacts['cases']} distinct cases ({cfacts['failed']} failed), "
                     f"{cfacts['wall_s'] / 60:.1f} min of run time with {cfacts['workers']} worker(s).\n")
        parts.append(_check_tables(args.check, args.resamples, cfacts))
    parts.append(f"(analysis: {time.perf_counter() - t0:.0f} s)\n")
    parts.append(END)
    text = "\n".join(parts)
    old = args.out.read_text() if args.out.exists() else ""
    if BEGIN in old and END in old:
        new = re.sub(re.escape(BEGIN) + ".*?" + re.escape(END), lambda _: text, old, flags=re.S)
    else:
        new = (old.rstrip() + "\n\n" if old else "") + text + "\n"
    args.out.write_text(new)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
