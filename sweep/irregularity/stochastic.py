"""Stochastic irregularities: a PSD model fitted to a record, and realisations drawn from
it by spectral representation (docs/model.md#stochastic-realisations; Monte Carlo over catenaries).

PSD models (one-sided, m^2 per 1/m, frequency n in 1/m):

- ``parametric``: a smooth background plus one Gaussian peak per geometric frequency
  (1/span, 2/span, 1/dropper spacing)::

      G(n) = g0 / (1 + (n / n_c)**p) + g_floor + sum_j a_j * exp(-(n - c_j)**2 / (2 w_j**2))

  The background is fitted by least squares on log G to the Welch bins outside the peak
  windows (a factor `PEAK_WINDOW` around each expected frequency), each bin weighted by
  the square root of its width in log-frequency (every decade counts alike), then scaled so
  that its power over those bins equals the data's (a log fit sits below the mean). Each
  peak is the excess of the data over the background in the lobe around the window's
  highest bin: its power, centroid and spread (at least half a bin) give a_j, c_j, w_j.
- ``welch_smoothed``: the Welch estimate averaged over `SMOOTH_BINS` neighbouring bins,
  tabulated and interpolated linearly (constant beyond the table's ends).

The fitted parameters are stored (`PsdModel.to_dict`, JSON) and can be drawn from again.

Realisations: on a uniform grid of ``n`` points and step ``dx`` (frequencies
``n_j = j / (n dx)``, j = 1 .. ceil(n/2) - 1, spacing ``dn = 1 / (n dx)``)::

    r(x) = sum_j sqrt(2 G(n_j) dn) * cos(2 pi n_j (x - x_0) + phi_j)

evaluated with one inverse real FFT. The phases phi_j are uniform in [0, 2 pi) from
``numpy.random.default_rng(numpy.random.SeedSequence([seed, k]))`` for realisation k: it
is the same on every machine (same numpy; the FFT may differ in the last bits) and does
not depend on how many realisations are drawn. Amplitudes are deterministic (random-phase
method), so the mean square of every realisation over the grid is exactly
``sum_j G(n_j) dn`` and the ensemble PSD is G(n).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy import optimize
from scipy.ndimage import uniform_filter1d

from sweep.errors import InputError
from sweep.irregularity.psd import PEAK_WINDOW

SMOOTH_BINS = 5


def read_model_json(path: str | Path, what: str):
    """The parsed JSON of a fitted model file (``what``: "PSD model", "span-locked model");
    `InputError` naming the file when it is missing or not JSON."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: {what} file not found")
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not JSON ({exc})") from None
MODEL_KINDS = ("parametric", "welch_smoothed")


