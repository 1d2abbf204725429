"""Where a kernel step's time goes: each repeatable stage run twice.

    .venv/bin/python benchmarks/step_profile.py [--run-m 100] [--lanes 1 | --speeds 300,320,...] [--reps 3] [--json]

Case: the throughput case (benchmarks/throughput.py: the paper's catenary cut to 1 km,
0.25 m, 1 ms, Faiveley CX at 300 km/h), ``--run-m`` metres from 400 m, one Taichi thread;
``--lanes`` identical cases in one lane group, or ``--speeds`` one lane per speed on the
one factor (lanes that diverge: their heads cross elements at other steps, and a lane
idles once its shorter run ends). The kernel is compiled once as it is and once per stage
of `kernels.newmark_batch.REPEATABLE_STAGES` with that stage run twice (the stages that
only read the state and overwrite their output rows: the results are checked bitwise
equal); the variants run interleaved ``--reps`` times, and a stage's cost is the median
over the repetitions of its variant's time less the plain kernel's in the same repetition
(the range says how far one repetition can be off). Times are per lane-step (the lanes'
steps summed).
``rhs``: the Newmark right-hand side with the Rayleigh product; ``remainder``: the cables'
second-order force at the predictor; ``solve``: the step's one full solve; ``assemble``:
its right-hand side; ``columns``, ``slack_solve``: the solves of the contact-wire
columns and the slack droppers' S^-1 g_d; ``geometric``: the remainder's check;
``correction``: the geometric iteration's local re-solves. ``rest``
(the total less these): the update, the slack iteration's passes, the contact and the
pantograph. Read ratios: the machine is shared.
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
    ap.add_argument("--speeds", default="",
                    help="comma-separated km/h, one lane each (one factor, lanes that diverge); default: "
                         f"--lanes identical lanes at {SPEED_KMH:g} km/h")
    ap.add_argument("--stages", default=",".join(newmark_batch.REPEATABLE_STAGES),
                    help="comma-separated stages to time (each compiles its own variant)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    os.environ["PANTOSWEEP_TI_THREADS"] = "1"  # read when Taichi starts (kernels.runtime)

    state = prepare_case(paper_1km(), None, "ideal", 0.25)[0]
    speeds = [float(v) for v in args.speeds.split(",")] if args.speeds else [SPEED_KMH] * args.lanes
    args.lanes = len(speeds)
    prepared = prepare_all([CaseSpec(f"c{i}", state, tune_uplift(faiveley_cx(), v), v, START_M, START_M + args.run_m,
                                     None, DynamicsSettings()) for i, v in enumerate(speeds)])
    lane_steps = sum(pc.n_steps for pc in prepared)  # the lanes' steps (a lane idles once its run ends)
    n_steps = max(pc.n_steps for pc in prepared)

    stages = tuple(st for st in args.stages.split(",") if st)
    unknown = set(stages) - set(newmark_batch.REPEATABLE_STAGES)
    if unknown:
        raise SystemExit(f"--stages: {sorted(unknown)} not among {newmark_batch.REPEATABLE_STAGES}")
    variants = ("",) + stages
    for twice in variants:  # compile every variant first
        newmark_batch.run_packed(pack(prepared[:1], args.lanes), chunk_steps=2, twice=twice)
    ms: dict[str, list[float]] = {v: [] for v in variants}
    ref = None
    for _ in range(args.reps):  # the variants interleaved: a slow spell of the machine hits them all
        for twice in variants:
            arrays = pack(prepared, args.lanes)
            t0 = time.perf_counter()
            newmark_batch.run_packed(arrays, twice=twice)
            ms[twice].append(1e3 * (time.perf_counter() - t0) / lane_steps)
            if ref is None:
                ref = arrays.out_f.copy()
            elif not np.array_equal(arrays.out_f, ref):
                raise SystemExit(f"stage {twice} run twice changed the results: it is not repeatable")
    total = ms[""]
    # A stage's cost in each repetition: its variant less the plain kernel of the same repetition.
    stage_reps = {st: [a - t for a, t in zip(ms[st], total)] for st in stages}
    stage_reps["rest"] = [t - sum(stage_reps[st][r] for st in stages)
                          for r, t in enumerate(total)]
    med = {k: float(np.median(v)) for k, v in stage_reps.items()}
    total_ms = float(np.median(total))
    idle = 1.0 - lane_steps / (n_steps * args.lanes)
    at = ",".join(f"{v:g}" for v in speeds)
    print(f"{n_steps} steps, {args.lanes} lane(s) at {at} km/h (idle {100 * idle:.0f} %),"
          f" one thread: {total_ms:.3f} ms per step and case "
          f"(median of {args.reps}; range {min(total):.3f}-{max(total):.3f})")
    for name, v in stage_reps.items():
        print(f"  {name:10s} {med[name]:7.3f} ms  {100 * med[name] / total_ms:5.1f} %   range {min(v):.3f} to "
              f"{max(v):.3f}")
    if args.json:
        print(json.dumps(dict(steps=n_steps, lanes=args.lanes, speeds_kmh=speeds, idle_fraction=idle,
                              ms_per_step=total_ms, ms_per_step_all=total,
                              stage_ms=med, stage_ms_all=stage_reps)))


if __name__ == "__main__":
    main()
