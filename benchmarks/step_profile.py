"""Where a kernel step's time goes: each repeatable stage run twice.

    .venv/bin/python benchmarks/step_profile.py [--run-m 100] [--lanes 1] [--reps 3] [--json]

Case: the throughput case (benchmarks/throughput.py: the paper's catenary cut to 1 km,
0.25 m, 1 ms, Faiveley CX at 300 km/h), ``--run-m`` metres from 400 m, ``--lanes`` identical
cases in one lane group, one Taichi thread. The kernel is compiled once as it is and once
per stage of `kernels.newmark_batch.REPEATABLE_STAGES` with that stage run twice (the
stages that only read the state and overwrite their output rows: the results are checked
bitwise equal); the difference of the best of ``--reps`` wall times is the stage's cost.
``solve`` is the step's main solve (``rhs``: the Newmark right-hand side with the Rayleigh
product; ``remainder``: the cables' second-order force at the predictor, one of the
step's evaluations). The rest of the step (the contact-wire columns, the slack and
geometric stages, the update) is the total less these. Read ratios: the machine is shared.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from throughput import SPEED_KMH, paper_1km
from kernels import newmark_batch
from kernels.layout import pack
from sweep.dynamics import DynamicsSettings, prepare_case
from sweep.dynamics.batch import CaseSpec
from sweep.dynamics.linearised import prepare_all
from sweep.pantograph import faiveley_cx, tune_uplift

START_M = 400.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--run-m", type=float, default=100.0)
    ap.add_argument("--lanes", type=int, default=1)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    os.environ["PANTOSWEEP_TI_THREADS"] = "1"  # read when Taichi starts (kernels.runtime)

    state = prepare_case(paper_1km(), None, "ideal", 0.25)[0]
    p = tune_uplift(faiveley_cx(), SPEED_KMH)
    spec = CaseSpec("c", state, p, SPEED_KMH, START_M, START_M + args.run_m, None, DynamicsSettings())
    prepared = prepare_all([spec] * args.lanes)
    n_steps = prepared[0].n_steps

    def timed(twice: str):
        newmark_batch.run_packed(pack(prepared[:1], args.lanes), chunk_steps=2, twice=twice)  # compile
        best, out = np.inf, None
        for _ in range(args.reps):
            arrays = pack(prepared, args.lanes)
            t0 = time.perf_counter()
            newmark_batch.run_packed(arrays, twice=twice)
            best = min(best, time.perf_counter() - t0)
            out = arrays.out_f.copy()
        return 1e3 * best / (n_steps * args.lanes), out

    total_ms, ref = timed("")
    stages = {}
    for stage in newmark_batch.REPEATABLE_STAGES:
        ms, out = timed(stage)
        if not np.array_equal(out, ref):
            raise SystemExit(f"stage {stage} run twice changed the results: it is not repeatable")
        stages[stage] = ms - total_ms
    rest = total_ms - sum(stages.values())
    print(f"{n_steps} steps, {args.lanes} lane(s), one thread: {total_ms:.3f} ms per step and case")
    for name, ms in list(stages.items()) + [("rest", rest)]:
        print(f"  {name:10s} {ms:7.3f} ms  {100 * ms / total_ms:5.1f} %")
    if args.json:
        print(json.dumps(dict(steps=n_steps, lanes=args.lanes, ms_per_step=total_ms,
                              stage_ms=stages | {"rest": rest})))


if __name__ == "__main__":
    main()
