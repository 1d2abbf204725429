"""Contact-force PSD against spatial frequency (paper Fig. 14), span and dropper frequencies
marked from the run's catenary settings."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from sweep.report.common import FigureOutcome, method_color, panel_grid, save, skipped, speed_label
from sweep.report.loading import RunOutput, mean_of
from sweep.report.points import at_point, study_view
from sweep.report.selection import representative_cases


def mean_dropper_spacing_m(dropper_positions_m: Any) -> float | None:
    """Mean distance between neighbouring droppers of a span, over all spans
    (``settings.catenary.dropper_positions_m``: one list of positions per span)."""
    try:
        gaps = np.concatenate([np.diff(np.asarray(p, dtype=float)) for p in dropper_positions_m])
    except (TypeError, ValueError):
        return None
    return mean_of(gaps)


PSD_DECADES = 5.0  # the y axis reaches at most this many decades below the largest value shown


def psd_upper_frequency(band_per_m: float | None, marks_per_m: list[float], f_data: float) -> float:
    """The x limit of a PSD panel (1/m): 1.25 times the filter's cut-off at the panel's speed
    (0.3 1/m without it), at least 1.5 times the highest marked frequency, at most the data's."""
    f = 1.25 * band_per_m if band_per_m else 0.3
    return min(f_data, max([f] + [1.5 * m for m in marks_per_m]))


