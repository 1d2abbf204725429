"""Contact-force statistics against hand-computed values on synthetic signals."""

from __future__ import annotations

import numpy as np
import pytest

from sweep.stats.contact import force_psd, force_statistics, lowpass_force, max_uplift_mm

DT = 1e-3  # s
V = 300 / 3.6  # m/s


def test_sine_below_cutoff_gives_exact_moments():
    """F = 120 + 30 sin(2 pi 2 t) over a whole number of periods: the 20 Hz filter passes
    2 Hz (gain > 0.9999), so mean = 120, std = 30/sqrt(2) = 21.213, stat max/min =
    120 +- 63.64, actual max/min = 150/90 (to 0.05 N), quartiles 120 -+ 30 sin(pi/4)
    (to 0.3 N: one sample of the sine near its quartile moves it by 0.27 N), whiskers by
    Eq. (12) and no contact loss."""
    t = np.arange(0, 10.0, DT)
    x = V * t
    f = 120 + 30 * np.sin(2 * np.pi * 2.0 * t)
    win = (V * 2.0, V * 8.0 - 1e-9)  # 6 s = 12 whole periods, inside the filter's edges
    s = force_statistics(f, x, DT, win)
    assert s["mean_N"] == pytest.approx(120.0, abs=0.01)
    assert s["std_N"] == pytest.approx(30 / np.sqrt(2), rel=1e-3)
    assert s["stat_max_N"] == pytest.approx(120 + 90 / np.sqrt(2), rel=1e-3)
    assert s["stat_min_N"] == pytest.approx(120 - 90 / np.sqrt(2), rel=1e-3)
    assert s["max_N"] == pytest.approx(150.0, abs=0.05)
    assert s["min_N"] == pytest.approx(90.0, abs=0.05)
    # quartiles of a sine: 120 -+ 30 sin(pi/4)
    assert s["q1_N"] == pytest.approx(120 - 30 * np.sin(np.pi / 4), abs=0.3)
    assert s["q3_N"] == pytest.approx(120 + 30 * np.sin(np.pi / 4), abs=0.3)
    assert s["median_N"] == pytest.approx(120.0, abs=0.3)
    iqr = s["q3_N"] - s["q1_N"]
    assert s["whisker_high_N"] == pytest.approx(s["q3_N"] + 1.5 * iqr)
    assert s["whisker_low_N"] == pytest.approx(s["q1_N"] - 1.5 * iqr)
    assert s["contact_loss_pct"] == 0.0


def test_component_above_cutoff_is_removed():
    """A 100 Hz component of 50 N amplitude is filtered out (order-4 zero-phase gain at
    100 Hz: (1 + 5^8)^-1 = 2.6e-6): std stays that of the 2 Hz part to 0.1 %."""
    t = np.arange(0, 10.0, DT)
    x = V * t
    f = 120 + 30 * np.sin(2 * np.pi * 2.0 * t) + 50 * np.sin(2 * np.pi * 100.0 * t)
    s = force_statistics(f, x, DT, (V * 2.0, V * 8.0 - 1e-9))
    assert s["std_N"] == pytest.approx(30 / np.sqrt(2), rel=1e-3)


def test_filter_gain_at_cutoff_is_minus_3_db():
    """Zero-phase Butterworth, cut-off = -3 dB as applied (docs/model.md#filter-convention): a 20 Hz sine comes out
    with amplitude 1/sqrt(2) (the single pass designed at 22.33 Hz, applied twice)."""
    t = np.arange(0, 4.0, DT)
    y = lowpass_force(np.sin(2 * np.pi * 20.0 * t), DT, 20.0)
    mid = slice(1000, 3000)
    assert np.max(np.abs(y[mid])) == pytest.approx(1 / np.sqrt(2), rel=2e-3)


def test_contact_loss_counted_on_unfiltered_force_in_window_only():
    """Force 100 N with 25 samples at 0 N inside the 1000-sample window and 40 outside:
    contact loss = 2.5 % (the zeros outside the window do not count)."""
    n = 3000
    t = np.arange(n) * DT
    x = V * t
    f = np.full(n, 100.0)
    f[1500:1525] = 0.0
    f[100:140] = 0.0
    win = (x[1000], x[1999])
    s = force_statistics(f, x, DT, win)
    assert s["n_samples"] == 1000
    assert s["contact_loss_pct"] == pytest.approx(2.5)


def test_bad_inputs_raise():
    """An empty window, a cut-off above Nyquist and NaN forces are errors."""
    t = np.arange(0, 1.0, DT)
    f = np.full_like(t, 100.0)
    with pytest.raises(ValueError, match="window"):
        force_statistics(f, V * t, DT, (1e4, 2e4))
    with pytest.raises(ValueError, match="cut-off"):
        force_statistics(f, V * t, DT, (0, 10), cutoff_hz=600.0)
    f[3] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        force_statistics(f, V * t, DT, (0, 10))


def test_psd_peak_at_span_frequency():
    """A force varying with the span period (50 m) at 300 km/h peaks at 0.02 1/m in the
    spatial PSD, and its integral is the variance (Parseval, within 2 %)."""
    t = np.arange(0, 30.0, DT)
    x = V * t
    f = 150 + 20 * np.sin(2 * np.pi * x / 50.0)
    freq, psd = force_psd(f, x, DT, V, (0.0, x[-1]), segment_m=500.0)
    assert freq[np.argmax(psd)] == pytest.approx(0.02, abs=0.002)
    var = np.trapezoid(psd, freq) if hasattr(np, "trapezoid") else np.trapz(psd, freq)
    assert var == pytest.approx(20**2 / 2, rel=0.02)


def test_prefiltered_force_is_the_one_evaluated():
    """``filtered`` is what the statistics are taken of: a force filtered at 5 Hz and passed
    in gives the statistics of that filter (not of the default 20 Hz one, which would keep
    the 10 Hz component: sigma 30/sqrt(2) plus the 10 Hz part); the unfiltered force still
    decides the contact loss. A filtered array of another length is an error."""
    t = np.arange(0, 5.0, DT)
    x = V * t
    f = 120 + 30 * np.sin(2 * np.pi * 2.0 * t) + 20 * np.sin(2 * np.pi * 10.0 * t)
    win = (V * 1.0, V * 4.0)
    at5 = lowpass_force(f, DT, 5.0)
    s5 = force_statistics(f, x, DT, win, filtered=at5)
    s20 = force_statistics(f, x, DT, win)
    sel = (x >= win[0]) & (x <= win[1])
    assert s5["std_N"] == pytest.approx(at5[sel].std(), rel=1e-12)
    assert s5["std_N"] < 30 / np.sqrt(2) * 1.01 < s20["std_N"]  # 10 Hz cut by the 5 Hz filter only
    assert s5["max_N"] == pytest.approx(at5[sel].max(), rel=1e-12)
    with pytest.raises(ValueError, match="filtered"):
        force_statistics(f, x, DT, win, filtered=f[:-1])


def test_max_uplift_among_steady_arms_in_window():
    """The largest uplift of the arms inside the closed window, in mm (the 80 mm arm outside
    it does not count; an arm on the window's edge does); NaN with no arm inside."""
    x = np.array([0.0, 50.0, 100.0, 150.0])
    up = np.array([0.080, 0.040, 0.055, 0.010])
    assert max_uplift_mm(x, up, (50.0, 150.0)) == pytest.approx(55.0, abs=1e-12)
    assert np.isnan(max_uplift_mm(x, up, (60.0, 90.0)))
    with pytest.raises(ValueError, match="window"):
        max_uplift_mm(x, up, (100.0, 50.0))