@dataclass(frozen=True)
class PsdModel:
    """A one-sided PSD model G(n) (m^2 per 1/m).

    kind : "parametric" | "welch_smoothed"
    params : parametric: ``background`` {g0_m3, corner_per_m, exponent, floor_m3} and
        ``peaks`` [{label, centre_per_m, width_per_m, amplitude_m3}]
    freq_per_m, psd_m3 : welch_smoothed: the table (k,)
    meta : provenance (fitted record, segment length, RMS of the data fitted, ...)
    """

    kind: str
    params: dict = field(default_factory=dict)
    freq_per_m: tuple[float, ...] = ()
    psd_m3: tuple[float, ...] = ()
    meta: dict = field(default_factory=dict)

    def evaluate(self, freq_per_m: np.ndarray) -> np.ndarray:
        """G at ``freq_per_m`` (any shape), m^2 per 1/m."""
        n = np.asarray(freq_per_m, dtype=float)
        if self.kind == "parametric":
            b = self.params["background"]
            g = b["g0_m3"] / (1.0 + (np.abs(n) / b["corner_per_m"]) ** b["exponent"]) + b["floor_m3"]
            for p in self.params["peaks"]:
                g = g + p["amplitude_m3"] * np.exp(-0.5 * ((n - p["centre_per_m"]) / p["width_per_m"]) ** 2)
            return g
        if self.kind == "welch_smoothed":
            f, p = np.asarray(self.freq_per_m), np.asarray(self.psd_m3)
            return np.interp(n, f, p, left=p[0], right=p[-1])
        raise ValueError(f"unknown PSD model kind {self.kind!r}")

    # --- storage ----------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"kind": self.kind, "units": "PSD m^2/(1/m), frequency 1/m", "meta": self.meta}
        if self.kind == "parametric":
            out["params"] = self.params
        else:
            out["freq_per_m"] = list(self.freq_per_m)
            out["psd_m3"] = list(self.psd_m3)
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "<dict>") -> PsdModel:
        try:
            kind = data["kind"]
            if kind == "parametric":
                params = data["params"]
                b = params["background"]
                for key in ("g0_m3", "corner_per_m", "exponent", "floor_m3"):
                    float(b[key])
                for p in params["peaks"]:
                    for key in ("centre_per_m", "width_per_m", "amplitude_m3"):
                        float(p[key])
                return cls(kind, params=params, meta=dict(data.get("meta", {})))
            if kind == "welch_smoothed":
                f = tuple(float(v) for v in data["freq_per_m"])
                p = tuple(float(v) for v in data["psd_m3"])
                if len(f) != len(p) or len(f) < 2 or np.any(np.diff(f) <= 0):
                    raise ValueError("freq_per_m and psd_m3 must be equal-length tables, increasing frequency")
                return cls(kind, freq_per_m=f, psd_m3=p, meta=dict(data.get("meta", {})))
            raise ValueError(f"kind {kind!r} is not one of {MODEL_KINDS}")
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"{source}: not a PSD model ({type(exc).__name__}: {exc})") from None

    def save_json(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=2) + "\n", encoding="utf-8")

    @classmethod
    def load_json(cls, path: str | Path) -> PsdModel:
        return cls.from_dict(read_model_json(path, "PSD model"), str(path))


# --- fitting ----------------------------------------------------------------------------------
def fit_psd_model(freq_per_m: np.ndarray, psd_m3: np.ndarray, expected: dict[str, float],
                  kind: str = "parametric", meta: dict | None = None) -> PsdModel:
    """Fit a `PsdModel` of ``kind`` to a Welch estimate (bins at n > 0 are used).

    expected : label -> expected peak frequency (1/m), e.g. `psd.expected_peak_frequencies`
    """
    f = np.asarray(freq_per_m, dtype=float)
    p = np.asarray(psd_m3, dtype=float)
    use = (f > 0) & np.isfinite(p) & (p > 0)
    f, p = f[use], p[use]
    if f.size < 8:
        raise ValueError("too few PSD bins to fit a model")
    meta = dict(meta or {})
    if kind == "welch_smoothed":
        smooth = uniform_filter1d(p, SMOOTH_BINS, mode="nearest")
        return PsdModel(kind, freq_per_m=tuple(map(float, f)), psd_m3=tuple(map(float, smooth)),
                        meta=meta | {"smooth_bins": SMOOTH_BINS})
    if kind != "parametric":
        raise ValueError(f"unknown PSD model kind {kind!r}")
    return _fit_parametric(f, p, expected, meta)


def _background(t: np.ndarray, f: np.ndarray) -> np.ndarray:
    """g0 / (1 + (n / n_c)**p) + g_floor with t = [ln g0, ln n_c, p, ln g_floor]."""
    return np.exp(t[0]) / (1.0 + (f / np.exp(t[1])) ** t[2]) + np.exp(t[3])