def psd_y_limits(values: np.ndarray) -> tuple[float, float] | None:
    """y limits of a log PSD panel from the values shown: a little above the peak, a little
    below the smallest value but at most `PSD_DECADES` decades under the peak."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v) & (v > 0)]
    if v.size == 0:
        return None
    hi = float(v.max())
    lo = max(float(v.min()), hi * 10.0 ** -PSD_DECADES)
    return lo / 2.0, hi * 2.0


def _psd_panel(ax, at, by_case: dict, speed: float, marks: list, cutoff: float | None, f_data: float,
               methods: list[str]) -> None:
    """The PSDs of the cases ``at`` (one speed; their spectra in ``by_case``) into ``ax``, the
    marked frequencies and the filter's cut-off at the speed."""
    band = cutoff / (speed / 3.6) if cutoff else None  # the filter's cut-off at this speed (1/m)
    f_hi = psd_upper_frequency(band, [f for _, f, _ in marks], f_data)
    shown = []
    for _, case in at.iterrows():
        c = by_case.get(case["case_id"])
        if c is not None:
            c = c.sort_values("frequency_per_m")
            ax.semilogy(c["frequency_per_m"], c["psd"], lw=0.9, color=method_color(case["method"], methods),
                        label=case["method"])
            shown.append(c.loc[c["frequency_per_m"] <= f_hi, "psd"].to_numpy(float))
    for label, f, color in marks:
        ax.axvline(f, ls="--", lw=0.8, color=color, label=label)
    if band is not None and band < f_hi:
        ax.axvline(band, ls=":", lw=1.0, color="C1", label=f"{cutoff:g} Hz at {speed_label(speed)} km/h "
                                                             f"= {band:.3g} 1/m")
    ax.set_xlim(0, f_hi)
    lims = psd_y_limits(np.concatenate(shown) if shown else np.array([]))
    if lims is not None:
        ax.set_ylim(*lims)
    ax.set_xlabel("spatial frequency (1/m)")
    ax.set_ylabel("PSD (N² m)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)


def psd_figure(run: RunOutput, out_dir: Path) -> FigureOutcome:
    """Contact-force PSD against spatial frequency per speed, with 1/span and 1/dropper
    spacing marked when the metadata give the catenary."""
    title = "PSD of the contact force"
    if run.psd is None:
        return skipped(title, run.problems.get("psd.parquet", "no PSD table"))
    sel = representative_cases(run.ok)
    psd = run.psd[run.psd["case_id"].isin(set(sel["case_id"]))]
    psd = psd[np.isfinite(psd["psd"]) & (psd["psd"] > 0) & (psd["frequency_per_m"] > 0)]
    if psd.empty:
        return skipped(title, "psd.parquet has no positive values for the ok cases")
    span_m = mean_of(run.setting("catenary", "span_lengths_m"))
    dropper_m = mean_dropper_spacing_m(run.setting("catenary", "dropper_positions_m"))
    marks = [(f"1/span = {1 / span_m:.3g} 1/m", 1 / span_m, "k")] if span_m else []
    marks += [(f"1/dropper spacing = {1 / dropper_m:.3g} 1/m", 1 / dropper_m, "0.5")] if dropper_m else []
    cutoff = run.setting("analysis", "cutoff_hz")
    cutoff = float(cutoff) if isinstance(cutoff, (int, float)) and not isinstance(cutoff, bool) and cutoff > 0 else None
    f_data = float(psd["frequency_per_m"].max())
    methods = run.methods()
    study = study_view(run)
    if study is None:
        by_case = dict(tuple(psd.groupby("case_id", sort=False)))
        speeds = sorted(sel.loc[sel["case_id"].isin(set(by_case)), "speed_kmh"].unique())
        fig, axes = panel_grid(len(speeds))
        for ax, speed in zip(axes, speeds):
            _psd_panel(ax, sel[sel["speed_kmh"] == speed], by_case, speed, marks, cutoff, f_data, methods)
            ax.set_title(f"{speed_label(speed)} km/h")
    else:
        title = f"{title}, {study.title_note()}"
        points = study.shown()
        rows = []
        for p in points:
            sub = at_point(run, p)
            at = representative_cases(sub.ok)
            spectra = sub.psd[sub.psd["case_id"].isin(set(at["case_id"]))] if sub.psd is not None else psd.iloc[0:0]
            spectra = spectra[np.isfinite(spectra["psd"]) & (spectra["psd"] > 0) & (spectra["frequency_per_m"] > 0)]
            rows.append((p, at, dict(tuple(spectra.groupby("case_id", sort=False)))))
        speeds = sorted({v for _, at, by_case in rows for v in at.loc[at["case_id"].isin(set(by_case)), "speed_kmh"]})
        fig, grid = plt.subplots(len(points), len(speeds), figsize=(4.2 * len(speeds), 3.0 * len(points) + 0.6),
                                 constrained_layout=True, squeeze=False)
        for row, (p, at, by_case) in zip(grid, rows):
            for ax, speed in zip(row, speeds):
                _psd_panel(ax, at[at["speed_kmh"] == speed], by_case, speed, marks, cutoff, f_data, methods)
                ax.set_title(f"{study.panel_title(p, 48)}\n{speed_label(speed)} km/h", fontsize=8)
        fig.suptitle(title)
    name = save(fig, out_dir, "psd.png")
    if span_m and dropper_m:
        note = f"Dashed: 1/mean span ({span_m:.4g} m) and 1/mean dropper spacing ({dropper_m:.4g} m)."
    else:
        unknown = [k for k, v in (("span_lengths_m", span_m), ("dropper_positions_m", dropper_m)) if not v]
        note = (f"The metadata lack settings.catenary.{' and settings.catenary.'.join(unknown)}, "
                "so those frequencies are not marked."
                + (f" Dashed: 1/mean span ({span_m:.4g} m)." if span_m else "")
                + (f" Dashed: 1/mean dropper spacing ({dropper_m:.4g} m)." if dropper_m else ""))
    if cutoff:
        note += (f" Dotted: the {cutoff:g} Hz cut-off of the statistics' filter at the panel's speed (cut-off / "
                 "speed); the axis runs to 1.25 times it (at least 1.5 times the highest marked frequency).")
    note += (f" The y axis spans the shown band's values (at most {PSD_DECADES:g} decades below the peak), not "
             "the tail of near-zero values up to the sampling's Nyquist frequency.")
    caption = f"PSD of the contact force (psd.parquet), one realisation per method. {note}"
    if study is not None:
        caption += " " + study.caption()
    return FigureOutcome(title, caption, file=name)
