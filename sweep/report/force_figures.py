"""Per-speed figures of one realisation: contact force along the track (paper Figs 12, 17,
22) and boxplots with the Eq. (12) whiskers (Figs 13a, 18)."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from sweep.report.common import (FigureOutcome, method_color, method_label, panel_grid, save, shared_y,
                                 skipped, speed_label)
from sweep.report.loading import RunOutput
from sweep.report.points import at_point, study_view
from sweep.report.selection import representative_cases


def _realisation_note(sel: pd.DataFrame) -> str:
    """``"ideal r=0, tcud r=0, rigid r=0/1"``: the realisations each method shows."""
    used = sel.groupby("method", sort=False)["realisation"].unique()
    return ", ".join(f"{m} r={'/'.join(str(int(r)) for r in sorted(rs))}" for m, rs in used.items())


def analysis_window_m(run: RunOutput) -> tuple[float, float] | None:
    """``settings.analysis.window_m`` of the run (``None`` where absent or unusable)."""
    try:
        a, b = (float(v) for v in run.setting("analysis", "window_m"))
    except (TypeError, ValueError):
        return None
    return (a, b) if b > a else None


def filter_band(run: RunOutput) -> str:
    """``"0-20 Hz"`` from ``settings.analysis.cutoff_hz``, else ``"low-pass"``."""
    f = run.setting("analysis", "cutoff_hz")
    return f"0-{f:g} Hz" if isinstance(f, (int, float)) and not isinstance(f, bool) and f > 0 else "low-pass"


def filter_note(run: RunOutput) -> str:
    """The force filter as recorded in the run (``settings.analysis.filter``), e.g. "Filter:
    zero-phase Butterworth of order 4, -3 dB at 20 Hz as applied (single pass designed at
    22.33 Hz)."; "" for a run without that record."""
    f = run.setting("analysis", "filter")
    if not isinstance(f, dict):
        return ""
    try:
        mode = str(f["mode"]).replace("_", "-")
        return (f"Filter: {mode} Butterworth of order {int(f['order'])}, −3 dB at {float(f['cutoff']):g} Hz as "
                f"applied (single pass designed at {float(f['design_frequency']):.2f} Hz).")
    except (KeyError, TypeError, ValueError):
        return ""


def _force_panel(ax, run: RunOutput, at: pd.DataFrame, ts: pd.DataFrame, methods: list[str]) -> None:
    """The filtered force of the cases ``at`` (rows of the cases table) from ``ts`` into ``ax``."""
    for _, case in at.iterrows():
        c = ts[ts["case_id"] == case["case_id"]].sort_values("x_m")
        if len(c):
            ax.plot(c["x_m"], c["force_filtered_N"], lw=0.8, color=method_color(case["method"], methods),
                    label=f"{method_label(case['method'])} (r={int(case['realisation'])})")
    ax.set_ylabel(f"contact force, {filter_band(run)} (N)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")


def force_along_track(run: RunOutput, out_dir: Path) -> list[FigureOutcome]:
    """One PNG per speed: filtered contact force against chainage, the methods overlaid (a
    study: a panel per point, `sweep.report.points`)."""
    title = "Contact force along the track"
    if run.timeseries_dir is None:
        return [skipped(title, run.problems.get("timeseries", "no time series"))]
    sel = representative_cases(run.ok)
    if sel.empty:
        return [skipped(title, "no case finished ok")]
    study = study_view(run)
    points = study.shown() if study is not None else [None]
    chosen = {p: (sel if p is None else representative_cases(at_point(run, p).ok)) for p in points}
    window = analysis_window_m(run)
    band = filter_band(run)
    methods = run.methods()
    outcomes = []
    for speed in sorted(sel["speed_kmh"].unique()):
        t = f"{title} at {speed_label(speed)} km/h" + (f", {study.title_note()}" if study is not None else "")
        at = {p: c[c["speed_kmh"] == speed] for p, c in chosen.items()}
        ts = run.read_force(sorted({cid for c in at.values() for cid in c["case_id"]}))
        if window is not None:
            ts = ts[(ts["x_m"] >= window[0]) & (ts["x_m"] <= window[1])]
        if ts.empty:
            outcomes.append(skipped(t, "the time series hold no rows for the cases of this speed"))
            continue
        fig, axes = plt.subplots(len(points), 1, figsize=(11, 3.8 if study is None else 3.0 * len(points) + 0.8),
                                 constrained_layout=True, squeeze=False, sharex=study is not None)
        for ax, p in zip(axes[:, 0], points):
            _force_panel(ax, run, at[p], ts, methods)
            if p is None:
                ax.set_title(t)
            else:
                ax.set_title(study.panel_title(p, 110), fontsize=9)
        axes[-1, 0].set_xlabel("chainage x (m)")
        if study is not None:
            shared_y(axes[:, 0])
            fig.suptitle(t)
        name = save(fig, out_dir, f"force_along_track_{speed_label(speed)}kmh.png")
        span = (f"over the analysis window {window[0]:g}-{window[1]:g} m" if window
                else "over the whole record (no settings.analysis.window_m in the metadata)")
        shown = pd.concat(list(at.values()))
        caption = (f"Filtered ({band}) contact force {span}; one realisation per method "
                   f"({_realisation_note(shown)}).")
        if study is not None:
            caption += " " + study.caption()
        outcomes.append(FigureOutcome(t, caption, file=name))
    return outcomes


