"""The filter convention (docs/model.md#filter-convention): a cut-off is the −3 dB point of the filter as applied,
for both filters (contact force in Hz, irregularity in 1/m) and both modes, measured on
sinusoids through the functions the statistics and the pipeline call."""

from __future__ import annotations

import numpy as np
import pytest

from sweep.irregularity.filtering import lowpass_irregularity
from sweep.signal import LowPass, zero_phase_design_factor
from sweep.stats.contact import lowpass_force

# (filter function, sample step, cut-off): the force at 1 ms and 20 Hz, the irregularity
# on its 0.1 m grid at 0.13 1/m.
FILTERS = {
    "force": (lambda y, mode: lowpass_force(y, 1e-3, 20.0, 4, mode), 1e-3, 20.0),
    "irregularity": (lambda y, mode: lowpass_irregularity(y, 0.1, 0.13, 4, mode), 0.1, 0.13),
}


def _amplitude_and_lag(y, yf, freq, x):
    """Amplitude ratio and phase lag (rad) of yf against the unit sinusoid y, fitted over
    the middle 70 % (away from the edge transients)."""
    n = len(x)
    inner = slice(int(0.15 * n), int(0.85 * n))
    w = 2 * np.pi * freq * x[inner]
    basis = np.column_stack([np.sin(w), np.cos(w)])
    (a, b), *_ = np.linalg.lstsq(basis, yf[inner], rcond=None)
    return np.hypot(a, b), -np.arctan2(b, a)


def test_design_frequency_of_order_4():
    """Order 4, zero-phase: designed at 1.1165 f_c (22.33 Hz for 20 Hz); causal at f_c."""
    assert zero_phase_design_factor(4) == pytest.approx(1.1165, abs=1e-4)
    assert LowPass(20.0, 4, "zero_phase").design_frequency == pytest.approx(22.33, abs=0.005)
    assert LowPass(20.0, 4, "causal").design_frequency == 20.0


@pytest.mark.parametrize("mode", ["zero_phase", "causal"])
@pytest.mark.parametrize("which", sorted(FILTERS))
def test_sinusoid_at_the_cutoff_comes_out_at_minus_3_db(which, mode):
    """A unit sinusoid at the cut-off has amplitude 1/sqrt(2) +/- 0.5 % after the filter."""
    fn, step, fc = FILTERS[which]
    x = np.arange(0, 200.0 / fc, step)  # 200 periods
    y = np.sin(2 * np.pi * fc * x)
    amp, _ = _amplitude_and_lag(y, fn(y, mode), fc, x)
    assert amp == pytest.approx(1 / np.sqrt(2), rel=0.005)


@pytest.mark.parametrize("which", sorted(FILTERS))
def test_zero_phase_shifts_no_peak(which):
    """Zero-phase: a sinusoid at 0.5 f_c and at f_c keeps its phase (< 1e-4 rad), and an
    isolated smooth bump keeps its peak on the same sample; the causal pass delays both
    (the check would fail if the modes were swapped)."""
    fn, step, fc = FILTERS[which]
    x = np.arange(0, 200.0 / fc, step)
    for f in (0.5 * fc, fc):
        y = np.sin(2 * np.pi * f * x)
        _, lag = _amplitude_and_lag(y, fn(y, "zero_phase"), f, x)
        assert abs(lag) < 1e-4
        _, lag_causal = _amplitude_and_lag(y, fn(y, "causal"), f, x)
        assert 0.1 < lag_causal % (2 * np.pi) < 2 * np.pi - 0.1  # order 4 lags pi at f_c
    width = 2.0 / fc  # a Gaussian much wider than the filter's impulse response
    bump = np.exp(-0.5 * ((x - x[len(x) // 2]) / width) ** 2)
    assert np.argmax(fn(bump, "zero_phase")) == len(x) // 2
    assert np.argmax(fn(bump, "causal")) > len(x) // 2


def test_bad_filter_parameters_are_refused():
    for kwargs, words in (({"mode": "both"}, "mode"), ({"order": 0}, "order"), ({"order": 2.0}, "order")):
        with pytest.raises(ValueError, match=words):
            LowPass(20.0, **kwargs)
    with pytest.raises(ValueError, match="Nyquist"):
        LowPass(460.0, 4, "zero_phase", unit="Hz", step_unit="s").sos(1e-3)  # designed at 514 Hz > 500
    LowPass(460.0, 4, "causal").sos(1e-3)  # designed at 460 Hz: fine
