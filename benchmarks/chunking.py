"""What the time-chunked kernel launches cost (`kernels.newmark_batch.run_packed`).

    .venv/bin/python benchmarks/chunking.py [--cases 1,4] [--reps 6] [--run-m 200]

The throughput case (`benchmarks/throughput.py`: the paper's catenary, 0.25 m, 1 ms,
Faiveley CX at 300 km/h) over ``--run-m`` metres, in batches of each ``--cases`` size:
the time loop in adaptive chunks of about `CHUNK_TARGET_S` (the default), in chunks of
about 1 s, and in one launch, interleaved ``--reps`` times in this one process (the
machine is shared: read the medians side by side). Then the cost of a launch itself: 120
one-step launches against one launch of 120 steps. The results are bitwise the same
(`tests/test_kernels.py::test_time_chunks_are_bitwise_one_launch`).
"""

from __future__ import annotations

import argparse
import statistics
import time

from throughput import paper_1km

from kernels import newmark_batch as nb
from kernels.layout import pack
from sweep.dynamics import DynamicsSettings, prepare_case
from sweep.dynamics.batch import CaseSpec
from sweep.dynamics.linearised import prepare_all
from sweep.pantograph import faiveley_cx, tune_uplift


def timed(prepared, chunk_steps, target_s) -> tuple[float, int]:
    nb.CHUNK_TARGET_S = target_s
    arrays = pack(prepared)
    t0 = time.perf_counter()
    n = nb.run_packed(arrays, chunk_steps=chunk_steps)
    return time.perf_counter() - t0, n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", default="1,4")
    ap.add_argument("--reps", type=int, default=6)
    ap.add_argument("--run-m", type=float, default=200.0)
    args = ap.parse_args()
    default_target = nb.CHUNK_TARGET_S
    state = prepare_case(paper_1km(), None, "ideal", 0.25)[0]
    p = tune_uplift(faiveley_cx(), 300.0)
    spec = CaseSpec("c", state, p, 300.0, 50.0, 50.0 + args.run_m, None, DynamicsSettings())
    for m in (int(v) for v in args.cases.split(",")):
        prepared = prepare_all([spec] * m)
        n_max = prepared[0].n_steps
        nb.run_prepared_batch(prepared[:1], chunk_steps=50)  # compile
        configs = [(f"chunks of ~{default_target:g} s", None, default_target), ("chunks of ~1 s", None, 1.0),
                   ("one launch", n_max, default_target)]
        walls: dict[str, list[float]] = {}
        launches: dict[str, int] = {}
        for rep in range(args.reps):
            for name, ch, target in (configs if rep % 2 == 0 else configs[::-1]):
                w, n = timed(prepared, ch, target)
                walls.setdefault(name, []).append(w)
                launches[name] = n
        print(f"{m} case(s), {n_max} steps:")
        base = statistics.median(walls["one launch"])
        for name, v in walls.items():
            med = statistics.median(v)
            print(f"  {name:<18} median {med:7.3f} s ({med / base - 1:+.1%})  best {min(v):7.3f} s  "
                  f"launches {launches[name]}")
    short = prepare_all([CaseSpec("c", state, p, 300.0, 50.0, 60.0, None, DynamicsSettings())])
    n = short[0].n_steps
    w1, k1 = timed(short, 1, default_target)
    wn, _ = timed(short, n, default_target)
    print(f"launch cost: {k1} one-step launches {w1:.3f} s, one launch of {n} steps {wn:.3f} s: "
          f"{1e3 * (w1 - wn) / k1:.2f} ms per launch")
    nb.CHUNK_TARGET_S = default_target


if __name__ == "__main__":
    main()
