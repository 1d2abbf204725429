"""Convergence study of the Taichi kernels in time step and contact-wire element length,
and their agreement with the reference solver (the default time step and contact-wire element length come
from this table).

    .venv/bin/python benchmarks/convergence_kernel.py [--out docs/convergence_kernel.md] [--arch cpu]

Same case as `benchmarks/convergence_reference.py`: the paper preset cut to 5 spans, ideal
geometry, Faiveley CX tuned to the EN 50367 curve at 300 km/h, run 50-200 m, statistics
of the 20 Hz filtered contact force over 100-200 m. All grid points run in one batch.
The last section runs the reference solver on the default point (0.25 m, 1 ms) and
compares the two contact-force histories.
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from sweep.catenary.presets import PRESETS
from sweep.dynamics import DynamicsSettings, LinearisedSettings, prepare_case
from sweep.dynamics.batch import CaseSpec, run_cases
from sweep.pantograph import faiveley_cx, tune_uplift
from sweep.stats import force_statistics
from sweep.stats.contact import lowpass_force

SPEED_KMH = 300.0
RUN_M = (50.0, 200.0)
WINDOW_M = (100.0, 200.0)
GRID = [(0.5, 2e-3), (0.5, 1e-3), (0.5, 5e-4), (0.25, 2e-3), (0.25, 1e-3), (0.25, 5e-4),
        (0.125, 2e-3), (0.125, 1e-3), (0.125, 5e-4)]


def five_spans():
    base = PRESETS["paper"]()
    return replace(base, span_lengths_m=base.span_lengths_m[:5], dropper_positions_m=base.dropper_positions_m[:5],
                   presag_mid_span_m=base.presag_mid_span_m[:5])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="docs/convergence_kernel.md")
    ap.add_argument("--arch", default="cpu")
    args = ap.parse_args()
    design = five_spans()
    p = tune_uplift(faiveley_cx(), SPEED_KMH)
    states = {h: prepare_case(design, None, "ideal", h)[0] for h in sorted({h for h, _ in GRID})}
    specs = [CaseSpec(f"{h}-{dt}", states[h], p, SPEED_KMH, *RUN_M, None, DynamicsSettings(time_step_s=dt))
             for h, dt in GRID]
    t0 = time.perf_counter()
    res = run_cases(specs, backend="taichi", arch=args.arch, max_batch=len(specs))
    wall = time.perf_counter() - t0
    stats = {}
    for (h, dt), r in zip(GRID, res):
        assert r.ok, r.error
        o = r.output
        s = force_statistics(o.contact_force_N, o.x_m, dt, WINDOW_M)
        stats[(h, dt)] = (s, float(o.solves[1:].mean()), float(o.steady_arm_max_uplift_m.max()))
        print(f"h={h} m dt={dt * 1e3:g} ms: mean {s['mean_N']:.2f} N, std {s['std_N']:.3f} N", flush=True)

    lines = [
        "# Taichi kernels: time-step and mesh convergence, agreement with the reference",
        "",
        "Produced by `.venv/bin/python benchmarks/convergence_kernel.py` (paper preset cut to",
        "5 spans, ideal geometry, Faiveley CX tuned to 157.3 N at 300 km/h, run 50-200 m,",
        f"statistics of the 20 Hz filtered contact force over 100-200 m). The {len(GRID)} runs",
        f"went in one batch: {wall:.0f} s of wall time in all on this machine.",
        "",
        "| element (m) | dt (ms) | mean (N) | std (N) | std vs 0.5 ms, same element | std vs 0.125 m, same dt | max (N) | min (N) | max steady-arm uplift (mm) | iterations/step |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for h, dt in GRID:
        s, it, up = stats[(h, dt)]
        d_dt = 100 * (s["std_N"] / stats[(h, 5e-4)][0]["std_N"] - 1)
        d_h = 100 * (s["std_N"] / stats[(0.125, dt)][0]["std_N"] - 1)
        lines.append(f"| {h} | {dt * 1e3:g} | {s['mean_N']:.2f} | {s['std_N']:.3f} | {d_dt:+.2f} % | {d_h:+.2f} % | "
                     f"{s['max_N']:.1f} | {s['min_N']:.1f} | {up * 1e3:.1f} | {it:.2f} |")

    sd = lambda h, dt: stats[(h, dt)][0]["std_N"]  # noqa: E731
    lines += [
        "",
        f"Reading: at 0.25 m elements, halving Δt from 1 ms moves σ by {100 * (sd(0.25, 5e-4) / sd(0.25, 1e-3) - 1):+.2f} %; "
        f"at 1 ms, halving the element from 0.25 m moves it by {100 * (sd(0.125, 1e-3) / sd(0.25, 1e-3) - 1):+.2f} %. "
        "The defaults (`DynamicsSettings.time_step_s` = 1 ms, `mesh.contact_element_m` = 0.25 m) "
        "come from this table; 0.5 m elements need Δt <= 1 ms.",
    ]

    # Agreement with the reference solver at the default point.
    h, dt = 0.25, 1e-3
    t0 = time.perf_counter()
    ref = run_cases([specs[GRID.index((h, dt))]], backend="reference")[0]
    ref_wall = time.perf_counter() - t0
    assert ref.ok, ref.error
    k = res[GRID.index((h, dt))].output
    r = ref.output
    m = (k.x_m >= WINDOW_M[0]) & (k.x_m <= WINDOW_M[1])
    diff = lowpass_force(k.contact_force_N, dt) - lowpass_force(r.contact_force_N, dt)
    rms = float(np.sqrt(np.mean(diff[m] ** 2)))
    sk = stats[(h, dt)][0]
    sr = force_statistics(r.contact_force_N, r.x_m, dt, WINDOW_M)
    lines += [
        "",
        f"## Against the reference solver (0.25 m, 1 ms; reference run {ref_wall:.0f} s)",
        "",
        "| quantity | kernels | reference | difference |",
        "|---|---|---|---|",
        f"| mean (N) | {sk['mean_N']:.3f} | {sr['mean_N']:.3f} | {100 * (sk['mean_N'] / sr['mean_N'] - 1):+.3f} % |",
        f"| std (N) | {sk['std_N']:.3f} | {sr['std_N']:.3f} | {100 * (sk['std_N'] / sr['std_N'] - 1):+.3f} % |",
        f"| max (N) | {sk['max_N']:.2f} | {sr['max_N']:.2f} | {sk['max_N'] - sr['max_N']:+.2f} N |",
        f"| min (N) | {sk['min_N']:.2f} | {sr['min_N']:.2f} | {sk['min_N'] - sr['min_N']:+.2f} N |",
        f"| RMS of the filtered-force difference | {rms:.3f} N | | {100 * rms / sr['std_N']:.2f} % of std |",
        f"| max steady-arm uplift (mm) | {1e3 * k.steady_arm_max_uplift_m.max():.2f} | "
        f"{1e3 * r.steady_arm_max_uplift_m.max():.2f} | |",
        "",
    ]
    # Messenger-wire mesh (nodes at the droppers only = the default, or every 2, 1, 0.5 m).
    mw_specs = [CaseSpec(f"mw-{mw}", prepare_case(design, None, "ideal", 0.25, messenger_element_m=mw)[0], p,
                         SPEED_KMH, *RUN_M, None, DynamicsSettings()) for mw in (2.0, 1.0, 0.5)]
    mw_res = [res[GRID.index((0.25, 1e-3))]] + run_cases(mw_specs, backend="taichi", arch=args.arch,
                                                         max_batch=len(mw_specs))
    lines += [
        "## Messenger-wire mesh (0.25 m contact-wire elements, 1 ms)",
        "",
        "| messenger elements | mean (N) | std (N) | max (N) | min (N) | max steady-arm uplift (mm) |",
        "|---|---|---|---|---|---|",
    ]
    for label, r in zip(("nodes at droppers and supports (default)", "2 m", "1 m", "0.5 m"), mw_res):
        assert r.ok, r.error
        o = r.output
        s = force_statistics(o.contact_force_N, o.x_m, 1e-3, WINDOW_M)
        lines.append(f"| {label} | {s['mean_N']:.2f} | {s['std_N']:.3f} | {s['max_N']:.1f} | {s['min_N']:.1f} | "
                     f"{1e3 * o.steady_arm_max_uplift_m.max():.1f} |")
    lines += [
        "",
        "Reading: the messenger mesh is not converged the way Δt and the contact-wire element are:",
        "with nodes at the droppers only, each messenger element is a massless spring and its",
        "string modes between droppers are missing. Here it moves σ by about 1 % and the",
        "steady-arm uplift by about 5 %; for the EN 50318 model (docs/en50318.md) it matters",
        "more, and the validation uses 0.25 m messenger elements. Set `mesh.messenger_element_m`",
        "for results that need the uplift to better than a few per cent.",
        "",
    ]
    # Window of the second-order cable force around the head (LinearisedSettings.geometric_window_m).
    windows = (math.inf, 120.0, 60.0, 30.0, 15.0)
    w_specs = [replace(specs[GRID.index((h, dt))], case_id=f"win-{w}",
                       settings=DynamicsSettings(linearised=LinearisedSettings(geometric_window_m=w))) for w in windows]
    w_specs.append(replace(specs[GRID.index((h, dt))], case_id="linear",
                           settings=DynamicsSettings(
                               linearised=LinearisedSettings(geometric_nonlinearity=False))))
    w_res = run_cases(w_specs, backend="taichi", arch=args.arch, max_batch=len(w_specs))
    lines += [
        "## Window of the second-order cable force (0.25 m, 1 ms, against the reference)",
        "",
        "The cables' second-order force is evaluated for the elements within",
        "`geometric_window_m` of the head only (default 120 m, two spans each side).",
        "",
        "| window (m) | mean vs reference | std vs reference | max vs reference (N) | min vs reference (N) | RMS of the filtered-force difference | solves/step |",
        "|---|---|---|---|---|---|---|",
    ]
    for label, r in zip([f"{w:g}" for w in windows] + ["none (purely linear cables)"], w_res):
        assert r.ok, r.error
        o = r.output
        s = force_statistics(o.contact_force_N, o.x_m, dt, WINDOW_M)
        d = lowpass_force(o.contact_force_N, dt) - lowpass_force(ref.output.contact_force_N, dt)
        rms_w = float(np.sqrt(np.mean(d[m] ** 2)))
        lines.append(f"| {label} | {100 * (s['mean_N'] / sr['mean_N'] - 1):+.3f} % | "
                     f"{100 * (s['std_N'] / sr['std_N'] - 1):+.3f} % | {s['max_N'] - sr['max_N']:+.2f} | "
                     f"{s['min_N'] - sr['min_N']:+.2f} | {100 * rms_w / sr['std_N']:.3f} % of std | "
                     f"{o.solves[1:].mean():.2f} |")
    lines += [
        "",
        "Reading: beyond two spans from the head the wires move too little for their",
        "second-order force to matter; the window makes that force's cost independent of the",
        "section's length (benchmarks/throughput.py).",
        "",
    ]
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
