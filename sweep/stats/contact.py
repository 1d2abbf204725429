"""Contact-force statistics (EN 50317 / EN 50318 / EN 50367 conventions, docs/model.md#statistics).

The contact force is low-passed 0-20 Hz (`sweep.signal.LowPass`: Butterworth, order 4,
zero-phase by default, the cut-off being the -3 dB point as applied, docs/model.md#filter-convention) over the
whole run, so the filter's edge effects fall outside the analysis window, then evaluated
over the analysis window only. Contact loss is counted on
the *unfiltered* force. Boxplot whiskers follow the paper's Eq. (12):
``Q3 + 1.5 IQR`` and ``Q1 - 1.5 IQR``.
"""

from __future__ import annotations

import numpy as np

from sweep.signal import LowPass, welch_psd

STAT_COLUMNS = (
    "mean_N",
    "std_N",
    "stat_max_N",
    "stat_min_N",
    "max_N",
    "min_N",
    "q1_N",
    "median_N",
    "q3_N",
    "whisker_low_N",
    "whisker_high_N",
    "contact_loss_pct",
    "n_samples",
)


def force_filter(cutoff_hz: float = 20.0, order: int = 4, mode: str = "zero_phase") -> LowPass:
    return LowPass(cutoff_hz, order, mode, unit="Hz", step_unit="s")


def lowpass_force(force_N: np.ndarray, dt_s: float, cutoff_hz: float = 20.0, order: int = 4,
                  mode: str = "zero_phase") -> np.ndarray:
    """Butterworth low-pass of a uniformly sampled force, gain 1/sqrt(2) at ``cutoff_hz``
    as applied (zero-phase: scipy's default edge padding of ``sosfiltfilt``)."""
    return force_filter(cutoff_hz, order, mode).apply(force_N, dt_s)


def window_mask(x_m: np.ndarray, window_m: tuple[float, float]) -> np.ndarray:
    """Samples whose chainage lies in the closed analysis window."""
    lo, hi = window_m
    if not hi > lo:
        raise ValueError(f"analysis window {window_m} m must have its end after its start")
    x = np.asarray(x_m, dtype=float)
    return (x >= lo) & (x <= hi)


def force_statistics(
    force_N: np.ndarray,
    x_m: np.ndarray,
    dt_s: float,
    window_m: tuple[float, float],
    cutoff_hz: float = 20.0,
    filtered: np.ndarray | None = None,
    order: int = 4,
    mode: str = "zero_phase",
) -> dict[str, float]:
    """Statistics of one contact-force history over the analysis window.

    Parameters
    ----------
    force_N : (n,) contact force at every time step (unfiltered)
    x_m : (n,) chainage of the contact point at the same steps
    dt_s : time step
    window_m : (start, end) chainage of the analysis section
    filtered : (n,) ``lowpass_force(force_N, dt_s, cutoff_hz, order, mode)`` when the caller
        has it already (it is then not filtered again); computed here when None

    Returns a dict with the keys of `STAT_COLUMNS`: mean and standard deviation (ddof=0) of the
    filtered force, statistical max/min ``mean +- 3 std``, actual max/min of the filtered
    force, quartiles and Eq. (12) whiskers of the filtered force, and the percentage of
    samples with no contact (unfiltered force <= 0).
    """
    f = np.asarray(force_N, dtype=float)
    if f.ndim != 1 or len(f) != len(x_m):
        raise ValueError("force_N and x_m must be 1-D arrays of the same length")
    if not np.all(np.isfinite(f)):
        raise ValueError("the contact force has non-finite values")
    mask = window_mask(x_m, window_m)
    if mask.sum() < 2:
        raise ValueError(f"fewer than two samples inside the analysis window {window_m} m")
    if filtered is None:
        filtered = lowpass_force(f, dt_s, cutoff_hz, order, mode)
    elif np.shape(filtered) != f.shape:
        raise ValueError("filtered must have the shape of force_N")
    ff = np.asarray(filtered, dtype=float)[mask]
    mean = float(ff.mean())
    std = float(ff.std())
    q1, med, q3 = (float(v) for v in np.percentile(ff, [25.0, 50.0, 75.0]))
    iqr = q3 - q1
    return {
        "mean_N": mean,
        "std_N": std,
        "stat_max_N": mean + 3.0 * std,
        "stat_min_N": mean - 3.0 * std,
        "max_N": float(ff.max()),
        "min_N": float(ff.min()),
        "q1_N": q1,
        "median_N": med,
        "q3_N": q3,
        "whisker_low_N": q1 - 1.5 * iqr,
        "whisker_high_N": q3 + 1.5 * iqr,
        "contact_loss_pct": 100.0 * float(np.mean(f[mask] <= 0.0)),
        "n_samples": int(mask.sum()),
    }


def force_psd(
    force_N: np.ndarray,
    x_m: np.ndarray,
    dt_s: float,
    speed_m_s: float,
    window_m: tuple[float, float],
    segment_m: float = 200.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Welch PSD of the contact force over the window against spatial frequency (1/m).

    The force is sampled every ``speed * dt`` metres; `sweep.signal.welch_psd` with
    segments of ``segment_m`` (at least 8 samples, at most the window), the mean removed.
    Returns ``(frequency_per_m, psd_N2_m)``.
    """
    if speed_m_s <= 0:
        raise ValueError("speed must be > 0")
    mask = window_mask(x_m, window_m)
    f = np.asarray(force_N, dtype=float)[mask]
    return welch_psd(f, speed_m_s * dt_s, segment_m, min_samples=8)


def max_uplift_mm(steady_arm_x_m: np.ndarray, uplift_m: np.ndarray, window_m: tuple[float, float]) -> float:
    """Largest uplift (mm) among the steady arms at chainages ``steady_arm_x_m`` inside the
    analysis window (`window_mask`), from each arm's largest uplift ``uplift_m`` (m) over
    the run; NaN when no steady arm lies inside."""
    inside = window_mask(steady_arm_x_m, window_m)
    if not inside.any():
        return float("nan")
    return float(np.asarray(uplift_m, dtype=float)[inside].max() * 1e3)
