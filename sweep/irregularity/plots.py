"""Figures like the paper's (Agg backend, PNG files):

- ``fig4_height.png``: measured contact-wire height and nominal design height (Fig. 4;
  only for a height record)
- ``fig5_irregularity_raw.png``: raw irregularity along the section (Fig. 5)
- ``fig6_psd.png``: PSD of the raw and filtered irregularity with the span, half-span and
  dropper-spacing peaks marked (Fig. 6)
- ``fig8_irregularity_filtered.png``: filtered irregularity over the raw one (Fig. 8)
- ``fig9_keypoints.png``: filtered irregularity at the dropper and steady-arm points (Fig. 9)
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
