"""Throughput of the Taichi kernels on a CUDA GPU against batch size.

    .venv/bin/python benchmarks/gpu.py [--batches 1,4,16,64,256,1024,2048,4096]
        [--max-batch N] [--max-seconds S] [--run-m 1000] [--cpu-batches 1,4] [--json]

Case: the one of benchmarks/throughput.py (`paper_1km`): the paper's catenary cut to 22
spans (1105 m), ideal geometry, 0.25 m contact-wire elements, Delta t = 1 ms, Faiveley CX
at 300 km/h tuned to the EN 50367 curve, run from 50 m over ``--run-m`` metres (1000 by
default; shorter for a quick look: the cost per step does not depend on where the head
is, so ``cases_per_s_1km`` scales the figures to a 1 km run).

A batch of m cases is one kernel launch (one GPU thread per case, each its own arithmetic;
they share only the catenary's factorisation). The m cases are copies of one case, so the
threads never diverge (same iteration counts, same slack droppers) and share every cache
line of the factors: an upper bound for a sweep, whose cases differ in speed and method.
The case is prepared once (contact tables and static start-up: host work that a sweep pays
per case, reported as ``prepare_s``) and packed m times; each row times ``pack`` (host) and
the launch with its host-device copies (``kernel_s``); cases/s = m / (pack_s + kernel_s),
and ``cases_per_s_with_prepare`` = m / (m prepare_s + pack_s + kernel_s), the end-to-end
rate on one host process (as `benchmarks/throughput.py` counts it). The
first launch, which compiles the kernel (or loads Taichi's offline cache), is not timed.
The same runs on the CPU (``--cpu-batches``, in a subprocess: one Taichi runtime per
process) are printed side by side, and batch 1 on CPU and GPU is compared (contact-force
standard deviation and maximum; every case of a GPU batch must equal its first case).

Memory: the packed arrays of a batch (outputs included) take ``shared + m * per_case``
bytes (measured by packing 1 and 2 cases) on the device and again on the host.
Before each batch size the script compares that with the free device memory
(``nvidia-smi``) and the available host memory, and stops, with a warning, at the first
size that would not fit in 90 % of either. ``--max-batch`` and ``--max-seconds`` (stop when
the next batch, scaled linearly from the last, would take longer) keep it short.

Without a usable CUDA device (no GPU, no driver, or a Taichi build without CUDA) it prints
one line saying so and exits with code 3, before any computation. ``--arch cpu`` runs the
same measurement on the CPU (to check the script on a machine without a GPU).
With ``--json`` the last line is a JSON object with every figure.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

EXIT_NO_GPU = 3
BATCHES = "1,4,16,64,256,1024,2048,4096"
MEMORY_MARGIN = 0.9
SPEED_KMH = 300.0
START_M = 50.0


def nbytes(arrays: dict[str, np.ndarray]) -> int:
    return int(sum(a.nbytes for a in arrays.kernel_args()))


def free_device_bytes() -> int | None:
    """Free memory of the first visible CUDA device (``nvidia-smi``), None if unknown."""
    exe = shutil.which("nvidia-smi")
    if exe is None:
        return None
    visible = os.environ.get("CUDA_VISIBLE_DEVICES", "").split(",")[0].strip()
    cmd = [exe, "--query-gpu=memory.free", "--format=csv,noheader,nounits"]
    if visible:
        cmd.insert(1, f"--id={visible}")
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=30, check=True).stdout
        return int(float(out.split()[0]) * 2**20)
    except (OSError, subprocess.SubprocessError, ValueError, IndexError):
        return None


def available_host_bytes() -> int | None:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


def device_name() -> str | None:
    exe = shutil.which("nvidia-smi")
    if exe is None:
        return None
    try:
        return subprocess.run([exe, "--query-gpu=name", "--format=csv,noheader"], capture_output=True, text=True,
                              timeout=30, check=True).stdout.strip().splitlines()[0]
    except (OSError, subprocess.SubprocessError, IndexError):
        return None


def build_case(run_m: float, element_m: float):
    """The prepared 1 km paper case (and a 5 m one for the compile run)."""
    from throughput import paper_1km

    from sweep.dynamics import DynamicsSettings, linearised, prepare_case
    from sweep.dynamics.batch import CaseSpec
    from sweep.pantograph import faiveley_cx, tune_uplift

    state = prepare_case(paper_1km(), None, "ideal", element_m)[0]
    p = tune_uplift(faiveley_cx(), SPEED_KMH)
    spec = lambda m: CaseSpec("c", state, p, SPEED_KMH, START_M, START_M + m, None, DynamicsSettings())  # noqa: E731
    t0 = time.perf_counter()
    pc = linearised.prepare_all([spec(run_m)])[0]
    prepare_s = time.perf_counter() - t0
    short = linearised.prepare_all([spec(5.0)])[0]
    for x in (pc, short):
        if isinstance(x, str):
            raise SystemExit(f"error: the benchmark case cannot be prepared: {x}")
    return pc, short, prepare_s


def run_once(pc, m: int, arch: str) -> dict:
    """Pack m copies of ``pc``, launch, check: timings and the first case's force figures."""
    from kernels import newmark_batch as nb
    from kernels.layout import LS_CODE, LS_STEP, choose_lanes, pack

    t0 = time.perf_counter()
    batch = [pc] * m
    arrays = pack(batch, choose_lanes(batch) if arch == "cpu" else 1)  # as a sweep runs it: one wide on CUDA
    pack_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    nb.run_packed(arrays, arch)
    kernel_s = time.perf_counter() - t0
    status = arrays["lstate"][list(arrays.lane)]
    if status[:, LS_CODE].any():
        bad = int(np.flatnonzero(status[:, LS_CODE])[0])
        raise SystemExit(f"error: batch {m} on {arch}: case {bad} failed with code {int(status[bad, LS_CODE])} at "
                         f"step {int(status[bad, LS_STEP])}")
    n_t = pc.n_steps + 1
    hist = [np.stack([arrays.history("out_f", r, c, n_t) for r in range(3)]) for c in range(m)]
    f0 = hist[0][0, 1:]  # step 0 is the static start-up, filled on the host
    same = all(np.array_equal(h[:, 1:], hist[0][:, 1:]) for h in hist[1:])
    wall = pack_s + kernel_s
    return dict(batch=m, pack_s=pack_s, kernel_s=kernel_s, wall_s=wall, cases_per_s=m / wall,
                packed_MiB=nbytes(arrays) / 2**20, cases_identical=bool(same),
                force_std_N=float(np.std(f0)), force_max_N=float(np.max(f0)))


