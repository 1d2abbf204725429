"""Throughput of the Taichi kernels against the reference solver.

    .venv/bin/python benchmarks/throughput.py [--threads 1] [--lane-widths 1,4,8]
        [--batches 1,8] [--arch cpu] [--reference-m 20] [--run-m 1000] [--json]

Case: the paper's catenary cut to a 1 km run (22 spans of its pattern, 1105 m, run
50-1050 m), ideal geometry, 0.25 m contact-wire elements, Delta t = 1 ms, Faiveley CX at
300 km/h tuned to the EN 50367 curve. The Taichi path runs batches of identical cases
(each its own case: the arithmetic does not share anything but the factorisation, as in a
sweep over speeds). The reference solver is far too slow for a 1 km run in a benchmark, so
it runs the first ``--reference-m`` metres of the same case and a quarter of that; their
difference gives its cost per metre (which does not depend on where the head is), and a
1 km case costs the short run plus that rate over the rest (the start-up counted once).
Everything runs in this process, one after another, so the figures are comparable; the
machine is shared, so read ratios. Memory per case is the growth of the peak RSS from the
compile run to the last batch, divided by its cases.

Two mixes, each one batch, run at every ``--lane-widths`` width with ``--threads`` Taichi
threads (1: what a core delivers), the widths interleaved ``--reps`` times (the median
counts), each as a sweep runs a batch at that `kernels.layout.LANE_WIDTH` (`lane_parts`:
full groups of cases of one factor whose lanes idle little run wide, the others one wide;
``lane_idle_fraction``: the share of the wide groups' lane-steps that idle):

- the study mix (what a study runs): 5 speeds 300, 320, ..., 380 km/h x {ideal on the
  nominal state (once per speed, as a study computes it), rigid and tcud per realisation} x
  ``--study-realisations`` realisations (two 3 mm waves of random length and phase at the
  key points); ``1 + R`` factors (the nominal one and one per realisation);
- the realistic mix of the earlier measurements: 8 speeds 250, 270, ..., 390 km/h on the
  ideal catenary and 8 TCUD realisations at 300 km/h, 16 cases, 9 factors.

``core_s_per_case`` is the study mix's best width's wall time per case,
``core_s_per_case_single`` one case alone (width 1), ``real_time_factor`` the study mix's
simulated seconds (every case's run at its speed) per wall second at that width.

With ``--json`` the last line is a JSON object with taichi_cases_per_s (best batch of
identical cases), reference_cases_per_s, ratio (the reference's time per 300 km/h case over
core_s_per_case), single_case_wall_s, threads, lane_width (best), factors, core_s_per_case,
core_s_per_case_single, real_time_factor, solves_per_step, full_solves_per_step and
local_solves_per_step (one 300 km/h case of the identical batches), per-width figures of both mixes (``lane_widths``:
the study mix; ``realistic_mix``), per-batch figures and memory per case.
"""

from __future__ import annotations

import argparse
import json
import statistics
import os
import resource
import time
from dataclasses import replace

import numpy as np

from kernels import layout
from sweep.catenary.presets import PRESETS
from sweep.dynamics import DynamicsSettings, prepare_case
from sweep.dynamics.batch import CaseSpec, run_cases
from sweep.dynamics.linear_model import build_linear_catenary
from sweep.dynamics.linearised import prepare_all, run_prepared_taichi
from sweep.irregularity.keypoints import keypoint_frame
from sweep.pantograph import faiveley_cx, tune_uplift

SPEED_KMH = 300.0
START_M, RUN_M = 50.0, 1000.0
MIX_SPEEDS_KMH = tuple(250.0 + 20.0 * i for i in range(8))
MIX_REALISATIONS = 8
STUDY_SPEEDS_KMH = (300.0, 320.0, 340.0, 360.0, 380.0)
STUDY_REALISATIONS = 4


