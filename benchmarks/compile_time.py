"""What compiling the kernel costs: one variant per lane width (and number of heads), each in a
fresh process with an empty Taichi kernel cache.

    .venv/bin/python benchmarks/compile_time.py [--widths 1,2,4] [--heads 1] [--json]

Each variant's first launch (2 steps of a case on the tests' 3-span catenary) is timed; with an
empty cache that is almost all compilation. The suite compiles the variants its tests use once
per cache (issue 25 asks for the suite to stay short with a cold cache).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

CHILD = """
import sys, time
sys.path.insert(0, {tests!r})
from helpers import spec, small_design
from sweep.catenary.mesh import build_mesh
from sweep.statics.tcud import solve_tcud
from sweep.dynamics.linearised import prepare_all
from kernels import newmark_batch, runtime
from kernels.layout import pack
ideal = solve_tcud(build_mesh(small_design(spans=(50.0, 50.0, 50.0)), 0.5))
pc = prepare_all([spec(ideal, 300.0, "a")])
runtime.init("cpu")
arrays = pack(pc, {width})
run = newmark_batch.kernel({width}, heads={heads})
packs = newmark_batch.kernel_packs(arrays)
t0 = time.perf_counter()
run(1, 2, *packs)
print(time.perf_counter() - t0)
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--widths", default="1,2,4")
    ap.add_argument("--heads", type=int, default=1)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    rows = []
    for width in (int(w) for w in args.widths.split(",")):
        with tempfile.TemporaryDirectory() as cache:
            env = dict(os.environ, PANTOSWEEP_TI_CACHE=cache, PANTOSWEEP_TI_THREADS="1")
            code = CHILD.format(tests=str(REPO / "tests"), width=width, heads=args.heads)
            out = subprocess.run([sys.executable, "-c", code], env=env, cwd=REPO, capture_output=True, text=True,
                                 check=True)
            s = float(out.stdout.strip().splitlines()[-1])
        rows.append({"lane_width": width, "heads": args.heads, "first_launch_s": s})
        print(f"width {width}, {args.heads} head(s): first launch with an empty cache {s:.1f} s", flush=True)
    if args.json:
        print(json.dumps(rows))


if __name__ == "__main__":
    main()
