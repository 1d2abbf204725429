"""Low-pass of an irregularity on a uniform grid (paper §3.3, step 1).

A Butterworth low-pass `sweep.signal.LowPass` whose cut-off ``cutoff_per_m`` (spatial
frequency, 1/m) is its −3 dB point *as applied* (docs/model.md#filter-convention): zero-phase by default
(forward-backward, `scipy.signal.sosfiltfilt`, the single pass designed at
``n_c / (sqrt(2) - 1) ** (1 / (2 order))``, 0.1452 1/m for 0.13 1/m at order 4), so::

    G(n) = |H(n)|**2  ~=  1 / (1 + (n / n_d)**(2 * order)),   G(n_c) = 1/sqrt(2)

or causal (one pass designed at n_c, which shifts the irregularity along the track).

Edge handling (zero-phase): the signal is extended at both ends by odd reflection about its
end values (``padtype="odd"``, which keeps the value and slope continuous) over
``padlen = min(n - 1, ceil(3 / (n_c * step)))`` samples, about three cut-off wavelengths
(23 m at 0.13 1/m). The causal pass starts from the first sample's steady state. The
transient that remains near the ends is kept outside the catenary section by processing
the record with a margin beyond each end (`IrregularityConfig.margin_m`, 50 m by default)
and cropping afterwards.
"""

from __future__ import annotations

import numpy as np

from sweep.signal import LowPass


def default_padlen(n: int, cutoff_per_m: float, step_m: float) -> int:
    """Padding (samples) used at each end: three cut-off wavelengths, at most n - 1."""
    return int(min(n - 1, np.ceil(3.0 / (cutoff_per_m * step_m))))


def irregularity_filter(cutoff_per_m: float, order: int = 4, mode: str = "zero_phase") -> LowPass:
    return LowPass(cutoff_per_m, order, mode, unit="1/m", step_unit="m")


def lowpass_irregularity(values: np.ndarray, step_m: float, cutoff_per_m: float, order: int = 4,
                         mode: str = "zero_phase") -> np.ndarray:
    """Low-pass of ``values`` ((n,) samples on a grid of step ``step_m``).

    Returns (n,) filtered values; gain `lowpass_gain` (see the module docstring for the
    edge handling).
    """
    v = np.asarray(values, dtype=float)
    if v.ndim != 1 or v.size < 2:
        raise ValueError("lowpass_irregularity needs a 1-D signal of at least 2 samples")
    return irregularity_filter(cutoff_per_m, order, mode).apply(
        v, step_m, padtype="odd", padlen=default_padlen(v.size, cutoff_per_m, step_m))


def lowpass_gain(freq_per_m: np.ndarray, step_m: float, cutoff_per_m: float, order: int = 4,
                 mode: str = "zero_phase") -> np.ndarray:
    """Amplitude gain of `lowpass_irregularity` at spatial frequencies ``freq_per_m``."""
    return irregularity_filter(cutoff_per_m, order, mode).gain(freq_per_m, step_m)