def paper_1km():
    base = PRESETS["paper"]()
    n = 22
    rep = lambda t: (t * 3)[:n]  # noqa: E731
    return replace(base, span_lengths_m=rep(base.span_lengths_m), dropper_positions_m=rep(base.dropper_positions_m),
                   presag_mid_span_m=rep(base.presag_mid_span_m))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--batches", default="1,8", help="batches of identical cases")
    ap.add_argument("--threads", type=int, default=1, help="Taichi CPU threads (1: a core's throughput)")
    ap.add_argument("--lane-widths", default="1,4,8")
    ap.add_argument("--realisations", type=int, default=MIX_REALISATIONS,
                    help="TCUD realisations in the realistic mix")
    ap.add_argument("--study-realisations", type=int, default=STUDY_REALISATIONS,
                    help="realisations in the study mix (each: rigid and tcud at every speed)")
    ap.add_argument("--reps", type=int, default=1, help="interleaved repetitions of every width (median)")
    ap.add_argument("--skip-realistic", action="store_true", help="the study mix only")
    ap.add_argument("--arch", default="cpu")
    ap.add_argument("--reference-m", type=float, default=20.0)
    ap.add_argument("--element-m", type=float, default=0.25)
    ap.add_argument("--run-m", type=float, default=RUN_M,
                    help="metres each case runs (1000: the figures of the README; less for a smoke run)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    os.environ["PANTOSWEEP_TI_THREADS"] = str(args.threads)  # read when Taichi starts (kernels.runtime)

    design = paper_1km()
    state = prepare_case(design, None, "ideal", args.element_m)[0]
    p = tune_uplift(faiveley_cx(), SPEED_KMH)

    def specs(m, length_m=args.run_m):
        return [CaseSpec(f"c{i}", state, p, SPEED_KMH, START_M, START_M + length_m, None, DynamicsSettings())
                for i in range(m)]

    t0 = time.perf_counter()
    # compile (or load the cache) one wide and LANE_WIDTH wide, before the memory baseline
    run_cases(specs(max(1, layout.LANE_WIDTH) + 1, 5.0), backend="taichi", arch=args.arch)
    compile_s = time.perf_counter() - t0
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    rows, first = [], None
    for m in (int(b) for b in args.batches.split(",")):
        t0 = time.perf_counter()
        res = run_cases(specs(m), backend="taichi", arch=args.arch, max_batch=m)
        wall = time.perf_counter() - t0
        assert all(r.ok for r in res), [r.error for r in res if not r.ok]
        first = first or res[0]
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        rows.append(dict(batch=m, wall_s=wall, cases_per_s=m / wall, peak_rss_MiB=rss / 1024))
        print(f"taichi {args.arch}: batch {m:3d}: {wall:7.1f} s, {m / wall:.4f} cases/s", flush=True)
    mem_per_case_MiB = max(0.0, (rows[-1]["peak_rss_MiB"] - rss0 / 1024) / max(rows[-1]["batch"], 1))

    # The mixes, at every lane width (one prepared batch each, packed anew each time).
    kp = keypoint_frame(design)
    x = kp["x_m"].to_numpy()
    rngs = {"realistic": np.random.default_rng(13), "study": np.random.default_rng(14)}  # 13: the earlier mix's

    def offsets(mix):  # a smooth random irregularity: 2 x 3 mm waves of 20-60 m, random phases
        rng = rngs[mix]
        lam, ph = rng.uniform(20.0, 60.0, 2), rng.uniform(0.0, 2 * np.pi, 2)
        return kp.assign(offset_m=0.003 * np.sin(2 * np.pi * x[:, None] / lam + ph).sum(axis=1))

    def case(name, st, v, z_r=None):
        return CaseSpec(name, st, tune_uplift(faiveley_cx(), v), v, START_M, START_M + args.run_m, z_r,
                        DynamicsSettings())

    study = [case(f"ideal-{v:g}", state, v) for v in STUDY_SPEEDS_KMH]
    for k in range(args.study_realisations):
        off = offsets("study")
        st = prepare_case(design, off, "tcud", args.element_m)[0]
        z_r = prepare_case(design, off, "rigid", args.element_m, ideal_state=state)[1]
        study += [case(f"rigid-{k}-{v:g}", state, v, z_r) for v in STUDY_SPEEDS_KMH]
        study += [case(f"tcud-{k}-{v:g}", st, v) for v in STUDY_SPEEDS_KMH]
    mixes = {"study": prepare_all(study)}
    if not args.skip_realistic:
        tcud = [prepare_case(design, offsets("realistic"), "tcud", args.element_m)[0]
                for _ in range(args.realisations)]
        mix = [case(f"v{v:g}", state, v) for v in MIX_SPEEDS_KMH]
        mix += [CaseSpec(f"r{i}", s, p, SPEED_KMH, START_M, START_M + args.run_m, None, DynamicsSettings())
                for i, s in enumerate(tcud)]
        mixes["realistic"] = prepare_all(mix)
    widths = [int(b) for b in args.lane_widths.split(",")]
    if 1 not in widths:
        widths.insert(0, 1)
    default_width = layout.LANE_WIDTH
    for width in widths:  # compile outside the timing
        run_prepared_taichi(mixes["study"][:1], arch=args.arch, lanes=width, chunk_steps=2)

    def run_at(prepared, width):  # as a sweep runs a batch: kernels.layout.lane_parts at this width
        layout.LANE_WIDTH = width
        try:
            return run_prepared_taichi(prepared, arch=args.arch)
        finally:
            layout.LANE_WIDTH = default_width

    def n_wide(prepared, width):
        return sum(len(idx) for idx, lw in layout.lane_parts(prepared, width) if lw > 1)

    def idle(prepared, width):  # the wide groups' idle share of their lane-steps
        wide = [prepared[c] for idx, lw in layout.lane_parts(prepared, width) if lw > 1 for c in idx]
        groups = layout.group_cases(wide, width)
        slots = sum(width * max(wide[c].n_steps for c in g) for g in groups)
        return 1.0 - sum(pc.n_steps for pc in wide) / slots if slots else 0.0

    walls: dict[tuple[str, int], list[float]] = {}
    for rep in range(args.reps):
        for name, prepared in mixes.items():
            for width in widths:
                if width > 1 and n_wide(prepared, width) == 0:
                    continue  # every case one wide: width 1's run (not run again)
                t0 = time.perf_counter()
                res = run_at(prepared, width)
                wall = time.perf_counter() - t0
                assert all(code == 0 for code, _, _ in res), [code for code, _, _ in res]
                walls.setdefault((name, width), []).append(wall)
                print(f"{name} mix of {len(prepared)} cases, lane width {width:2d} (rep {rep + 1}): {wall:7.1f} s, "
                      f"{wall / len(prepared):.2f} s per case", flush=True)

    def width_rows(name):
        prepared = mixes[name]
        sim_s = sum(pc.n_steps * pc.cat.coefficients.dt for pc in prepared)
        rows_ = []
        for width in widths:
            wide = n_wide(prepared, width)
            w = walls[(name, width if wide or width == 1 else 1)]
            med = statistics.median(w)
            rows_.append(dict(lane_width=width, cases=len(prepared), factors=len({id(pc.cat) for pc in prepared}),
                              cases_run_wide=wide, lane_idle_fraction=idle(prepared, width), wall_s=med,
                              wall_s_all=w, s_per_case=med / len(prepared), real_time_factor=sim_s / med))
        return rows_

    lanes_rows = width_rows("study")
    realistic_rows = width_rows("realistic") if "realistic" in mixes else []
    t0 = time.perf_counter()
    run_prepared_taichi(mixes["study"][:1], arch=args.arch, lanes=1)
    single_s = time.perf_counter() - t0
    best_lanes = min(lanes_rows, key=lambda x: x["s_per_case"])

    ref_walls = []
    for length_m in (args.reference_m / 4, args.reference_m):
        t0 = time.perf_counter()
        r = run_cases(specs(1, length_m), backend="reference")[0]
        ref_walls.append(time.perf_counter() - t0)
        assert r.ok, r.error
    per_m = (ref_walls[1] - ref_walls[0]) / (0.75 * args.reference_m)
    ref_case_s = ref_walls[0] + per_m * (args.run_m - args.reference_m / 4)
    print(f"reference: {args.reference_m / 4:g} m in {ref_walls[0]:.1f} s, {args.reference_m:g} m in "
          f"{ref_walls[1]:.1f} s -> {ref_case_s:.0f} s per {args.run_m:g} m case", flush=True)
    # What one step costs the kernels: its linear system and solves per step.
    cat = build_linear_catenary(state, DynamicsSettings())
    n_steps = len(first.output.t_s) - 1
    o = first.output
    full = o.solves if o.full_solves is None else o.full_solves
    step = dict(steps=n_steps, dofs=cat.n, factor_nnz=int(len(cat.factor_arrays()["L_val"])),
                solves_per_step=float(o.solves[1:].mean()), full_solves_per_step=float(full[1:].mean()),
                local_solves_per_step=float((o.solves[1:] - full[1:]).mean()),
                ms_per_step=1e3 * first.wall_s / n_steps)
    print(f"one case (first batch): {n_steps} steps, {step['ms_per_step']:.2f} ms per step (packing and kernel), "
          f"{step['solves_per_step']:.2f} solves per step ({step['full_solves_per_step']:.2f} full, "
          f"{step['local_solves_per_step']:.2f} local); {cat.n} DOFs, {step['factor_nnz']} nonzeros per "
          "triangular factor", flush=True)

    best = max(rows, key=lambda x: x["cases_per_s"])
    core_s = best_lanes["s_per_case"]
    out = dict(
        case=f"paper catenary, {args.run_m:g} m run, 300 km/h, 0.25 m, 1 ms, Faiveley CX",
        arch=args.arch, element_m=args.element_m,
        taichi_cases_per_s=best["cases_per_s"], taichi_best_batch=best["batch"],
        reference_cases_per_s=1.0 / ref_case_s, ratio=ref_case_s / core_s,
        ratio_identical_batches=best["cases_per_s"] * ref_case_s,
        threads=args.threads, lane_width=best_lanes["lane_width"], factors=best_lanes["factors"],
        core_s_per_case=core_s, core_s_per_case_single=single_s, real_time_factor=best_lanes["real_time_factor"],
        lane_widths=lanes_rows, realistic_mix=realistic_rows, study_cases=len(mixes["study"]),
        single_case_wall_s=rows[0]["wall_s"] if rows[0]["batch"] == 1 else None,
        compile_or_cache_s=compile_s, memory_per_case_MiB=mem_per_case_MiB, batches=rows,
        reference_run_m=[args.reference_m / 4, args.reference_m], reference_wall_s=ref_walls, **step,
    )
    for name, rws in (("study", lanes_rows), ("realistic", realistic_rows)):
        for r in rws:
            print(f"{name} mix: width {r['lane_width']} ({r['cases_run_wide']} of {r['cases']} cases wide, "
                  f"{100 * r['lane_idle_fraction']:.0f} % of their lane-steps idle): "
                  f"{r['s_per_case']:.2f} s per case (median of {len(r['wall_s_all'])}), real-time factor "
                  f"{r['real_time_factor']:.3f}")
    print(f"core s per case {core_s:.2f} (lane width {best_lanes['lane_width']}, {args.threads} thread(s)), alone "
          f"{single_s:.2f}; ratio (reference / core s per case) = {out['ratio']:.1f}; memory per case ~ "
          f"{mem_per_case_MiB:.1f} MiB")
    if args.json:
        print(json.dumps(out))


if __name__ == "__main__":
    main()
