"""Soak test of kill -9 + --resume: many runs SIGKILLed at seeded random moments, each then
resumed, every resumed run compared with an uninterrupted one (the suite's
`tests/test_run_reliability.py` runs five of these).

    .venv/bin/python benchmarks/fault_soak.py [--runs 30] [--seed 14] [--backend numpy|taichi]
                                              [--max-delay-s 0.5] [--work DIR]

The scenario is the suite's tiny one (3 spans of the paper's catenary, 1 m elements, 2 ms
steps, 4 speeds x 3 methods, one case per batch), with the shipped record. Runs alternate
between 1 and 2 workers. Each run is killed (SIGKILL, its whole process group) at a seeded
moment: after a seeded number of finished cases (0-11 of 12; 0: as soon as DIR/parts
exists) plus a seeded delay up to ``--max-delay-s``, so the kills land inside the runs
whatever the machine's speed. Prints one line per run (the moment, parts at the kill,
verdict) and exits 1 if any resumed run differs from the uninterrupted one, duplicates or
loses a case, or leaves a temporary file.
"""

from __future__ import annotations

import argparse
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

REPO = Path(__file__).resolve().parents[1]
SCENARIO = """
[catenary]
preset = "paper"
n_spans = 3
[mesh]
contact_element_m = 1.0
[irregularity]
source = "record"
record = "{record}"
[sweep]
speeds_kmh = [240, 260, 280, 300]
[dynamics]
backend = "{backend}"
time_step_s = 0.002
batch_cases = 1
[analysis]
window_m = [45, 70]
lead_m = 15
[output]
timeseries_decimation = 2
"""


def pantosweep(*args: str, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", "from sweep.cli.app import main; main()", *args], cwd=REPO,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            **kw)


def tables(out: Path) -> dict[str, pd.DataFrame]:
    ts = pd.read_parquet(out / "timeseries")
    ts = ts.assign(method=ts["method"].astype(str), speed_kmh=ts["speed_kmh"].astype(str))
    return {"cases": pd.read_parquet(out / "cases.parquet").drop(columns="wall_s"),
            "psd": pd.read_parquet(out / "psd.parquet").sort_values(["case_id", "frequency_per_m"], ignore_index=True),
            "comparison": pd.read_parquet(out / "comparison.parquet"),
            "timeseries": ts.sort_values(["case_id", "t_s"], ignore_index=True)[sorted(ts.columns)]}


def same(a: dict, b: dict) -> str | None:
    for k in a:
        try:
            pd.testing.assert_frame_equal(a[k], b[k], check_exact=True)
        except AssertionError as err:
            return f"{k} differs: {str(err).splitlines()[0]}"
    return None


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=30)
    ap.add_argument("--seed", type=int, default=14)
    ap.add_argument("--backend", default="numpy", choices=["numpy", "taichi"])
    ap.add_argument("--max-delay-s", type=float, default=0.5)
    ap.add_argument("--work", default=None, help="working directory (default: a temporary one, removed)")
    args = ap.parse_args()
    work = Path(args.work) if args.work else Path(tempfile.mkdtemp(prefix="pantosweep-soak-"))
    record = (REPO / "data" / "synthetic_contact_wire_record.csv").as_posix()
    scn = work / "soak.toml"
    scn.write_text(SCENARIO.format(record=record, backend=args.backend))
    ref = work / "reference"
    shutil.rmtree(ref, ignore_errors=True)
    p = pantosweep("run", str(scn), "--out", str(ref))
    if p.wait() != 0:
        print(f"the uninterrupted run failed: {p.stderr.read()}")
        return 1
    expected = tables(ref)
    rng = random.Random(args.seed)
    moments = [(rng.randint(0, 11), rng.uniform(0.0, args.max_delay_s)) for _ in range(args.runs)]
    bad = 0
    for k, (n_parts, delay) in enumerate(moments):
        out = work / f"run{k}"
        shutil.rmtree(out, ignore_errors=True)
        proc = pantosweep("run", str(scn), "--out", str(out), "--workers", "2" if k % 2 else "1")
        deadline = time.monotonic() + 120
        while proc.poll() is None and time.monotonic() < deadline and (
                not (out / "parts").is_dir() or len(list((out / "parts").glob("*.case.parquet"))) < n_parts):
            time.sleep(0.01)
        time.sleep(delay)
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait()
        at_kill = len(list((out / "parts").glob("*.case.parquet"))) if (out / "parts").exists() else 0
        resumed = pantosweep("run", str(scn), "--out", str(out), *(["--resume"] if out.exists() else []))
        rc = resumed.wait()
        problem = None
        if rc != 0:
            problem = f"resume exited {rc}: {resumed.stderr.read().strip().splitlines()[-1:]}"
        elif list(out.rglob(".tmp-*")):
            problem = "temporary files left"
        elif len(list((out / "parts").glob("*.case.parquet"))) != len(expected["cases"]):
            problem = "cases lost or duplicated"
        else:
            problem = same(tables(out), expected)
        bad += problem is not None
        print(f"run {k:3d}: killed {delay:4.2f} s after {n_parts:2d} parts, with {at_kill:2d} done: "
              f"{problem or 'identical'}")
        shutil.rmtree(out, ignore_errors=True)
    print(f"{args.runs - bad} of {args.runs} resumed runs identical to the uninterrupted one")
    if not args.work:
        shutil.rmtree(work, ignore_errors=True)
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
