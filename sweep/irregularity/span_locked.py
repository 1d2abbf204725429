"""Span-locked stochastic irregularities (``irregularity.stochastic_model = "span_locked"``;
docs/model.md#span-locked-realisations).

A real line's irregularity repeats a shape span after span (construction, dropper layout)
with a spread from span to span; the random-phase PSD model (`stochastic`) keeps the
spectrum but not that locking. Here a realisation is the sum of four parts. In span j
(supports x_j, x_(j+1), length L_j) at the normalised position xi = (x - x_j) / L_j in
[0, 1], and in the clamp bay of length s that holds x (bays: between consecutive clamp
points, the supports and the span's droppers) at eta in [0, 1]::

    y(x) = (s / s_ref)^2 b(eta)                                          mean bay shape
         + m(xi)                                                         mean span shape
         + v_j (1 - xi) + v_(j+1) xi + sum_(k=1..K) c_(j,k) sin(k pi xi)  random per-span shape
         + r(x)                                                          stationary residual

- **mean bay shape** b(eta): the record less its chord over every clamp bay i of the
  section, z_i(eta) at `N_ETA` points, fitted by least squares as a_i b(eta) with
  a_i = (s_i / s_ref)^2 (s_ref the median bay length): b = sum_i a_i z_i / sum_i a_i^2;
  b(0) = b(1) = 0. The wire sags between clamps (under its weight, as w s^2 / (8 T),
  hence the scaling): a shape locked to the droppers, not to xi, since spans of different
  length put their droppers at different xi; without this term the span average smears
  it into a sag at every xi that the key points (at the droppers) do not see;
- **mean span shape** m(xi): the record less the bay term, sampled at `N_XI` points of
  xi in every span of the section and averaged over the spans (spans of different length
  share xi), with its chord replaced by one level: m(0) = m(1) = the mean of its end values;
- **random per-span shape**: the coefficient vector a_j = (v_j, c_(j,1) .. c_(j,K)) of span
  j, v_j the offset at its first support (registration point), drawn per span from the
  multivariate normal with the mean and covariance (ddof 1) of the record's a_j. The
  offset at a support is shared by the two spans that meet there (span j ends at
  v_(j+1), the next span's v), so consecutive spans join continuously; the sines vanish at
  both supports. The record's a_j (and its last support's offset) are fitted by one least-
  squares problem over all spans (the shared v's couple them) to the record less the bay
  term and m, at the `N_XI` points of every span;
- **stationary residual** r(x): what the other parts leave of the record over the section;
  its Welch PSD is tabulated as a ``welch_smoothed`` `stochastic.PsdModel` (whatever
  ``irregularity.psd_model`` says: the ``parametric`` form, a background plus peaks at
  the span frequencies, describes a whole irregularity, not what is left once the locked
  parts are out; on the shipped record it puts the residual's floor above 0.3 1/m 1.6
  times too high) and drawn exactly as the ``psd`` model draws
  (`stochastic.draw_realisation`).

Number of coefficients (`coefficient_count`): a p x p covariance estimated from S spans
needs S well above p; the rule is ``p = min(MAX_COEFFICIENTS, floor((S - 1) / SPANS_PER_COEFFICIENT))``
(5 spans per coefficient), taken in the order support offset, sin pi xi, sin 2 pi xi, ...:
the lowest wavenumbers carry the span-locked power (the sag, the half-span term). S < 6
gives p = 0: the mean shapes and the residual only. At least `MIN_SPANS` spans are needed.

Seeding: realisation k of ``seed``: the residual from ``SeedSequence([seed, k])`` (its
phases, exactly as the ``psd`` model's realisation k of its own PSD), the a_j of the
section's spans 0 .. S-1 and of its last support from ``SeedSequence([seed, k, 1])``
(S + 1 rows in span order), of the spans continued beyond the section's end from
``SeedSequence([seed, k, 2])`` and before its start from ``SeedSequence([seed, k, 3])``
(in order away from the section): the section's draws do not depend on the margin, and
no realisation depends on how many are drawn.

The analysis window reaches ``margin_m`` beyond the section; there the span layout is
continued by mirrored spans (before the first support the section's spans in the order
L_0, L_1, ...; after the last L_(S-1), L_(S-2), ...; cyclically when the margin is longer
than the section; each with its span's droppers mirrored), each with its own draw, so the
filter sees a span-locked line there too.

The fitted model is one JSON file (`SpanLockedModel.to_dict`, ``span_model.json``):
``kind = "span_locked"``, the spans used, the basis, the mean span and bay shapes, the
coefficients' mean and covariance, the rule and p, the record's per-span coefficients and
the residual's `PsdModel`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy import sparse
from scipy.sparse.linalg import spsolve

from sweep.catenary.design import CatenaryDesign
from sweep.errors import InputError
from sweep.irregularity.psd import expected_peak_frequencies, welch_psd
from sweep.irregularity.stochastic import PsdModel, draw_realisation, fit_psd_model, read_model_json

KIND = "span_locked"
FORMAT = 1
N_XI = 201  # points of xi in [0, 1]: spans are sampled there, the mean span shape tabulated
N_ETA = 51  # points of eta in [0, 1]: the mean bay shape
SPANS_PER_COEFFICIENT = 5
MAX_COEFFICIENTS = 9  # support offset + sin(pi xi) .. sin(8 pi xi)
MIN_SPANS = 2
RESIDUAL_PSD_MODEL = "welch_smoothed"
COEFFICIENT_RULE = (f"p = min({MAX_COEFFICIENTS}, floor((n_spans - 1) / {SPANS_PER_COEFFICIENT})): "
                    "support offset first, then sin(k pi xi), k = 1, 2, ...")
XI = np.linspace(0.0, 1.0, N_XI)
ETA = np.linspace(0.0, 1.0, N_ETA)
_NO_RESIDUAL = PsdModel("welch_smoothed", freq_per_m=(0.0, 1.0), psd_m3=(0.0, 0.0))


def coefficient_count(n_spans: int) -> int:
    """p, the number of random per-span coefficients a record of ``n_spans`` spans supports
    (`COEFFICIENT_RULE`)."""
    return int(min(MAX_COEFFICIENTS, max(0, (int(n_spans) - 1) // SPANS_PER_COEFFICIENT)))


def basis_names(p: int) -> list[str]:
    """Names of the p per-span coefficients: ``support_offset``, ``sin(1 pi xi)``, ..."""
    return ["support_offset"][:p] + [f"sin({k} pi xi)" for k in range(1, p)]


def _sines(xi: np.ndarray, n_sines: int) -> np.ndarray:
    """(len(xi), n_sines): sin(k pi xi), k = 1 .. n_sines."""
    return np.sin(np.pi * np.outer(np.asarray(xi, float), np.arange(1, n_sines + 1)))


def _floats(values) -> tuple[float, ...]:
    return tuple(float(v) for v in values)


@dataclass(frozen=True)
class SpanLockedModel:
    """A fitted span-locked model (module docstring).

    xi, mean_shape_m : (N_XI,) the mean span shape m(xi), m(0) = m(1)
    eta, bay_shape_m : (N_ETA,) the mean bay shape b(eta) of a bay ``reference_bay_m`` long
    coef_mean_m : (p,) mean of a_j = (v_j, c_j1 .. c_jK), K = p - 1 (empty when p = 0)
    coef_cov_m2 : (p, p) their covariance
    residual : the residual's PSD model
    spans : the spans fitted: n_spans, support_x_m, lengths_m, support_offsets_m (S + 1,),
        sine_coefficients_m (S, K)
    meta : provenance (record, design, RMS of each part, ...)
    """

    xi: tuple[float, ...]
    mean_shape_m: tuple[float, ...]
    coef_mean_m: tuple[float, ...]
    coef_cov_m2: tuple[tuple[float, ...], ...]
    residual: PsdModel
    eta: tuple[float, ...] = tuple(ETA)
    bay_shape_m: tuple[float, ...] = (0.0,) * N_ETA
    reference_bay_m: float = 10.0
    spans: dict = field(default_factory=dict)
    meta: dict = field(default_factory=dict)
    kind: str = KIND

    @property
    def n_coefficients(self) -> int:
        return len(self.coef_mean_m)

    @property
    def n_spans(self) -> int:
        return int(self.spans.get("n_spans", 0))

    def mean_shape(self, xi: np.ndarray) -> np.ndarray:
        return np.interp(np.asarray(xi, float), np.asarray(self.xi), np.asarray(self.mean_shape_m))

    def bay_shape(self, eta: np.ndarray, bay_m: np.ndarray | float) -> np.ndarray:
        """(bay / reference_bay_m)^2 b(eta)."""
        b = np.interp(np.asarray(eta, float), np.asarray(self.eta), np.asarray(self.bay_shape_m))
        return (np.asarray(bay_m, float) / self.reference_bay_m) ** 2 * b

    def covariance(self) -> np.ndarray:
        p = self.n_coefficients
        return np.asarray(self.coef_cov_m2, float).reshape(p, p)

    def cholesky(self) -> np.ndarray:
        """Lower factor C of the covariance (C C^T = cov); a tiny diagonal (1e-12 ... 1e-6
        of the mean variance) is added where it is singular (a coefficient without spread)."""
        cov = self.covariance()
        if cov.size == 0:
            return cov
        scale = float(np.trace(cov)) / cov.shape[0] or 1e-30
        for eps in (0.0, 1e-12, 1e-9, 1e-6):
            try:
                return np.linalg.cholesky(cov + eps * scale * np.eye(cov.shape[0]))
            except np.linalg.LinAlgError:
                continue
        raise ValueError("the coefficient covariance is not positive semi-definite")

    def std_m(self) -> np.ndarray:
        """(p,) standard deviation of each coefficient."""
        return np.sqrt(np.clip(np.diag(self.covariance()), 0.0, None))

    # --- storage ------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        p = self.n_coefficients
        return {
            "kind": KIND,
            "format": FORMAT,
            "units": "m; covariance m^2; residual PSD m^2/(1/m), frequency 1/m",
            "model": "y = (s/reference_bay_m)^2 b(eta) + m(xi) + v_j (1 - xi) + v_(j+1) xi "
                     "+ sum_k c_(j,k) sin(k pi xi) + r(x); a_j = (v_j, c_(j,1..K)) ~ "
                     "N(coefficient_mean_m, coefficient_cov_m2) per span; r drawn from residual_psd",
            "rule": COEFFICIENT_RULE,
            "n_spans": self.n_spans,
            "n_coefficients": p,
            "basis": basis_names(p),
            "xi": list(self.xi),
            "mean_shape_m": list(self.mean_shape_m),
            "bay_shape": {"eta": list(self.eta), "shape_m": list(self.bay_shape_m),
                          "reference_bay_m": self.reference_bay_m,
                          "scaling": "(bay length / reference_bay_m)^2"},
            "coefficient_mean_m": list(self.coef_mean_m),
            "coefficient_cov_m2": [list(r) for r in self.coef_cov_m2],
            "coefficient_std_m": [float(v) for v in self.std_m()],
            "spans": self.spans,
            "residual_psd": self.residual.to_dict(),
            "meta": self.meta,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "<dict>") -> SpanLockedModel:
        try:
            if data.get("kind") != KIND:
                raise ValueError(f"kind {data.get('kind')!r} is not {KIND!r}")
            if data.get("format") != FORMAT:
                raise ValueError(f"format {data.get('format')!r} is not {FORMAT}")
            xi, m = _floats(data["xi"]), _floats(data["mean_shape_m"])
            bay = data["bay_shape"]
            eta, b = _floats(bay["eta"]), _floats(bay["shape_m"])
            ref = float(bay["reference_bay_m"])
            for name, t, v in (("xi", xi, m), ("bay_shape.eta", eta, b)):
                if len(t) != len(v) or len(t) < 2 or t[0] != 0.0 or t[-1] != 1.0 or np.any(np.diff(t) <= 0):
                    raise ValueError(f"{name} must increase from 0 to 1, as long as its shape")
            if not ref > 0.0:
                raise ValueError("bay_shape.reference_bay_m must be > 0")
            mean = _floats(data["coefficient_mean_m"])
            p = len(mean)
            cov = tuple(_floats(row) for row in data["coefficient_cov_m2"])
            if len(cov) != p or any(len(r) != p for r in cov):
                raise ValueError(f"coefficient_cov_m2 must be {p} x {p}")
            if not all(np.all(np.isfinite(a)) for a in (m, b, mean, cov)):
                raise ValueError("non-finite values")
            if list(data.get("basis", basis_names(p))) != basis_names(p) or int(data.get("n_coefficients", p)) != p:
                raise ValueError(f"basis and n_coefficients must be {basis_names(p)} and {p}")
            residual = PsdModel.from_dict(data["residual_psd"], f"{source} (residual_psd)")
            model = cls(xi, m, mean, cov, residual, eta, b, ref, spans=dict(data.get("spans", {})),
                        meta=dict(data.get("meta", {})))
            model.cholesky()
            return model
        except InputError:
            raise
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise InputError(f"{source}: not a span-locked model ({type(exc).__name__}: {exc})") from None

    def save_json(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=2) + "\n", encoding="utf-8")

    @classmethod
    def load_json(cls, path: str | Path) -> SpanLockedModel:
        path = Path(path)
        data = read_model_json(path, "span-locked model")
        if not isinstance(data, dict):
            raise InputError(f"{path}: not a span-locked model (a JSON object expected)")
        return cls.from_dict(data, str(path))


# --- layout -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Layout:
    """Spans and clamp bays: ``supports_m`` (n+1,) and, per span, its clamp points
    ``clamps_m`` (all spans' supports and droppers, increasing, supports included)."""

    supports_m: np.ndarray
    clamps_m: np.ndarray
    n_before: int = 0
    n_after: int = 0

    def span_xi(self, x_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(span index, xi) of every x (clipped to the layout)."""
        s = self.supports_m
        j = np.clip(np.searchsorted(s, x_m, side="right") - 1, 0, s.size - 2)
        return j, np.clip((x_m - s[j]) / (s[j + 1] - s[j]), 0.0, 1.0)

    def bay_eta(self, x_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(bay length, eta) of every x."""
        c = self.clamps_m
        i = np.clip(np.searchsorted(c, x_m, side="right") - 1, 0, c.size - 2)
        s = c[i + 1] - c[i]
        return s, np.clip((x_m - c[i]) / s, 0.0, 1.0)


def layout(design: CatenaryDesign, x_lo: float | None = None, x_hi: float | None = None) -> Layout:
    """The design's spans and clamp points, continued by mirrored spans to cover
    [x_lo, x_hi] (module docstring)."""
    s = np.asarray(design.support_x_m, float)
    lengths = np.diff(s)
    drop = [np.asarray(p, float) for p in design.dropper_positions_m]
    n = lengths.size
    starts, spans = list(s[:-1]), [(float(lengths[j]), drop[j]) for j in range(n)]
    before, after = [], []
    pos, i = s[0], 0
    while x_lo is not None and pos > x_lo + 1e-9:
        L = float(lengths[i % n])
        pos -= L
        before.append((pos, L, L - drop[i % n][::-1]))
        i += 1
    pos, i = s[-1], 0
    while x_hi is not None and pos < x_hi - 1e-9:
        j = n - 1 - (i % n)
        L = float(lengths[j])
        after.append((pos, L, L - drop[j][::-1]))
        pos += L
        i += 1
    seq = before[::-1] + [(starts[j], spans[j][0], spans[j][1]) for j in range(n)] + after
    supports = np.array([a for a, _, _ in seq] + [seq[-1][0] + seq[-1][1]])
    clamps = np.unique(np.concatenate([supports] + [a + p for a, _, p in seq]))
    clamps = clamps[np.concatenate([[True], np.diff(clamps) > 1e-6])]  # no zero-length bays
    return Layout(supports, clamps, len(before), len(after))


def bay_part(model: SpanLockedModel, lay: Layout, x_m: np.ndarray) -> np.ndarray:
    s, eta = lay.bay_eta(np.asarray(x_m, float))
    return model.bay_shape(eta, s)


def span_part(model: SpanLockedModel, supports_m: np.ndarray, coefs_m: np.ndarray, x_m: np.ndarray) -> np.ndarray:
    """Mean span shape plus per-span shapes at ``x_m`` for spans between consecutive
    ``supports_m`` ((n+1,)) with coefficient rows ``coefs_m`` ((n+1, p): row j = span j's
    a_j; the last row's support offset is the last support's, its sines unused)."""
    s = np.asarray(supports_m, float)
    x = np.asarray(x_m, float)
    j = np.clip(np.searchsorted(s, x, side="right") - 1, 0, s.size - 2)
    xi = np.clip((x - s[j]) / (s[j + 1] - s[j]), 0.0, 1.0)
    out = model.mean_shape(xi)
    p = model.n_coefficients
    if p >= 1:
        a = np.asarray(coefs_m, float)
        out = out + a[j, 0] * (1.0 - xi) + a[j + 1, 0] * xi
        if p >= 2:
            out = out + np.sum(a[j, 1:] * _sines(xi, p - 1), axis=1)
    return out


# --- fitting ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class SpanFit:
    """What the fit saw: the record less the bay term at `XI` of every span
    (``span_samples_m`` (S, N_XI)), the record less its chord at `ETA` of every bay,
    scaled to the reference bay (``bay_samples_m`` (n_bays, N_ETA): z_i / a_i), the residual on the
    section grid ``x_m`` and its Welch PSD, and the model."""

    model: SpanLockedModel
    span_samples_m: np.ndarray
    bay_samples_m: np.ndarray
    x_m: np.ndarray
    residual_m: np.ndarray
    residual_freq_per_m: np.ndarray
    residual_psd_m3: np.ndarray


def _design_matrix(n_spans: int, n_sines: int, xi: np.ndarray) -> sparse.csr_matrix:
    """Rows: span j, point i (j-major); columns: v_0 .. v_S, then c_(j,k) span-major."""
    n_xi = xi.size
    r = np.arange(n_xi)
    s = _sines(xi, n_sines)
    rows, cols, vals = [], [], []
    for j in range(n_spans):
        base = j * n_xi
        rows += [base + r, base + r]
        cols += [np.full(n_xi, j), np.full(n_xi, j + 1)]
        vals += [1.0 - xi, xi]
        for k in range(n_sines):
            rows.append(base + r)
            cols.append(np.full(n_xi, n_spans + 1 + j * n_sines + k))
            vals.append(s[:, k])
    return sparse.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                             shape=(n_spans * n_xi, n_spans + 1 + n_spans * n_sines))


def fit_span_model(design: CatenaryDesign, x_m: np.ndarray, raw_m: np.ndarray, grid_step_m: float,
                   psd_segment_m: float, meta: dict | None = None) -> SpanFit:
    """Fit the span-locked model (module docstring) to an irregularity ``raw_m`` on the
    uniform grid ``x_m`` that covers the design's section [0, L] (the section grid of
    `pipeline.IrregularityResult`): every span and clamp bay of the design is used.
    Raises `InputError` for fewer than `MIN_SPANS` spans or a grid short of the section."""
    x = np.asarray(x_m, float)
    y = np.asarray(raw_m, float)
    lay = layout(design)
    supports = lay.supports_m
    n_spans = supports.size - 1
    if n_spans < MIN_SPANS:
        raise InputError(f"a span-locked model needs a record over at least {MIN_SPANS} spans; "
                         f"the section of {design.name!r} has {n_spans}")
    if x[0] > supports[0] + 1e-6 or x[-1] < supports[-1] - 1e-6:
        raise InputError(f"the irregularity covers {x[0]:g}..{x[-1]:g} m, not the section 0..{supports[-1]:g} m")

    # 1. mean bay shape: every clamp bay less its chord, least squares on (s / s_ref)^2 b(eta)
    c = lay.clamps_m
    bays = np.diff(c)
    ref = float(np.median(bays))
    ends = np.interp(c, x, y)
    pts = c[:-1, None] + ETA[None, :] * bays[:, None]
    z = np.interp(pts, x, y) - (ends[:-1, None] * (1.0 - ETA) + ends[1:, None] * ETA)
    a_bay = (bays / ref) ** 2
    bay_shape = (a_bay @ z) / np.sum(a_bay**2)
    bay_shape[[0, -1]] = 0.0
    bay_samples = z / a_bay[:, None]  # each bay scaled to the reference bay (for the figure)
    shapes = SpanLockedModel(_floats(XI), (0.0,) * N_XI, (), (), _NO_RESIDUAL, _floats(ETA), _floats(bay_shape), ref)
    y_span = y - bay_part(shapes, lay, x)

    # 2. mean span shape of the record less the bay term, its chord replaced by one level
    lengths = np.diff(supports)
    span_pts = supports[:-1, None] + XI[None, :] * lengths[:, None]
    span_samples = np.interp(span_pts, x, y_span)  # (S, N_XI)
    mbar = span_samples.mean(axis=0)
    mean_shape = mbar - (1.0 - XI) * mbar[0] - XI * mbar[-1] + 0.5 * (mbar[0] + mbar[-1])

    # 3. per-span coefficients: one least-squares problem (shared support offsets)
    p = coefficient_count(n_spans)
    n_sines = max(0, p - 1)
    offsets, sines = np.zeros(n_spans + 1), np.zeros((n_spans, n_sines))
    if p >= 1:
        a = _design_matrix(n_spans, n_sines, XI)
        sol = spsolve((a.T @ a).tocsc(), a.T @ (span_samples - mean_shape[None, :]).ravel())
        offsets, sines = sol[: n_spans + 1], sol[n_spans + 1:].reshape(n_spans, n_sines)
    coefs = np.column_stack([offsets[:-1], sines])[:, :p]  # a_j, (S, p)
    coef_mean = coefs.mean(axis=0)
    coef_cov = np.cov(coefs, rowvar=False, ddof=1).reshape(p, p) if p else np.zeros((0, 0))
    rows = np.zeros((n_spans + 1, p))  # row j: span j's a_j; the last row: the last support's offset
    rows[:n_spans] = coefs
    if p:
        rows[n_spans, 0] = offsets[-1]

    # 4. residual over the section and its PSD model
    shapes = SpanLockedModel(_floats(XI), _floats(mean_shape), _floats(coef_mean), tuple(map(_floats, coef_cov)),
                             _NO_RESIDUAL, _floats(ETA), _floats(bay_shape), ref)
    sec = (x >= supports[0] - 1e-9) & (x <= supports[-1] + 1e-9)
    xs = x[sec]
    locked = bay_part(shapes, lay, xs) + span_part(shapes, supports, rows, xs)
    residual = y[sec] - locked
    f, g = welch_psd(residual, grid_step_m, psd_segment_m)
    rms = (lambda v: float(np.sqrt(np.mean((v - np.mean(v)) ** 2))))
    meta = dict(meta or {}) | {
        "n_xi": N_XI, "n_eta": N_ETA, "n_bays": int(bays.size),
        "residual_rms_m": float(np.sqrt(np.mean(residual ** 2))),
        "span_locked_rms_m": rms(locked),
        "bay_term_rms_m": rms(bay_part(shapes, lay, xs)),
        "mean_shape_rms_m": rms(mean_shape),
        "mean_shape_sag_m": span_sag_m(XI, mean_shape),
    }
    residual_model = fit_psd_model(f, g, expected_peak_frequencies(design), RESIDUAL_PSD_MODEL,
                                   {"fitted_to": "residual of the span-locked fit", "psd_segment_m": psd_segment_m,
                                    "grid_step_m": grid_step_m, "data_raw_rms_m": meta["residual_rms_m"]})
    spans = {"n_spans": int(n_spans), "support_x_m": [float(v) for v in supports],
             "lengths_m": [float(v) for v in lengths], "support_offsets_m": [float(v) for v in offsets],
             "sine_coefficients_m": [[float(v) for v in r] for r in sines]}
    model = SpanLockedModel(shapes.xi, shapes.mean_shape_m, shapes.coef_mean_m, shapes.coef_cov_m2, residual_model,
                            shapes.eta, shapes.bay_shape_m, ref, spans=spans, meta=meta)
    return SpanFit(model, span_samples, bay_samples, xs, residual, f, g)


# --- realisations -----------------------------------------------------------------------------
def span_rng(seed: int, k: int, stream: int) -> np.random.Generator:
    """Generator of the per-span coefficients of realisation ``k``: ``stream`` 1 the
    section's spans, 2 the spans after it, 3 before it (module docstring)."""
    if seed < 0 or k < 0:
        raise ValueError("seed and realisation index must be >= 0")
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(k), int(stream)]))