def measure(arch: str, batches: list[int], run_m: float, element_m: float, max_seconds: float | None,
            check_memory: bool) -> dict:
    from kernels import runtime
    from kernels.layout import pack

    runtime.init(arch)  # the caller checked that it works
    pc, short, prepare_s = build_case(run_m, element_m)
    a1, a2 = pack([pc]), pack([pc, pc])
    per_case = nbytes(a2) - nbytes(a1)
    shared = nbytes(a1) - per_case
    del a1, a2
    t0 = time.perf_counter()
    run_once(short, 1, arch)  # compile (or load the offline cache)
    compile_s = time.perf_counter() - t0
    rows, stopped = [], None
    for m in batches:
        need_dev = shared + m * per_case
        need_host = need_dev  # the batch's packed arrays (outputs included) are also on the host
        if check_memory:
            free = free_device_bytes()
            if free is not None and need_dev > MEMORY_MARGIN * free:
                stopped = (f"batch {m} needs ~{need_dev / 2**30:.2f} GiB of device memory, "
                           f"{free / 2**30:.2f} GiB free: stopped before it")
                break
        avail = available_host_bytes()
        if avail is not None and need_host > MEMORY_MARGIN * avail:
            stopped = (f"batch {m} needs ~{need_host / 2**30:.2f} GiB of host memory, "
                       f"{avail / 2**30:.2f} GiB available: stopped before it")
            break
        if max_seconds is not None and rows:
            last = rows[-1]
            predicted = last["wall_s"] * m / last["batch"]
            if predicted > max_seconds:
                stopped = f"batch {m} would take ~{predicted:.3g} s > --max-seconds {max_seconds:g}: stopped before it"
                break
        r = run_once(pc, m, arch)
        r["cases_per_s_1km"] = r["cases_per_s"] * run_m / 1000.0
        r["cases_per_s_with_prepare"] = m / (m * prepare_s + r["wall_s"])
        r["estimated_device_MiB"] = need_dev / 2**20
        rows.append(r)
        print(f"  {arch}: batch {m:5d}: {r['wall_s']:8.2f} s ({r['pack_s']:.2f} pack), "
              f"{r['cases_per_s']:9.3f} cases/s ({r['cases_per_s_with_prepare']:.3f} with preparation)",
              file=sys.stderr, flush=True)
    return dict(arch=arch, rows=rows, stopped=stopped, compile_or_cache_s=compile_s, prepare_s=prepare_s,
                n_steps=int(pc.n_steps), n_dof=int(pc.cat.n), packed_shared_MiB=shared / 2**20,
                packed_per_case_MiB=per_case / 2**20)


