"""Signal-processing building blocks shared by the contact-force statistics
(`sweep.stats.contact`, time in s) and the irregularity pipeline (`sweep.irregularity`,
chainage in m).

Both work on uniformly sampled signals given by their sample step (s or m); frequencies
are in the reciprocal unit (Hz or 1/m).

Filter convention (docs/model.md#filter-convention, maintainers' decision): a cut-off is the **−3 dB point of the
filter as applied**. A zero-phase (forward-backward) Butterworth of order N squares the
single-pass magnitude, so its single pass is designed at
``f_c / (sqrt(2) - 1) ** (1 / (2 N))`` (order 4: 1.1165 f_c, 22.33 Hz for 20 Hz) and the
applied gain at f_c is ``1/sqrt(2)``; a causal single pass is designed at f_c. `LowPass`
is the one builder both filters use.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import signal

FILTER_MODES = ("zero_phase", "causal")


def zero_phase_design_factor(order: int) -> float:
    """Single-pass design frequency / applied −3 dB cut-off of a forward-backward Butterworth."""
    return (math.sqrt(2.0) - 1.0) ** (-1.0 / (2 * order))


@dataclass(frozen=True)
class LowPass:
    """A Butterworth low-pass whose applied gain at ``cutoff`` is 1/sqrt(2).

    cutoff : the −3 dB frequency as applied (Hz or 1/m)
    order : Butterworth order of one pass (1..10)
    mode : "zero_phase" (`scipy.signal.sosfiltfilt`, no phase shift, |H|^2) or "causal"
        (`scipy.signal.sosfilt`, one pass started at the first sample's steady state)
    unit, step_unit : only word the errors ("Hz"/"s" or "1/m"/"m")
    """

    cutoff: float
    order: int = 4
    mode: str = "zero_phase"
    unit: str = "1/m"
    step_unit: str = "m"

    def __post_init__(self) -> None:
        if self.mode not in FILTER_MODES:
            raise ValueError(f"filter mode {self.mode!r}: expected one of {FILTER_MODES}")
        if not (isinstance(self.order, int) and 1 <= self.order <= 10):
            raise ValueError(f"filter order {self.order!r}: expected an integer from 1 to 10")
        if not self.cutoff > 0.0:
            raise ValueError(f"cut-off {self.cutoff} {self.unit}: expected > 0")

    @property
    def design_frequency(self) -> float:
        """The single pass's Butterworth frequency (what ``scipy.signal.butter`` gets)."""
        if self.mode == "zero_phase":
            return self.cutoff * zero_phase_design_factor(self.order)
        return self.cutoff

    def sos(self, step: float) -> np.ndarray:
        """Second-order sections of one pass for samples ``step`` apart.

        Raises ValueError unless the design frequency lies below the Nyquist frequency.
        """
        fs = 1.0 / step
        fd = self.design_frequency
        if not fd < fs / 2:
            raise ValueError(f"cut-off {self.cutoff:g} {self.unit} ({self.mode}, order {self.order}: designed at "
                             f"{fd:g} {self.unit}) must lie below the Nyquist frequency {fs / 2:g} {self.unit} "
                             f"for a sample step of {step:g} {self.step_unit}")
        return signal.butter(self.order, fd, btype="low", fs=fs, output="sos")

    def apply(self, values: np.ndarray, step: float, padtype: str | None = "odd",
              padlen: int | None = None) -> np.ndarray:
        """Filter ``values`` ((n,) samples ``step`` apart). ``padtype``/``padlen`` are the
        zero-phase edge extension (`scipy.signal.sosfiltfilt`); the causal pass starts from
        the steady state of the first sample, so a constant passes unchanged."""
        v = np.asarray(values, dtype=float)
        sos = self.sos(step)
        if self.mode == "zero_phase":
            return signal.sosfiltfilt(sos, v, padtype=padtype, padlen=padlen)
        zi = signal.sosfilt_zi(sos) * (v[0] if v.size else 0.0)
        return signal.sosfilt(sos, v, zi=zi)[0]

    def gain(self, frequency: np.ndarray, step: float) -> np.ndarray:
        """Amplitude gain of `apply` at ``frequency`` (|H| causal, |H|^2 zero-phase)."""
        _, h = signal.sosfreqz(self.sos(step), worN=np.asarray(frequency, dtype=float), fs=1.0 / step)
        g = np.abs(h)
        return g**2 if self.mode == "zero_phase" else g

    def describe(self, step: float | None = None) -> dict:
        """Provenance: the convention, the cut-off as applied and the design frequency."""
        d = {"convention": "cutoff is the -3 dB point as applied", "type": "butterworth", "mode": self.mode,
             "order": self.order, "cutoff": self.cutoff, "design_frequency": self.design_frequency,
             "unit": self.unit}
        if step is not None:
            d["step"] = step
        return d


def welch_psd(values: np.ndarray, step: float, segment: float, min_samples: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """One-sided Welch PSD (density scaling) of ``values`` ((n,) samples ``step`` apart).

    Hann window, segments of ``segment`` (same unit as ``step``) rounded to samples, at
    least ``min_samples`` and at most the whole signal, 50 % overlap, constant detrend.
    Returns ``(frequency, psd)``, each (k,).
    """
    v = np.asarray(values, dtype=float)
    nperseg = int(min(v.size, max(min_samples, round(segment / step))))
    return signal.welch(v, fs=1.0 / step, window="hann", nperseg=nperseg, noverlap=nperseg // 2,
                        detrend="constant", scaling="density", return_onesided=True)
