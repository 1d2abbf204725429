#!/usr/bin/env python
"""Generate ``data/synthetic_contact_wire_record.csv``: a SYNTHETIC, "measured-like"
contact-wire height record for the paper's catenary section. It is NOT measured data: no
public measured record was found (docs/model.md#irregularity-processing), so the pipeline
ships this one to run end to end.

    python data/make_synthetic_record.py            # rewrites the CSV beside this script
    python data/make_synthetic_record.py --out FILE

Geometry: the numbers of the "paper" preset (`sweep.catenary.presets.paper`, checked
against it when the package is importable): spans 50, 55, 48, 52, 45, 55, 50, 42, 53, 50 m three times (1500 m),
droppers 5 m from each support then at most 10 m apart, contact height 5.3 m, parabolic
pre-sag span/1000.

Record: chainage -20 m to 1530 m at 0.1 m (the 1500 m section plus run-in at both ends),
height = design height (5.3 m minus pre-sag; 5.3 m outside the section) + irregularity::

    registration errors   height error at every support, N(0, 2 mm), half-cosine blend
    span sag error        -(1.5 mm + N(0, 1 mm)) * sin(pi * xi) per span (xi in [0, 1])
    half-span component   (0.6 mm + N(0, 0.8 mm)) * sin(2 pi * xi) per span
    dropper errors        N(0, 0.8 mm) at every dropper, cubic spline through the
                          keypoints (supports carry the registration error)
    gravity sag           the wire sagging between neighbouring clamp points,
                          -w s^2 / (8 T) * 4 eta (1 - eta) with w = 1.08 * 9.81 N/m,
                          T = 27 kN, s the clamp spacing, eta in [0, 1] (zero at clamps)
    measurement noise     white N(0, 0.6 mm), high-passed at 0.15 1/m (order 4, zero phase)
    dropouts              3 short runs of empty cells (0.3, 0.8 and 1.5 m)

Heights are rounded to 0.1 mm. Fixed seed ``SEED``: the output is the same on every run.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from scipy import interpolate, signal

SEED = 20240613
STEP_M = 0.1
X_START_M = -20.0
X_END_M = 1530.0
OUT = Path(__file__).with_name("synthetic_contact_wire_record.csv")

SPAN_PATTERN_M = (50.0, 55.0, 48.0, 52.0, 45.0, 55.0, 50.0, 42.0, 53.0, 50.0)
CONTACT_HEIGHT_M = 5.3
PRESAG_SPAN_FRACTION = 1e-3
WIRE_WEIGHT_N_M = 1.08 * 9.81
WIRE_TENSION_N = 27_000.0
DROPOUTS_M = ((312.4, 0.8), (861.0, 1.5), (1204.7, 0.3))  # (start chainage, length)


def _dropper_layout(span_m: float, end_distance_m: float, max_spacing_m: float) -> tuple[float, ...]:
    """Same rule as `sweep.catenary.design.dropper_layout` (kept here so the script runs alone)."""
    inner_m = span_m - 2.0 * end_distance_m
    n_gaps = max(1, int(np.ceil(inner_m / max_spacing_m - 1e-9)))
    return tuple(float(v) for v in end_distance_m + inner_m * np.arange(n_gaps + 1) / n_gaps)


def _geometry():
    """(span lengths, per-span dropper positions, design-height function) from the paper
    preset's numbers; if the package is importable, check its "paper" preset still agrees
    (if not, the record no longer matches the preset: regenerate deliberately)."""
    spans = SPAN_PATTERN_M * 3
    droppers = tuple(_dropper_layout(s, 5.0, 10.0) for s in spans)
    starts = np.concatenate([[0.0], np.cumsum(spans)])

    def design_height_m(x):
        x = np.asarray(x, dtype=float)
        k = np.clip(np.searchsorted(starts, x, side="right") - 1, 0, len(spans) - 1)
        L = np.asarray(spans)[k]
        xi = np.clip((x - starts[k]) / L, 0.0, 1.0)
        return CONTACT_HEIGHT_M - 4.0 * PRESAG_SPAN_FRACTION * L * xi * (1.0 - xi)

    try:
        from sweep.catenary.presets import paper
    except ImportError:
        return spans, droppers, design_height_m
    d = paper()
    xs = np.linspace(-20.0, 1530.0, 3101)
    same = (
        tuple(d.span_lengths_m) == spans
        and all(np.allclose(a, b) for a, b in zip(d.dropper_positions_m, droppers))
        and np.allclose(d.design_height_m(xs), design_height_m(xs), atol=1e-12)
    )
    if not same:
        raise SystemExit("the 'paper' preset no longer matches this script's numbers: update both together")
    return spans, droppers, design_height_m


def synthetic_irregularity(x_m: np.ndarray, spans, droppers, seed: int = SEED) -> np.ndarray:
    """The synthetic irregularity (m) at chainages ``x_m`` (see the module docstring)."""
    rng = np.random.default_rng(seed)
    spans = np.asarray(spans, dtype=float)
    n = spans.size
    starts = np.concatenate([[0.0], np.cumsum(spans)])
    k = np.clip(np.searchsorted(starts, x_m, side="right") - 1, 0, n - 1)
    xi = np.clip((x_m - starts[k]) / spans[k], 0.0, 1.0)
    inside = (x_m >= 0.0) & (x_m <= starts[-1])

    reg = rng.normal(0.0, 2.0e-3, n + 1)
    blend = 0.5 * (1.0 - np.cos(np.pi * xi))
    r = reg[k] * (1.0 - blend) + reg[k + 1] * blend
    r = np.where(x_m < 0.0, reg[0], np.where(x_m > starts[-1], reg[-1], r))

    sag = 1.5e-3 + rng.normal(0.0, 1.0e-3, n)
    half = 0.6e-3 + rng.normal(0.0, 0.8e-3, n)
    r = r + inside * (-sag[k] * np.sin(np.pi * xi) + half[k] * np.sin(2.0 * np.pi * xi))

    xd = np.concatenate([starts[j] + np.asarray(p) for j, p in enumerate(droppers)])
    ed = rng.normal(0.0, 0.8e-3, xd.size)
    kx = np.concatenate([starts, xd])
    ke = np.concatenate([np.zeros(n + 1), ed])
    order = np.argsort(kx)
    kx, ke = kx[order], ke[order]
    spline = interpolate.CubicSpline(kx, ke, bc_type="natural")
    r = r + inside * spline(np.clip(x_m, 0.0, starts[-1]))

    j = np.clip(np.searchsorted(kx, x_m, side="right") - 1, 0, kx.size - 2)
    s = kx[j + 1] - kx[j]
    eta = np.clip((x_m - kx[j]) / s, 0.0, 1.0)
    c = WIRE_WEIGHT_N_M * s**2 / (8.0 * WIRE_TENSION_N)
    r = r - inside * c * 4.0 * eta * (1.0 - eta)

    noise = rng.normal(0.0, 0.6e-3, x_m.size)
    sos = signal.butter(4, 0.15, btype="high", fs=1.0 / STEP_M, output="sos")
    return r + signal.sosfiltfilt(sos, noise)


def make_record(seed: int = SEED) -> tuple[str, dict]:
    """The CSV text and a few summary numbers."""
    n = int(round((X_END_M - X_START_M) / STEP_M)) + 1
    x = np.round(X_START_M + STEP_M * np.arange(n), 1)
    spans, droppers, design_height_m = _geometry()
    irr = synthetic_irregularity(x, spans, droppers, seed)
    h = np.round(design_height_m(x) + irr, 4)
    missing = np.zeros(n, dtype=bool)
    for a, length in DROPOUTS_M:
        missing |= (x >= a - 1e-9) & (x < a + length - 1e-9)
    header = [
        "# SYNTHETIC contact-wire height record -- NOT measured data (no public measured record exists).",
        f"# generator: data/make_synthetic_record.py, seed {SEED}; regenerate: python data/make_synthetic_record.py",
        "# catenary: the 'paper' preset: 30 spans, 1500 m, contact height 5.3 m, parabolic pre-sag span/1000",
        "# chainage: metres from the first support of the section, step 0.1 m, -20 m to 1530 m",
        "# units: m",
        "# kind: height",
        "# components: registration errors, span sag, half-span, dropper errors, gravity sag between"
        " droppers, measurement noise above 0.13 1/m; 3 dropouts (empty cells)",
        "chainage_m,height_m",
    ]
    rows = [f"{xi:.1f}," if m else f"{xi:.1f},{hi:.4f}" for xi, hi, m in zip(x, h, missing)]
    inside = (x >= 0) & (x <= 1500.0)
    summary = {"rows": n, "missing": int(missing.sum()), "irregularity_rms_m": float(np.sqrt(np.mean(irr[inside] ** 2))),
               "irregularity_mean_m": float(np.mean(irr[inside]))}
    return "\n".join(header + rows) + "\n", summary


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args(argv)
    text, summary = make_record()
    args.out.write_text(text, encoding="utf-8")
    print(f"wrote {args.out} ({len(text)} bytes): {summary}")


if __name__ == "__main__":
    main()
