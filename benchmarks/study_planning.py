"""Planning a large parameter study: time, memory, and work done once.

    .venv/bin/python benchmarks/study_planning.py [--points 1000 2500 5000] [--json results/study_planning.json]

For each size, a Sobol' sample of the pantograph head's mass and the contact stiffness
(cases share the nominal catenary) at 2 speeds, tcud, on the shipped record (the test
suite's 3-span catenary), planned as `pantosweep run` plans it before computing anything:
the scenario loaded, the study's points built and validated (`sweep.study.points`), the
cases expanded (`sweep.run.study_run.StudyRun`), the points' profiles and batches made
(`make_study_batches`). Reported: the wall time and the process's CPU time (the shared
machine's load inflates the first, hardly the second); the memory traced by `tracemalloc`
after planning again (what the parent holds; tracemalloc slows it, so that pass is not
timed) and its peak; and how often the expensive steps ran: the catenary designs built and
the irregularity pipelines run (both should be 1: every point shares them), and the static
states the batches need.

The issue's target: 10 000 sampled cases planned in under 5 s on this 2-core machine.
"""

from __future__ import annotations

import argparse
import gc
import json
import sys
import time
import tracemalloc
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

from helpers import PANTOGRAPH_SAMPLE, tiny_scenario, write  # noqa: E402


def _plan(path: Path):
    from sweep.run import cases as cases_mod
    from sweep.run import study_run
    from sweep.scenario import load_scenario
    from sweep.study.points import build_study

    scn = load_scenario(path)
    study = build_study(scn)
    run = study_run.StudyRun.of(scn, study)
    computed = [c for c in run.cases if c.computed]
    runs = run.point_runs(computed, "cpu")
    batches = cases_mod.make_study_batches(lambda c: runs[c.point], computed, run.plan.batch_cases)
    return study, run, batches


def plan_once(path: Path) -> dict:
    """Planned twice: timed, then under tracemalloc (which slows it) for the memory."""
    from sweep.run import study_run
    from sweep.scenario import loader

    counts = {"designs_built": 0, "irregularity_pipelines": 0}
    real_design, real_profiles = loader._build_catenary, study_run.realisation_profiles

    def design(*a, **k):
        counts["designs_built"] += 1
        return real_design(*a, **k)

    def profiles(*a, **k):
        counts["irregularity_pipelines"] += 1
        return real_profiles(*a, **k)

    loader._build_catenary, study_run.realisation_profiles = design, profiles
    loader._DESIGNS.clear()
    try:
        gc.collect()
        t0, c0 = time.perf_counter(), time.process_time()
        study, run, batches = _plan(path)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        once = dict(counts)
        del study, run, batches
        gc.collect()
        tracemalloc.start()
        study, run, batches = _plan(path)
        gc.collect()
        current, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    finally:
        loader._build_catenary, study_run.realisation_profiles = real_design, real_profiles
    return {"points": len(study.points), "cases": len(run.entries), "batches": len(batches),
            "static_states": len({b.geometry_id for b in batches}), "wall_s": round(wall, 3), "cpu_s": round(cpu, 3),
            "held_MB": round(current / 1e6, 1), "peak_MB": round(peak / 1e6, 1),
            "held_kB_per_point": round(current / 1e3 / len(study.points), 1), **once}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, nargs="+", default=[1000, 2500, 5000])
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    import tempfile

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.points:
            sample = PANTOGRAPH_SAMPLE.format(design="sobol", n=n, seed=1)
            path = write(Path(tmp) / f"study_{n}.toml", tiny_scenario((250, 300), ("tcud",), extra=sample))
            rows.append(plan_once(path))
            print(json.dumps(rows[-1]), flush=True)
    print("\n| points | cases | wall s | CPU s | held MB | kB per point | peak MB | designs built | irregularity runs "
          "| static states |\n|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['points']} | {r['cases']} | {r['wall_s']:.2f} | {r['cpu_s']:.2f} | {r['held_MB']} | "
              f"{r['held_kB_per_point']} | "
              f"{r['peak_MB']} | {r['designs_built']} | {r['irregularity_pipelines']} | {r['static_states']} |")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