_FLIER = {"marker": "o", "markersize": 4, "markerfacecolor": "k"}


def boxplot_legend_handles(art: dict) -> list:
    """Legend entries of the boxplot's markers, styled as ``art`` (the artists of ``bxp``) drew
    them: box, median, whiskers (Eq. 12), mean and the dots of the actual min and max."""
    median, mean = art["medians"][0], art["means"][0]
    return [
        Patch(facecolor="0.8", edgecolor="k", label="box: Q1 to Q3 (colour: method)"),
        Line2D([], [], color=median.get_color(), lw=median.get_linewidth(), label="median"),
        Line2D([], [], color="k", lw=1, marker="|", ms=8, label="whiskers: Q1 − 1.5 IQR, Q3 + 1.5 IQR (Eq. 12)"),
        Line2D([], [], ls="none", marker=mean.get_marker(), color=mean.get_markerfacecolor(),
               markeredgecolor=mean.get_markeredgecolor(), label="mean"),
        Line2D([], [], ls="none", marker=_FLIER["marker"], ms=_FLIER["markersize"], color="k",
               label="dots: actual min and max (outside the whiskers or not)"),
    ]


def _box_panel(ax, at: pd.DataFrame, methods: list[str]) -> dict:
    """The boxes of the cases ``at`` (one speed) into ``ax``; returns the artists of ``bxp``."""
    stats = [{"label": r["method"], "q1": r["q1_N"], "med": r["median_N"], "q3": r["q3_N"],
              "whislo": r["whisker_low_N"], "whishi": r["whisker_high_N"], "mean": r["mean_N"],
              "fliers": np.array([v for v in (r["min_N"], r["max_N"]) if np.isfinite(v)])}
             for _, r in at.iterrows()]
    art = ax.bxp(stats, showmeans=True, patch_artist=True, widths=0.55, flierprops=_FLIER)
    for patch, m in zip(art["boxes"], at["method"]):
        patch.set_facecolor(method_color(m, methods))
        patch.set_alpha(0.45)
    ax.set_ylabel("contact force (N)")
    ax.grid(axis="y", alpha=0.3)
    return art


def boxplots(run: RunOutput, out_dir: Path) -> FigureOutcome:
    """Boxes from the cases table's q1/median/q3 and Eq. (12) whiskers, one panel per speed
    (a study: a row of panels per point)."""
    title = "Boxplots of the contact force"
    sel = representative_cases(run.ok)
    if sel.empty:
        return skipped(title, "no case finished ok")
    methods = run.methods()
    speeds = sorted(sel["speed_kmh"].unique())
    study = study_view(run)
    art = None
    if study is None:
        fig, axes = panel_grid(len(speeds))
        for ax, speed in zip(axes, speeds):
            art = _box_panel(ax, sel[sel["speed_kmh"] == speed], methods)
            ax.set_title(f"{speed_label(speed)} km/h")
        shown = sel
    else:
        title = f"{title}, {study.title_note()}"
        points = study.shown()
        fig, grid = plt.subplots(len(points), len(speeds), figsize=(4.2 * len(speeds), 3.0 * len(points) + 0.9),
                                 constrained_layout=True, squeeze=False)
        parts = []
        for row, p in zip(grid, points):
            at = representative_cases(at_point(run, p).ok)
            parts.append(at)
            for ax, speed in zip(row, speeds):
                here = at[at["speed_kmh"] == speed]
                ax.set_title(f"{study.panel_title(p, 48)}\n{speed_label(speed)} km/h", fontsize=8)
                if here.empty:
                    ax.text(0.5, 0.5, "no case finished ok", ha="center", va="center", transform=ax.transAxes)
                    continue
                art = _box_panel(ax, here, methods)
        shared_y(grid.ravel())
        fig.suptitle(title)
        shown = pd.concat(parts)
    if art is not None:  # (a study's figure of one or two speeds is narrow: the legend on more rows)
        fig.legend(handles=boxplot_legend_handles(art), loc="outside lower center", fontsize=8, frameon=False,
                   ncol=5 if study is None or len(speeds) > 2 else 2)
    name = save(fig, out_dir, "boxplots.png")
    caption = ("Box: Q1, median, Q3 of the filtered force; whiskers Q1 - 1.5 IQR and Q3 + 1.5 IQR "
               "(paper Eq. 12, from cases.parquet); triangle: mean; dots: actual min and max. "
               f"One realisation per method and speed ({_realisation_note(shown)}).")
    if study is not None:
        caption += " " + study.caption()
    return FigureOutcome(title, caption, file=name)
