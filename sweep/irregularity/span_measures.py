"""Measures of a profile's span-locked structure (docs/paper_reproduction.md): the shape it
repeats span after span and its mid-span sag term, which the TCUD method builds into the
catenary and a random-phase PSD model cannot keep (`sweep.irregularity.span_locked` can).

``profile`` is a callable chainage (m) -> offset (m), e.g. a realisation's key-point profile;
the spans are those of ``design`` that lie inside ``window_m``.
"""

from __future__ import annotations

import numpy as np

XI = np.linspace(0.0, 1.0, 101)  # normalised position in a span


def span_shape(design, profile, window_m) -> np.ndarray:
    """``profile`` sampled at `XI` of every span inside the window, averaged over the spans."""
    sx = np.asarray(design.support_x_m, float)
    spans = [(a, b) for a, b in zip(sx[:-1], sx[1:]) if a >= window_m[0] - 1e-9 and b <= window_m[1] + 1e-9]
    return np.mean([profile(a + XI * (b - a)) for a, b in spans], axis=0)


def synchronous_rms_mm(design, profile, window_m) -> float:
    """RMS (mm) of the span-synchronous part of ``profile`` (`span_shape`, mean removed)."""
    shape = span_shape(design, profile, window_m)
    return float(1e3 * np.sqrt(np.mean((shape - shape.mean()) ** 2)))


def span_sag_mm(design, profile, window_m) -> float:
    """The signed mid-span sag term of `span_shape`: ``a`` of the least-squares fit
    ``a sin(pi xi) + c`` (mm; negative: the wire lower mid-span, i.e. more pre-sag)."""
    shape = span_shape(design, profile, window_m)
    xi = XI
    (amp, _), *_ = np.linalg.lstsq(np.column_stack([np.sin(np.pi * xi), np.ones_like(xi)]), shape, rcond=None)
    return float(1e3 * amp)


def second_difference_rms_mm(design, profile, window_m) -> float:
    """RMS (mm) of the second difference of the key-point offsets inside the window: how
    jagged the offsets are from one key point to the next."""
    x = np.asarray(design.keypoints()["x_m"], float)
    x = x[(x >= window_m[0]) & (x <= window_m[1])]
    return float(1e3 * np.sqrt(np.mean(np.diff(profile(x), 2) ** 2)))


def total_rms_mm(profile, window_m) -> float:
    x = np.linspace(window_m[0], window_m[1], 4001)
    z = profile(x)
    return float(1e3 * np.sqrt(np.mean((z - z.mean()) ** 2)))
