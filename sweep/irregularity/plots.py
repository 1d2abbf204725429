"""Figures like the paper's (Agg backend, PNG files):

- ``fig4_height.png``: measured contact-wire height and nominal design height (Fig. 4;
  only for a height record)
- ``fig5_irregularity_raw.png``: raw irregularity along the section (Fig. 5)
- ``fig6_psd.png``: PSD of the raw and filtered irregularity with the span, half-span and
  dropper-spacing peaks marked (Fig. 6)
- ``fig8_irregularity_filtered.png``: filtered irregularity over the raw one (Fig. 8)
- ``fig9_keypoints.png``: filtered irregularity at the dropper and steady-arm points (Fig. 9)

and for a span-locked model (`plot_span_model`, docs/model.md#span-locked-realisations):

- ``fig_span_shape.png``: the mean span shape over the record's spans (bay term removed)
  with the model's +-1 sigma of the per-span shapes, and the mean bay shape over the bays
- ``fig_span_psd.png``: the record's PSD against the realisations' mean and 5-95 % band
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from sweep.irregularity.pipeline import IrregularityResult  # noqa: E402

_MM = 1e3


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_all(result: IrregularityResult, out_dir: str | Path, cutoff_per_m: float | None = None,
             filter_text: str = "") -> list[Path]:
    """Write the figures into ``out_dir``; return their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    x = result.x_m
    paths = []

    if result.height_m is not None:
        fig, ax = plt.subplots(figsize=(10, 3.2))
        ax.plot(x, result.height_m, lw=0.5, label="record")
        ax.plot(x, result.design_height_m, lw=0.8, ls="--", label="nominal (contact height - pre-sag)")
        ax.set(xlabel="chainage (m)", ylabel="contact-wire height (m)", title="Contact-wire height")
        ax.legend(loc="lower right", fontsize=8)
        paths.append(_save(fig, out / "fig4_height.png"))

    fig, ax = plt.subplots(figsize=(10, 3.2))
    ax.plot(x, result.raw_m * _MM, lw=0.4)
    ax.set(xlabel="chainage (m)", ylabel="irregularity (mm)", title="Contact-wire irregularity (raw)")
    paths.append(_save(fig, out / "fig5_irregularity_raw.png"))

    fig, ax = plt.subplots(figsize=(7, 4))
    f = result.psd["frequency_per_m"].to_numpy()
    sel = f > 0
    ax.loglog(f[sel], result.psd["psd_raw"].to_numpy()[sel], lw=0.8, label="raw")
    ax.loglog(f[sel], np.clip(result.psd["psd_filtered"].to_numpy()[sel], 1e-30, None), lw=0.8, label="filtered")
    for row in result.peaks.itertuples():
        if row.found:
            ax.plot(row.frequency_per_m, row.psd_m3, "kv", ms=5)
            ax.annotate(f"{row.label}\n{row.wavelength_m:.1f} m", (row.frequency_per_m, row.psd_m3),
                        textcoords="offset points", xytext=(4, 6), fontsize=7)
    if cutoff_per_m is not None:
        ax.axvline(cutoff_per_m, color="grey", ls=":", lw=0.8, label=f"cut-off {cutoff_per_m:g} 1/m (−3 dB as applied{', ' + filter_text if filter_text else ''})")
    praw = result.psd["psd_raw"].to_numpy()[sel]
    ax.set_ylim(max(praw.min() * 0.1, praw.max() * 1e-9), praw.max() * 5)
    ax.set(xlabel="spatial frequency (1/m)", ylabel="PSD (m$^2$/(1/m))", title="PSD of the irregularity")
    ax.legend(fontsize=8)
    paths.append(_save(fig, out / "fig6_psd.png"))

    fig, ax = plt.subplots(figsize=(10, 3.2))
    ax.plot(x, result.raw_m * _MM, lw=0.4, color="0.75", label="raw")
    ax.plot(x, result.filtered_m * _MM, lw=0.7, label="filtered")
    ax.set(xlabel="chainage (m)", ylabel="irregularity (mm)", title="Filtered contact-wire irregularity")
    ax.legend(loc="lower right", fontsize=8)
    paths.append(_save(fig, out / "fig8_irregularity_filtered.png"))

    fig, ax = plt.subplots(figsize=(10, 3.2))
    ax.plot(x, result.filtered_m * _MM, lw=0.5, color="0.6", label="filtered")
    kp = result.keypoints
    for kind, marker in (("dropper", "o"), ("steady_arm", "s")):
        k = kp[kp["kind"] == kind]
        ax.plot(k["x_m"], k["offset_m"] * _MM, marker, ms=3, ls="none", label=kind.replace("_", " "))
    ax.set(xlabel="chainage (m)", ylabel="irregularity (mm)", title="Irregularity at dropper and steady-arm points")
    ax.legend(loc="lower right", fontsize=8)
    paths.append(_save(fig, out / "fig9_keypoints.png"))
    return paths


