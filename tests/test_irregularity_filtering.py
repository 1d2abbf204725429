"""The irregularity low-pass (paper step 1): frequency response in the pass and stop bands,
measured on sinusoids and from the filter's coefficients, and zero phase. The cut-off is
the −3 dB point of the filter as applied (docs/model.md#filter-convention); `tests/test_signal.py` checks the
convention for both filters and both modes."""

from __future__ import annotations

import numpy as np
import pytest

from sweep.irregularity.filtering import lowpass_gain, lowpass_irregularity
from sweep.signal import zero_phase_design_factor

STEP_M = 0.1
CUTOFF = 0.13


def _butterworth_squared(f, order=4):
    """The analogue zero-phase gain with the single pass designed at 1.1165 n_c."""
    fd = CUTOFF * zero_phase_design_factor(order)
    return 1.0 / (1.0 + (f / fd) ** (2 * order))


def test_gain_from_coefficients():
    """|H|^2 of the order-4 filter at 0.13 1/m on a 0.1 m grid: 1 - 1e-3 or more at
    0.05 1/m, 1/sqrt(2) +/- 0.5 % at the cut-off, <= 2e-4 at 0.5 1/m; within 0.5 % (pass
    band) and a factor 1.2 (stop band) of the analogue Butterworth."""
    g = lowpass_gain(np.array([0.05, CUTOFF, 0.5]), STEP_M, CUTOFF, 4)
    assert g[0] >= 0.999
    assert g[1] == pytest.approx(1 / np.sqrt(2), rel=0.005)
    assert g[2] <= 2e-4
    assert g[0] == pytest.approx(_butterworth_squared(0.05), rel=5e-3)
    assert 1 / 1.2 < g[2] / _butterworth_squared(0.5) < 1.2


@pytest.mark.parametrize("freq, lo, hi", [(0.02, 0.9999, 1.0001), (0.05, 0.999, 1.0001), (0.5, 0.0, 2e-4), (1.0, 0.0, 2e-6)])
def test_gain_measured_on_sinusoids(freq, lo, hi):
    """A unit sinusoid over 1500 m, filtered, has its amplitude (fit away from 100 m at each
    end) multiplied by a gain in [lo, hi]: pass band 0.02 and 0.05 1/m, stop band 0.5 and
    1 1/m."""
    x = np.arange(0, 1500.0, STEP_M)
    y = np.sin(2 * np.pi * freq * x + 0.3)
    yf = lowpass_irregularity(y, STEP_M, CUTOFF, 4)
    inner = (x > 100) & (x < 1400)
    basis = np.column_stack([np.sin(2 * np.pi * freq * x + 0.3), np.cos(2 * np.pi * freq * x + 0.3)])[inner]
    (a, b), *_ = np.linalg.lstsq(basis, yf[inner], rcond=None)
    assert lo <= np.hypot(a, b) <= hi


def test_zero_phase():
    """A pass-band sinusoid (0.05 1/m) comes out in phase: the out-of-phase (cosine)
    component of the filtered signal is below 1e-6 of the amplitude, and the filtered
    signal equals gain * input within 1e-4 away from the ends."""
    x = np.arange(0, 1500.0, STEP_M)
    y = np.sin(2 * np.pi * 0.05 * x)
    yf = lowpass_irregularity(y, STEP_M, CUTOFF, 4)
    inner = (x > 100) & (x < 1400)
    cos_part = np.mean(yf[inner] * np.cos(2 * np.pi * 0.05 * x[inner])) * 2
    assert abs(cos_part) < 1e-6
    g = lowpass_gain(np.array([0.05]), STEP_M, CUTOFF, 4)[0]
    assert np.max(np.abs(yf[inner] - g * y[inner])) < 1e-4


@pytest.mark.parametrize("mode", ["zero_phase", "causal"])
def test_order_and_edges(mode):
    """A higher order is steeper: gain at 0.2 1/m is lower for order 8 than order 2. A
    constant passes unchanged to 1e-12 everywhere, ends included (odd padding; the causal
    pass starts from the first sample's steady state)."""
    g2 = lowpass_gain(np.array([0.2]), STEP_M, CUTOFF, 2, mode)[0]
    g8 = lowpass_gain(np.array([0.2]), STEP_M, CUTOFF, 8, mode)[0]
    assert g8 < g2
    c = np.full(3000, 0.0042)
    np.testing.assert_allclose(lowpass_irregularity(c, STEP_M, CUTOFF, 4, mode), c, atol=1e-12)