def _fit_parametric(f: np.ndarray, p: np.ndarray, expected: dict[str, float], meta: dict) -> PsdModel:
    """Background by log least squares outside the peak windows, rescaled so its power
    there equals the data's; each peak by the moments of the excess over the background
    in the lobe around the window's highest bin (power, centroid, spread >= half a bin)."""
    df = float(np.median(np.diff(f)))
    in_peak = np.zeros(f.size, dtype=bool)
    windows = {}
    for lab, fe in expected.items():
        windows[lab] = (f >= fe / PEAK_WINDOW) & (f <= fe * PEAK_WINDOW)
        in_peak |= windows[lab]
    out = ~in_peak
    fo, po = f[out], p[out]
    dlog = np.gradient(np.log(fo))
    weight = np.sqrt(dlog / dlog.sum())
    hi_band = fo > 0.5 * fo[-1]
    floor0 = float(np.median(po[hi_band])) if hi_band.any() else float(po.min())
    g0 = float(np.median(po[: max(3, fo.size // 200)]))
    x0 = np.array([np.log(g0), np.log(0.05), 3.0, np.log(floor0)])
    lo = np.array([np.log(g0) - 10, np.log(1e-3), 0.5, np.log(floor0) - 10])
    hi = np.array([np.log(g0) + 10, np.log(2.0), 10.0, np.log(floor0) + 5])
    x0 = np.clip(x0, lo + 1e-9, hi - 1e-9)
    logp = np.log(po)
    sol = optimize.least_squares(lambda t: weight * (np.log(_background(t, fo)) - logp), x0,
                                 bounds=(lo, hi), x_scale="jac", max_nfev=2000)
    scale = float(np.sum(po) / np.sum(_background(sol.x, fo)))  # log fits sit below the mean
    t = sol.x.copy()
    t[0] += np.log(scale)
    t[3] += np.log(scale)
    bg = {"g0_m3": float(np.exp(t[0])), "corner_per_m": float(np.exp(t[1])), "exponent": float(t[2]),
          "floor_m3": float(np.exp(t[3]))}
    excess = p - _background(t, f)
    peaks = []
    for lab, fe in expected.items():
        idx = np.flatnonzero(windows[lab])
        peak = {"label": lab, "amplitude_m3": 0.0, "centre_per_m": float(fe), "width_per_m": df}
        if idx.size and excess[idx].max() > 0:
            top = idx[np.argmax(excess[idx])]
            a = b = top
            while a - 1 >= idx[0] and excess[a - 1] > 0:
                a -= 1
            while b + 1 <= idx[-1] and excess[b + 1] > 0:
                b += 1
            e, fl = excess[a: b + 1], f[a: b + 1]
            power = float(np.sum(e) * df)
            centre = float(np.sum(fl * e) / np.sum(e))
            width = max(float(np.sqrt(np.sum((fl - centre) ** 2 * e) / np.sum(e))), 0.5 * df)
            peak.update(amplitude_m3=power / (width * np.sqrt(2.0 * np.pi)), centre_per_m=centre,
                        width_per_m=width, power_m2=power)
        peaks.append(peak)
    model = PsdModel("parametric", {"background": bg, "peaks": peaks})
    err = float(np.sqrt(np.mean((np.log(model.evaluate(f)) - np.log(p)) ** 2)))
    return PsdModel("parametric", model.params, meta=meta | {"fit_rms_log_error": err,
                                                             "background_fit_success": bool(sol.success)})


# --- realisations -----------------------------------------------------------------------------
def realisation_rng(seed: int, k: int) -> np.random.Generator:
    """The generator of realisation ``k`` of ``seed`` (independent of how many are drawn)."""
    if seed < 0 or k < 0:
        raise ValueError("seed and realisation index must be >= 0")
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(k)]))


def spectral_frequencies(n: int, step_m: float) -> tuple[np.ndarray, float]:
    """Frequencies n_j (1/m) of the components of an n-point realisation, and their spacing."""
    dn = 1.0 / (n * step_m)
    j = np.arange(1, (n + 1) // 2)
    return j * dn, dn


def draw_realisation(model: PsdModel, n: int, step_m: float, seed: int, k: int) -> np.ndarray:
    """Realisation ``k`` of ``seed``: (n,) values on a grid of ``n`` points, step ``step_m``
    (x - x_0 = i * step_m), by the random-phase spectral representation (module doc)."""
    freqs, dn = spectral_frequencies(n, step_m)
    amp = np.sqrt(2.0 * np.clip(model.evaluate(freqs), 0.0, None) * dn)
    phase = realisation_rng(seed, k).uniform(0.0, 2.0 * np.pi, freqs.size)
    spec = np.zeros(n // 2 + 1, dtype=complex)
    spec[1: 1 + freqs.size] = 0.5 * n * amp * np.exp(1j * phase)
    return np.fft.irfft(spec, n)


def grid_variance_m2(model: PsdModel, n: int, step_m: float) -> float:
    """Mean square of every realisation on an n-point grid: sum_j G(n_j) dn."""
    freqs, dn = spectral_frequencies(n, step_m)
    return float(np.sum(np.clip(model.evaluate(freqs), 0.0, None)) * dn)
