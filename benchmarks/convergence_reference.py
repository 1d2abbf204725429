"""Convergence study of the reference dynamics solver in time step and contact-wire
element length (the default time step and contact-wire element length come from this
table).

    .venv/bin/python benchmarks/convergence_reference.py [--out docs/convergence_reference.md]

Case: the paper preset cut to 5 spans (pattern 50, 55, 48, 52, 45 m), ideal geometry,
Faiveley CX tuned to the EN 50367 curve at 300 km/h (157.3 N), run from 50 m to 200 m,
statistics (docs/model.md#statistics: 20 Hz zero-phase low-pass) over 100-200 m. Differences are relative
to the finest run of each column/row. Runs one after another in this process; the wall
times are only indicative (shared machine).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from convergence_kernel import five_spans  # the same 5-span case (benchmarks/ is on sys.path)

from sweep.dynamics import DynamicsSettings, prepare_case, simulate
from sweep.pantograph import faiveley_cx, tune_uplift
from sweep.stats import force_statistics

SPEED_KMH = 300.0
RUN_M = (50.0, 200.0)
WINDOW_M = (100.0, 200.0)


def run(h_m: float, dt_s: float, design, pantograph):
    state, _ = prepare_case(design, None, "ideal", h_m)
    t0 = time.perf_counter()
    r = simulate(state, pantograph, SPEED_KMH, *RUN_M, DynamicsSettings(time_step_s=dt_s))
    wall = time.perf_counter() - t0
    s = force_statistics(r.contact_force_N, r.x_m, dt_s, WINDOW_M)
    return s, wall, float(r.solves[1:].mean()), float(r.steady_arm_max_uplift_m.max())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="docs/convergence_reference.md")
    args = ap.parse_args()
    design = five_spans()
    p = tune_uplift(faiveley_cx(), SPEED_KMH)
    grid = [(0.5, 2e-3), (0.5, 1e-3), (0.5, 5e-4), (0.25, 2e-3), (0.25, 1e-3), (0.25, 5e-4), (0.125, 1e-3)]
    rows = []
    for h, dt in grid:
        s, wall, it, up = run(h, dt, design, p)
        rows.append((h, dt, s, wall, it, up))
        print(f"h={h} m dt={dt * 1e3:g} ms: mean {s['mean_N']:.2f} N, std {s['std_N']:.3f} N, "
              f"max {s['max_N']:.1f} N, min {s['min_N']:.1f} N, uplift {up * 1e3:.1f} mm, "
              f"{it:.2f} Newton it./step, {wall:.1f} s", flush=True)
    ref = {(h, dt): s for h, dt, s, *_ in rows}
    lines = [
        "# Reference solver: time-step and mesh convergence",
        "",
        "Produced by `.venv/bin/python benchmarks/convergence_reference.py` (paper preset cut to",
        "5 spans, ideal geometry, Faiveley CX tuned to 157.3 N at 300 km/h, run 50-200 m,",
        "statistics of the 20 Hz filtered contact force over 100-200 m).",
        "",
        "| element (m) | dt (ms) | mean (N) | std (N) | std vs finest dt, same element | std vs 0.125 m, same dt | max (N) | min (N) | max steady-arm uplift (mm) | Newton it./step | wall (s) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for h, dt, s, wall, it, up in rows:
        fin_dt = min(d for (hh, d) in ref if hh == h)
        # Blank where the row is its own reference (or has none).
        d_dt = "" if dt == fin_dt else f"{100 * (s['std_N'] / ref[(h, fin_dt)]['std_N'] - 1):+.2f} %"
        d_h = "" if h == 0.125 or (0.125, dt) not in ref else \
            f"{100 * (s['std_N'] / ref[(0.125, dt)]['std_N'] - 1):+.2f} %"
        lines.append(
            f"| {h} | {dt * 1e3:g} | {s['mean_N']:.2f} | {s['std_N']:.3f} | {d_dt} | {d_h} | {s['max_N']:.1f} | "
            f"{s['min_N']:.1f} | {up * 1e3:.1f} | {it:.2f} | {wall:.0f} |"
        )
    sd = lambda h, dt: ref[(h, dt)]["std_N"]  # noqa: E731
    lines += [
        "",
        f"Reading: at 0.25 m elements σ moves by {100 * (sd(0.25, 5e-4) / sd(0.25, 1e-3) - 1):+.2f} % from "
        f"Δt = 1 to 0.5 ms, and by {100 * (sd(0.125, 1e-3) / sd(0.25, 1e-3) - 1):+.2f} % from 0.25 to 0.125 m "
        f"elements at 1 ms; 0.5 m elements at 2 ms are off by {100 * (sd(0.5, 2e-3) / sd(0.5, 5e-4) - 1):+.2f} %. "
        "The defaults (Δt = 1 ms, 0.25 m) come from this table. The wall times are of one process "
        "on a shared machine (indicative only).",
    ]
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
