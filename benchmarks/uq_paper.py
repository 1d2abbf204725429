"""The sensitivity study `scenarios/uq_paper.toml`: run it, analyse it, write docs/uq_paper.md.

    .venv/bin/python benchmarks/uq_paper.py [--run results/uq_paper] [--out docs/uq_paper.md]
                                            [--resamples 1000] [--no-compute]

Runs the scenario into ``--run`` (resumed where it has cases; ``--no-compute``: only analyse
what is there), then `pantosweep sensitivity`'s analysis (`sweep.stats.sensitivity`) of σ
(``std_N``) and the maximum (``max_N``) of the 20 Hz filtered contact force, and writes the
tables between the markers ``<!-- tables:begin -->`` and ``<!-- tables:end -->`` of ``--out``
(the hand-written text around them is kept; a missing file gets the tables only). The
reading under each table is generated from the numbers: the parameters ranked by their total
index ST, which of them have an interval above 1 % of the variance (`MATTERS`), and the
sum of the first-order indices (close to 1: the parameters act mostly alone; well below: through interactions).
"""

from __future__ import annotations

import argparse
import json
import platform
import re
import time
from pathlib import Path

import pandas as pd

REPO = Path(__file__).resolve().parents[1]
SCENARIO = REPO / "scenarios" / "uq_paper.toml"
QUANTITIES = {"std_N": "σ of the filtered force", "max_N": "maximum of the filtered force"}
BEGIN, END = "<!-- tables:begin -->", "<!-- tables:end -->"
# A total index whose whole interval lies above this share of the variance "matters" in the
# reading: the usual screening threshold of Sobol' studies (1 %); an interval that is clear of
# zero but below it is a parameter the output does not depend on in practice.
MATTERS = 0.01


def _run(run_dir: Path) -> None:
    from sweep.run.driver import run_sweep

    t0 = time.perf_counter()
    s = run_sweep(SCENARIO, run_dir, resume=(run_dir / "run.json").exists())
    print(f"{s.n_cases} cases ({s.n_failed} failed, {s.n_computed} computed now) in {time.perf_counter() - t0:.0f} s")


def _run_facts(run_dir: Path) -> dict:
    info = json.loads((run_dir / "run.json").read_text())
    inv = info["invocations"]
    wall = sum(i.get("wall_s", 0.0) for i in inv)
    cases = pd.read_parquet(run_dir / "cases.parquet")
    return {"wall_s": wall, "invocations": len(inv), "started": inv[0].get("started_utc", "?"),
            "finished": inv[-1].get("finished_utc", "?"), "workers": inv[-1].get("workers"),
            "rows": len(cases), "cases": cases["case_id"].nunique(), "failed": int((cases["status"] != "ok").sum()),
            "static_states": max((i.get("static_states", 0) for i in inv), default=0)}


def _fmt(v: float, lo: float, hi: float) -> str:
    return f"{v:.3f} [{lo:.3f}, {hi:.3f}]"


def _tables(table: pd.DataFrame) -> str:
    out = []
    for q, label in QUANTITIES.items():
        for v in sorted(table["speed_kmh"].unique()):
            t = table[(table["quantity"] == q) & (table["speed_kmh"] == v)]
            if t.empty:
                continue
            wide = {m: t[t["measure"] == m].set_index("parameter") for m in ("S1", "ST", "spearman")}
            st = wide["ST"].sort_values("value", ascending=False)
            out.append(f"### {label} at {v:g} km/h\n")
            out.append("| parameter | ST (total) [95 % CI] | S1 (first order) [95 % CI] | Spearman ρ [95 % CI] |")
            out.append("|---|---|---|---|")
            for p, r in st.iterrows():
                s1, rho = wide["S1"].loc[p], wide["spearman"].loc[p]
                out.append(f"| `{p}` | {_fmt(r.value, r.ci_low, r.ci_high)} | {_fmt(s1.value, s1.ci_low, s1.ci_high)} | "
                           f"{_fmt(rho.value, rho.ci_low, rho.ci_high)} |")
            clear = [p for p, r in st.iterrows() if r.ci_low > MATTERS]
            s1_sum = wide["S1"]["value"].sum()
            lead = st.index[0]
            out.append("")
            out.append(f"Reading: `{lead}` leads (ST = {st.iloc[0].value:.2f}); "
                       f"{len(clear)} of {len(st)} parameters have an ST interval above {MATTERS:g}"
                       + (f" ({', '.join(f'`{p}`' for p in clear)})" if clear else "")
                       + f"; ΣS1 = {s1_sum:.2f} ("
                       + ("the parameters act mostly alone" if s1_sum > 0.8 else
                          "a share of the variance comes through interactions" if s1_sum > 0.4 else
                          "the first-order indices are small or uncertain at this sample size")
                       + f"). n = {int(st['n_samples'].iloc[0])} samples.\n")
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", type=Path, default=REPO / "results" / "uq_paper")
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "uq_paper.md")
    ap.add_argument("--resamples", type=int, default=1000)
    ap.add_argument("--no-compute", action="store_true")
    args = ap.parse_args()
    if not args.no_compute:
        _run(args.run)
    from sweep.stats.sensitivity import analyse_run

    table = analyse_run(args.run, tuple(QUANTITIES), n_resamples=args.resamples)
    facts = _run_facts(args.run)
    text = "\n".join([
        BEGIN,
        f"Generated by `.venv/bin/python benchmarks/uq_paper.py` on {time.strftime('%Y-%m-%d')} "
        f"({platform.machine()}, {platform.python_version()}): the run finished {facts['finished']}, "
        f"{facts['cases']} cases ({facts['rows']} rows, {facts['failed']} failed), "
        f"{facts['static_states']} static states, {facts['wall_s'] / 60:.1f} min of run time over "
        f"{facts['invocations']} invocation(s) with {facts['workers']} worker(s); indices with "
        f"{args.resamples} bootstrap resamples.\n",
        _tables(table),
        END,
    ])
    old = args.out.read_text() if args.out.exists() else ""
    if BEGIN in old and END in old:
        new = re.sub(re.escape(BEGIN) + ".*?" + re.escape(END), lambda _: text, old, flags=re.S)
    else:
        new = (old.rstrip() + "\n\n" if old else "") + text + "\n"
    args.out.write_text(new)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