def draw_coefficients(model: SpanLockedModel, n_rows: int, rng: np.random.Generator) -> np.ndarray:
    """(n_rows, p) rows drawn from N(mean, cov): mean + z C^T, z standard normal (n_rows, p)."""
    p = model.n_coefficients
    if p == 0:
        return np.zeros((n_rows, 0))
    z = rng.standard_normal((n_rows, p))
    return np.asarray(model.coef_mean_m, float)[None, :] + z @ model.cholesky().T


def span_coefficients(model: SpanLockedModel, lay: Layout, n_spans: int, seed: int, k: int) -> np.ndarray:
    """(spans of ``lay`` + 1, p) coefficient rows of realisation ``k`` (module docstring)."""
    section = draw_coefficients(model, n_spans + 1, span_rng(seed, k, 1))
    after = draw_coefficients(model, lay.n_after, span_rng(seed, k, 2))
    before = draw_coefficients(model, lay.n_before, span_rng(seed, k, 3))[::-1]  # drawn -1, -2, ...
    return np.vstack([before, section, after])


def span_locked_part(model: SpanLockedModel, design: CatenaryDesign, x_m: np.ndarray, seed: int, k: int) -> np.ndarray:
    """The span-locked part (bay, mean span and per-span shapes) of realisation ``k``."""
    x = np.asarray(x_m, float)
    lay = layout(design, float(x[0]), float(x[-1]))
    coefs = span_coefficients(model, lay, design.n_spans, seed, k)
    return bay_part(model, lay, x) + span_part(model, lay.supports_m, coefs, x)