def plot_span_model(fit, record: IrregularityResult, realisation_psd_m3: np.ndarray, out_dir: str | Path) -> list[Path]:
    """The span-locked model's figures (module docstring). ``fit``: a `span_locked.SpanFit`;
    ``realisation_psd_m3``: (n, k) raw PSDs of n realisations on the record's frequencies."""
    from sweep.irregularity.span_locked import XI, basis_names

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    model = fit.model
    paths = []

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 3.8), gridspec_kw={"width_ratios": [2, 1]})
    for row in fit.span_samples_m:
        ax.plot(XI, row * _MM, lw=0.4, color="0.75")
    m = np.asarray(model.mean_shape_m)
    p = model.n_coefficients
    if p:
        # the per-span shape's variance at xi: b^T C b (span j's own a_j) + var(v_(j+1)) xi^2
        basis = np.column_stack([1.0 - XI] + [np.sin(k * np.pi * XI) for k in range(1, p)])
        cov = model.covariance()
        sd = np.sqrt(np.einsum("ij,jk,ik->i", basis, cov, basis) + cov[0, 0] * XI**2)
        ax.fill_between(XI, (m - sd) * _MM, (m + sd) * _MM, color="C0", alpha=0.25,
                        label=f"model ±1σ ({', '.join(basis_names(p))})")
    ax.plot(XI, m * _MM, lw=1.6, color="C0", label=f"mean span shape ({model.n_spans} spans)")
    ax.plot([], [], lw=0.4, color="0.75", label="record's spans (bay term removed)")
    ax.set(xlabel="ξ (position in the span)", ylabel="irregularity (mm)", title="Span-locked shape")
    ax.legend(fontsize=7, loc="lower left")
    eta = np.asarray(model.eta)
    for row in fit.bay_samples_m[:: max(1, len(fit.bay_samples_m) // 200)]:
        bx.plot(eta, row * _MM, lw=0.3, color="0.8")
    bx.plot(eta, np.asarray(model.bay_shape_m) * _MM, lw=1.6, color="C1",
            label=f"mean bay shape ({model.meta.get('n_bays', len(fit.bay_samples_m))} bays)")
    bx.set(xlabel="η (position in the clamp bay)", ylabel=f"mm, scaled to a {model.reference_bay_m:g} m bay",
           title="Bay shape")
    lo, hi = np.percentile(fit.bay_samples_m * _MM, [2, 98])
    bx.set_ylim(lo, hi)
    bx.legend(fontsize=7, loc="lower left")
    paths.append(_save(fig, out / "fig_span_shape.png"))

    fig, ax = plt.subplots(figsize=(7, 4))
    f = record.psd["frequency_per_m"].to_numpy()
    sel = f > 0
    real = np.asarray(realisation_psd_m3, float)
    lo, hi = np.percentile(real, [5, 95], axis=0)
    ax.fill_between(f[sel], lo[sel], hi[sel], color="C1", alpha=0.3,
                    label=f"realisations 5–95 % (n = {real.shape[0]})")
    ax.loglog(f[sel], real.mean(axis=0)[sel], lw=0.9, color="C1", label="realisations' mean")
    ax.loglog(f[sel], record.psd["psd_raw"].to_numpy()[sel], lw=0.7, color="C0", label="record")
    praw = record.psd["psd_raw"].to_numpy()[sel]
    ax.set_ylim(max(praw.min() * 0.1, praw.max() * 1e-9), praw.max() * 5)
    ax.set(xlabel="spatial frequency (1/m)", ylabel="PSD (m$^2$/(1/m))",
           title="PSD: record and span-locked realisations")
    ax.legend(fontsize=8)
    paths.append(_save(fig, out / "fig_span_psd.png"))
    return paths