def cpu_side(args) -> dict | None:
    """The CPU batches, in a subprocess (this process holds the CUDA runtime)."""
    if not args.cpu_batches:
        return None
    cmd = [sys.executable, __file__, "--_cpu-only", "--batches", args.cpu_batches, "--run-m", str(args.run_m),
           "--element-m", str(args.element_m)]
    proc = subprocess.run(cmd, stdout=subprocess.PIPE, text=True)
    if proc.returncode != 0:
        print(f"warning: the CPU comparison failed (exit {proc.returncode})", file=sys.stderr)
        return None
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--batches", default=BATCHES, help="batch sizes (comma-separated), increasing")
    ap.add_argument("--max-batch", type=int, default=None, help="leave out batch sizes above this")
    ap.add_argument("--max-seconds", type=float, default=None,
                    help="stop when the next batch would take longer (linear estimate)")
    ap.add_argument("--run-m", type=float, default=1000.0, help="metres run by every case (at most 1000)")
    ap.add_argument("--element-m", type=float, default=0.25)
    ap.add_argument("--cpu-batches", default="1,4", help="CPU batch sizes side by side ('' for none)")
    ap.add_argument("--arch", default="cuda", choices=("cuda", "cpu"),
                    help="cpu: the same measurement on the CPU (checks the script without a GPU)")
    ap.add_argument("--json", action="store_true", help="last line: a JSON object with every figure")
    ap.add_argument("--_cpu-only", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()

    try:
        batches = [int(b) for b in args.batches.split(",") if b.strip()]
    except ValueError:
        ap.error(f"--batches = {args.batches!r}: expected comma-separated integers")
    if not batches or min(batches) < 1 or batches != sorted(batches):
        ap.error(f"--batches = {args.batches!r}: expected increasing integers >= 1")
    if args.max_batch is not None:
        if args.max_batch < 1:
            ap.error(f"--max-batch = {args.max_batch}: expected an integer >= 1")
        batches = [b for b in batches if b <= args.max_batch]
    if not 0 < args.run_m <= 1000:
        ap.error(f"--run-m = {args.run_m:g}: expected metres in (0, 1000]")
    if args.max_seconds is not None and args.max_seconds <= 0:
        ap.error(f"--max-seconds = {args.max_seconds:g}: expected seconds > 0")

    if args._cpu_only:
        print(json.dumps(measure("cpu", batches, args.run_m, args.element_m, None, False)))
        return 0

    from kernels import runtime

    try:
        runtime.init(args.arch)
    except runtime.ArchUnavailableError as err:
        print(f"benchmarks/gpu.py: no usable CUDA GPU here ({err}); nothing measured. Run it on a machine "
              f"with an NVIDIA GPU, its driver and a CUDA-enabled Taichi (exit code {EXIT_NO_GPU}).",
              file=sys.stderr)
        return EXIT_NO_GPU

    print(f"paper 1 km case: {args.run_m:g} m at {SPEED_KMH:g} km/h, {args.element_m:g} m elements, dt 1 ms; "
          f"{args.arch}" + (f" ({device_name()})" if args.arch == "cuda" and device_name() else ""),
          file=sys.stderr, flush=True)
    main_res = measure(args.arch, batches, args.run_m, args.element_m, args.max_seconds, args.arch == "cuda")
    cpu = cpu_side(args)

    cpu_rows = {r["batch"]: r for r in (cpu or {}).get("rows", [])}
    print()
    print(f"{'batch':>6} {args.arch + ' cases/s':>14} {'1 km cases/s':>13} {'wall s':>9} {'pack s':>7} "
          f"{'MiB':>8} {'cpu cases/s':>12} {'speed-up':>9}")
    for r in main_res["rows"]:
        c = cpu_rows.get(r["batch"])
        cs = f"{c['cases_per_s']:12.3f} {r['cases_per_s'] / c['cases_per_s']:9.2f}" if c else f"{'':>12} {'':>9}"
        print(f"{r['batch']:6d} {r['cases_per_s']:14.3f} {r['cases_per_s_1km']:13.4f} {r['wall_s']:9.2f} "
              f"{r['pack_s']:7.2f} {r['estimated_device_MiB']:8.0f} {cs}")
    for b, c in cpu_rows.items():
        if b not in {r["batch"] for r in main_res["rows"]}:
            print(f"{b:6d} {'':>14} {'':>13} {'':>9} {'':>7} {'':>8} {c['cases_per_s']:12.3f}")
    if main_res["stopped"]:
        print(f"warning: {main_res['stopped']}", file=sys.stderr)
    print(f"memory: {main_res['packed_shared_MiB']:.1f} MiB shared + {main_res['packed_per_case_MiB']:.2f} MiB "
          f"per case (packed arrays, on the device and on the host); prepare {main_res['prepare_s']:.2f} s per "
          "case (host, not in cases/s)")
    best = max(main_res["rows"], key=lambda r: r["cases_per_s"]) if main_res["rows"] else None
    agree = None
    if main_res["rows"] and cpu_rows.get(1) and main_res["rows"][0]["batch"] == 1:
        g, c = main_res["rows"][0], cpu_rows[1]
        agree = dict(std_rel_diff=abs(g["force_std_N"] - c["force_std_N"]) / c["force_std_N"],
                     max_rel_diff=abs(g["force_max_N"] - c["force_max_N"]) / c["force_max_N"])
        print(f"batch 1, {args.arch} vs cpu: contact-force std differs by {agree['std_rel_diff']:.2e}, "
              f"max by {agree['max_rel_diff']:.2e} (relative)")
    identical = all(r["cases_identical"] for r in main_res["rows"])
    print(f"every case of every {args.arch} batch equals its first case: {identical}")
    if best:
        print(f"best: batch {best['batch']}, {best['cases_per_s']:.3f} cases/s "
              f"({best['cases_per_s_1km']:.4f} 1 km cases/s)")
    if args.json:
        print(json.dumps(dict(case="paper catenary, 1 km section, 300 km/h, Faiveley CX, 1 ms",
                              run_m=args.run_m, element_m=args.element_m, device=device_name(),
                              main=main_res, cpu=cpu, best=best, cpu_vs_main_batch1=agree,
                              cases_identical=identical)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