def draw_span_locked(model: SpanLockedModel, design: CatenaryDesign, x_m: np.ndarray, step_m: float,
                     seed: int, k: int) -> np.ndarray:
    """Realisation ``k`` of ``seed`` on the uniform grid ``x_m`` (step ``step_m``): the
    span-locked part plus the residual drawn by `stochastic.draw_realisation`."""
    x = np.asarray(x_m, float)
    return span_locked_part(model, design, x, seed, k) + draw_realisation(model.residual, x.size, step_m, seed, k)


def coefficient_rule_text(model: SpanLockedModel) -> str:
    """One line: spans, the rule and p, the basis."""
    s, p = model.n_spans, model.n_coefficients
    basis = ", ".join(basis_names(p)) if p else "none (mean shapes and residual only)"
    return (f"{s} spans: p = min({MAX_COEFFICIENTS}, floor(({s} - 1) / {SPANS_PER_COEFFICIENT})) = {p} "
            f"random coefficients per span: {basis}")


def span_sag_m(xi: np.ndarray, shape_m: np.ndarray) -> float:
    """``a`` of the least-squares fit a sin(pi xi) + c to a span shape (negative: lower mid-span)."""
    xi = np.asarray(xi, float)
    return float(np.linalg.lstsq(np.column_stack([np.sin(np.pi * xi), np.ones_like(xi)]),
                                 np.asarray(shape_m, float), rcond=None)[0][0])
