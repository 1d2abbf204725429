"""Trains of several pantographs: statistics against speed per pantograph, and
the force along the track of the leading and trailing heads together.

The other figures of the report show one pantograph: the leading one of the sweep's first
train (`leading`).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import matplotlib.pyplot as plt

from sweep.report.common import MAX_FORCE_LIMIT_N, FigureOutcome, method_color, method_label, save, skipped, speed_label
from sweep.report.force_figures import analysis_window_m, filter_band
from sweep.report.loading import RunOutput
from sweep.report.selection import over_realisations
from sweep.run.comparison import TRAILING_VS_LEADING

TRAIN_FILES_GLOB = "train*.png"
_PANELS = (("max_N", "maximum (N)"), ("min_N", "minimum (N)"), ("std_N", "σ (N)"), ("contact_loss_pct", "contact loss (%)"))
_HEAD_STYLES = ("-", "--", ":", "-.")


def trains(run: RunOutput) -> list[str]:
    """The run's trains (``pantograph_positions_m`` labels) in the sweep's order."""
    return list(dict.fromkeys(run.cases["pantograph_positions_m"]))


def several(run: RunOutput) -> list[str]:
    """The trains with more than one pantograph."""
    return [t for t in trains(run) if "," in t]


def leading(run: RunOutput) -> RunOutput:
    """``run`` with the leading pantograph of its first train only: its cases' rows, PSDs,
    time series and method comparisons."""
    train = trains(run)[0]
    cases = run.cases[(run.cases["pantograph_positions_m"] == train) & (run.cases["pantograph"] == 0)]
    psd = run.psd
    if psd is not None:
        psd = psd[(psd["pantograph"] == 0) & psd["case_id"].isin(set(cases["case_id"]))]
    c = run.comparison
    if "pantograph" in c.columns:
        c = c[(c["pantograph_positions_m"] == train) & (c["pantograph"] == 0) & (c["comparison"] != TRAILING_VS_LEADING)]
    return replace(run, cases=cases, psd=psd, comparison=c, pantograph=0)


def head_label(train: str, h: int) -> str:
    offset = train.split(",")[h]
    return "leading" if h == 0 else f"pantograph {h} ({offset} m behind)"


def trains_vs_speed(run: RunOutput, out_dir: Path, defect_set: str, point: str = "") -> FigureOutcome | None:
    """One row of panels per train of several pantographs: max, min, σ and contact loss
    against speed, each method (colour) and pantograph (line style). None without such trains.
    ``point``: the study point ``run`` holds, said in the title (`sweep.report.points`)."""
    multi = several(run)
    if not multi:
        return None
    title = "Pantographs of a train against speed" + (f", {point}" if point else "")
    ok = run.ok[run.ok["defect_set"] == defect_set]
    methods = run.methods()
    fig, axes = plt.subplots(len(multi), len(_PANELS), figsize=(3.6 * len(_PANELS), 2.8 * len(multi)),
                             constrained_layout=True, squeeze=False)
    for row, train in zip(axes, multi):
        at = ok[ok["pantograph_positions_m"] == train]
        for ax, (column, label) in zip(row, _PANELS):
            for h in sorted(at["pantograph"].unique()):
                agg = over_realisations(at[at["pantograph"] == h], column)
                for m in methods:
                    a = agg[agg["method"] == m]
                    if len(a):
                        ax.plot(a["speed_kmh"], a["mean"], _HEAD_STYLES[h % len(_HEAD_STYLES)], marker="o", ms=3,
                                color=method_color(m, methods), label=f"{method_label(m)}, {head_label(train, h)}")
            if column == "max_N":
                ax.axhline(MAX_FORCE_LIMIT_N, color="k", ls="-.", lw=1)
            ax.set_title(f"train {train} m: {label}", fontsize=9)
            ax.set_xlabel("speed (km/h)")
            ax.grid(alpha=0.3)
        row[-1].legend(fontsize=6, loc="best")
    if point:
        fig.suptitle(title, fontsize=10)
    name = save(fig, out_dir, "trains_vs_speed.png")
    return FigureOutcome(title, f"Each pantograph's statistics over the same chainage window (means over "
                                f"realisations; {filter_band(run)} filtered force; defect set {defect_set!r}). Solid: the "
                                f"leading pantograph, dashed and dotted: the trailing ones. Dash-dot: the "
                                f"{MAX_FORCE_LIMIT_N:g} N limit.", file=name)


def train_force(run: RunOutput, out_dir: Path, defect_set: str, point: str = "") -> list[FigureOutcome]:
    """Per train of several pantographs, at the highest speed: the filtered force along the
    track of every pantograph together (realisation 0, one panel per method); ``point`` as
    `trains_vs_speed`."""
    title = "Contact force of the train's pantographs along the track"
    multi = several(run)
    if not multi:
        return []
    if run.timeseries_dir is None:
        return [skipped(title, run.problems.get("timeseries", "no time series"))]
    ok = run.ok[(run.ok["defect_set"] == defect_set) & (run.ok["realisation"] == run.ok["realisation"].min())]
    everyone = replace(run, pantograph=None)
    window = analysis_window_m(run)
    out = []
    for i, train in enumerate(multi):
        at = ok[ok["pantograph_positions_m"] == train]
        if at.empty:
            out.append(skipped(f"{title}: train {train} m", "no ok case"))
            continue
        v = float(at["speed_kmh"].max())
        at = at[(at["speed_kmh"] == v) & (at["pantograph"] == 0)]
        methods = [m for m in run.methods() if m in set(at["method"])]
        ts = everyone.read_force(list(at["case_id"]))
        fig, axes = plt.subplots(len(methods), 1, figsize=(10, 2.6 * len(methods)), constrained_layout=True,
                                 squeeze=False, sharex=True)
        for ax, m in zip(axes[:, 0], methods):
            cid = at.loc[at["method"] == m, "case_id"].iloc[0]
            c = ts[ts["case_id"] == cid]
            for h in sorted(c["pantograph"].unique()):
                ch = c[c["pantograph"] == h].sort_values("x_m")
                ax.plot(ch["x_m"], ch["force_filtered_N"], _HEAD_STYLES[h % len(_HEAD_STYLES)], lw=0.8,
                        label=head_label(train, int(h)))
            if window is not None:  # the statistics' stretch: shaded, its ends dashed
                ax.axvspan(*window, color="0.85", alpha=0.35, lw=0, zorder=0,
                           label=f"analysis window {window[0]:g}-{window[1]:g} m")
                for x in window:
                    ax.axvline(x, color="k", ls="--", lw=0.8, zorder=1)
            ax.set_title(f"{method_label(m)}, train {train} m, {speed_label(v)} km/h" + (f", {point}" if point else ""),
                         fontsize=9)
            ax.set_ylabel(f"force, {filter_band(run)} (N)")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7, loc="upper right")
        axes[-1, 0].set_xlabel("chainage x of each pantograph (m)")
        name = save(fig, out_dir, f"train_force_{i}.png")
        where = (f" Shaded between the dashed lines: the analysis window {window[0]:g}-{window[1]:g} m, the "
                 "stretch every pantograph's statistics are taken over." if window is not None else
                 " The run's metadata give no analysis window (settings.analysis.window_m), so none is marked.")
        out.append(FigureOutcome(f"{title}: train {train} m" + (f", {point}" if point else ""),
                                 "Each pantograph's filtered force at its own chainage; "
                                 f"realisation {int(ok['realisation'].min())}, defect set {defect_set!r}.{where}",
                                 file=name))
    return out


def trailing_summary(run: RunOutput, study_columns: tuple[str, ...] = ()):
    """Speed rows of trailing_vs_leading (mean over realisations): the table of report.html
    (with the ``study_columns`` it has, a study's point and keys, before ``speed_kmh``)."""
    c = run.comparison
    if "comparison" not in c.columns:
        return None
    rows = c[(c["comparison"] == TRAILING_VS_LEADING) & (c["level"] == "speed")]
    if rows.empty:
        return None
    extra = [k for k in study_columns if k in rows.columns]
    return rows[["pantograph_positions_m", "pantograph", "defect_set", "method", "quantity", *extra, "speed_kmh", "n",
                 "value", "ci95_low", "ci95_high"]].sort_values(
        ["pantograph_positions_m", "pantograph", "defect_set", "method", "quantity", *extra[:1], "speed_kmh"]) \
        .reset_index(drop=True)
