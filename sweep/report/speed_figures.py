"""Statistics against speed per method (paper Figs 15, 16, 19-21) and the method comparison
(the run's paired differences, `sweep.run.comparison`)."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from sweep.report.common import (MAX_FORCE_LIMIT_N, FigureOutcome, dodge_offsets, method_color, method_label,
                                 panel_grid, save, shared_y, single_speed_axis, skipped)
from sweep.report.loading import RunOutput
from sweep.report.points import StudyView, at_point, study_view
from sweep.report.selection import over_realisations
from sweep.run.comparison import COMPARISONS

# (column, title, y label, file) of the per-method figures against speed
_STAT_FIGURES = {
    "std_N": ("Contact-force standard deviation against speed", "σ of the contact force (N)", "std_vs_speed.png"),
    "mean_N": ("Mean contact force against speed", "mean contact force (N)", "mean_vs_speed.png"),
    "max_N": ("Maximum contact force against speed", "maximum contact force (N)", "max_vs_speed.png"),
}
# (quantity of comparison.parquet, y label, panel title) of the comparison figure
_COMPARISON_PANELS = (("delta_std_pct", "Δσ (%)", "(a) standard deviation"),
                      ("delta_max_pct", "Δ max (%)", "(b) maximum"))
# columns of the per-speed comparison table in report.html
SUMMARY_COMPARISON_COLUMNS = ("comparison", "quantity", "speed_kmh", "n", "value", "ci95_low", "ci95_high",
                              "q2_5", "q97_5")


def _realisation_text(agg: pd.DataFrame, per: str = "per method and speed") -> str:
    n_max = int(agg["n"].max())
    if n_max <= 1:
        return f"One realisation {per}."
    return (f"Markers: mean over realisations (up to {n_max} {per}); "
            "error bars ±1 standard deviation; band: min-max over realisations.")


def _stat_panel(ax, run: RunOutput, column: str, agg: pd.DataFrame, methods: list[str]) -> tuple[int, str]:
    """Draw ``agg`` (`over_realisations` of ``column``) against speed per method into ``ax``;
    returns the number of methods drawn and the caption's note on the reference lines."""
    shown = [m for m in methods if (agg["method"] == m).any()]
    offsets, spacing = dodge_offsets(len(shown), agg["speed_kmh"])  # side by side, readable at one speed
    for method, dx in zip(shown, offsets):
        a = agg[agg["method"] == method]
        color = method_color(method, methods)
        x = a["speed_kmh"].to_numpy(float) + dx
        ax.errorbar(x, a["mean"], yerr=a["sd"].fillna(0.0), marker="o", ms=4, capsize=3,
                    color=color, label=method_label(method))
        if (a["n"] > 1).any():
            ax.fill_between(x, a["min"], a["max"], color=color, alpha=0.15, lw=0)
    single_speed_axis(ax, agg["speed_kmh"], spacing)
    extra = ""
    if column == "mean_N" and "target_mean_N" in run.ok.columns:
        tgt = run.ok.groupby("speed_kmh")["target_mean_N"].mean().dropna()
        if len(tgt):
            ax.plot(tgt.index, tgt.to_numpy(), "k--", lw=1, marker="_" if len(tgt) == 1 else None, ms=30,
                    label="target mean (EN 50367)")
            extra = " Dashed: the target mean force the pantograph was tuned to."
    if column == "max_N":
        ax.axhline(MAX_FORCE_LIMIT_N, color="k", ls="-.", lw=1, label=f"limit {MAX_FORCE_LIMIT_N:g} N")
        extra = f" Dash-dot: the {MAX_FORCE_LIMIT_N:g} N maximum contact force limit."
    ax.set_xlabel("speed (km/h)")
    ax.grid(alpha=0.3)
    return len(shown), extra


_DODGE = " The methods are drawn side by side, a little off their speed, so that none hides another."


def stat_vs_speed(run: RunOutput, out_dir: Path, column: str) -> FigureOutcome:
    """``column`` (std_N, mean_N or max_N) against speed per method (a study: a panel per
    point, `sweep.report.points`)."""
    title, ylabel, name = _STAT_FIGURES[column]
    agg = over_realisations(run.ok, column)
    if agg.empty:
        return skipped(title, "no case finished ok")
    methods = run.methods()
    study = study_view(run)
    if study is not None:
        return _stat_vs_speed_per_point(run, out_dir, column, study, methods)
    fig, ax = plt.subplots(figsize=(7.5, 4.5), constrained_layout=True)
    n_shown, extra = _stat_panel(ax, run, column, agg, methods)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=8)
    return FigureOutcome(title, _realisation_text(agg) + extra + (_DODGE if n_shown > 1 else ""),
                         file=save(fig, out_dir, name))


def _stat_vs_speed_per_point(run: RunOutput, out_dir: Path, column: str, study: StudyView,
                             methods: list[str]) -> FigureOutcome:
    title, ylabel, name = _STAT_FIGURES[column]
    title = f"{title}, {study.title_note()}"
    points = study.shown()
    fig, axes = panel_grid(len(points), width_in=5.0, height_in=3.6)
    aggs, extra, n_shown = [], "", 0
    for ax, p in zip(axes, points):
        sub = at_point(run, p)
        agg = over_realisations(sub.ok, column)
        ax.set_title(study.panel_title(p, 48), fontsize=8)
        if agg.empty:
            ax.text(0.5, 0.5, "no case finished ok", ha="center", va="center", transform=ax.transAxes)
            continue
        aggs.append(agg)
        k, extra = _stat_panel(ax, sub, column, agg, methods)
        n_shown = max(n_shown, k)
        ax.set_ylabel(ylabel)
    shared_y(axes)
    axes[0].legend(fontsize=7)
    fig.suptitle(title)
    caption = (_realisation_text(pd.concat(aggs), f"per method, speed and {study.noun}") + extra
               + (_DODGE if n_shown > 1 else "") + " " + study.caption())
    return FigureOutcome(title, caption, file=save(fig, out_dir, name))


def comparison_summary(run: RunOutput) -> pd.DataFrame:
    """The speed rows of the run's comparison: per comparison, quantity and speed, the mean
    paired difference over the realisations with its 95 % interval and quantiles (a study:
    per point too, its columns after ``quantity``)."""
    c = run.comparison
    c = c[c["level"] == "speed"]
    order = {name: k for k, (name, _, _) in enumerate(COMPARISONS)}
    c = c.assign(_rank=c["comparison"].map(order).fillna(len(order)))
    study = study_view(run)
    extra = [k for k in study.columns if k in c.columns] if study is not None else []
    by = ["_rank", "quantity", *(["point"] if "point" in extra else []), "speed_kmh"]
    columns = list(SUMMARY_COMPARISON_COLUMNS)
    return c.sort_values(by, kind="stable")[columns[:2] + extra + columns[2:]].reset_index(drop=True)


def _comparison_panels(axes, table: pd.DataFrame, names: list[str], speeds: np.ndarray) -> None:
    """The bars of `method_comparison` into ``axes`` (one per `_COMPARISON_PANELS`)."""
    labels = {name: f"{a} vs {b}" for name, a, b in COMPARISONS}
    width = 0.8 / len(names)
    for ax, (quantity, ylabel, panel) in zip(axes, _COMPARISON_PANELS):
        for k, name in enumerate(names):
            t = table[(table["comparison"] == name) & (table["quantity"] == quantity)]
            pos = np.searchsorted(speeds, t["speed_kmh"].to_numpy())
            v = t["value"].to_numpy(float)
            err = np.vstack([v - t["ci95_low"].to_numpy(float), t["ci95_high"].to_numpy(float) - v])
            ax.bar(pos + (k - (len(names) - 1) / 2) * width, v, width,
                   yerr=None if np.isnan(err).all() else np.nan_to_num(err), capsize=3,
                   color=f"C{k + 4}", label=labels.get(name, name))
        ax.axhline(0, color="k", lw=0.7)
        ax.set_xticks(range(len(speeds)), [f"{s:g}" for s in speeds])
        ax.set_xlabel("speed (km/h)")
        ax.set_ylabel(ylabel)
        ax.set_title(panel)
        ax.grid(axis="y", alpha=0.3)
        ax.legend(fontsize=8)


def method_comparison(run: RunOutput, out_dir: Path, table: pd.DataFrame) -> FigureOutcome:
    """Grouped bars per speed: (a) Δσ %, (b) Δmax % of each method comparison, from the
    per-speed rows of `comparison_summary` (a study: a row of panels per point)."""
    title = "Method comparison"
    wanted = {q for q, _, _ in _COMPARISON_PANELS}
    table = table[table["quantity"].isin(wanted)]
    known = [name for name, _, _ in COMPARISONS]
    names = [n for n in known if n in set(table["comparison"])] + \
        sorted(set(table["comparison"]) - set(known))
    if not names:
        have = ", ".join(run.methods()) or "none"
        pairs = ", ".join(f"{a} vs {b}" for _, a, b in COMPARISONS)
        return skipped(title, f"no method pair ({pairs}) has ok cases at a common speed and realisation "
                              f"(methods with ok cases: {have})")
    labels = {name: f"{a} vs {b}" for name, a, b in COMPARISONS}
    speeds = np.sort(table["speed_kmh"].unique())
    study = study_view(run)
    if study is None or "point" not in table.columns:
        fig, axes = plt.subplots(1, len(_COMPARISON_PANELS), figsize=(12, 4.3), constrained_layout=True)
        _comparison_panels(axes, table, names, speeds)
    else:
        title = f"{title}, {study.title_note()}"
        points = study.shown()
        fig, grid = plt.subplots(len(points), len(_COMPARISON_PANELS), figsize=(12, 3.4 * len(points)),
                                 constrained_layout=True, squeeze=False)
        for row, p in zip(grid, points):
            _comparison_panels(row, table[table["point"] == p], names, speeds)
            for ax in row:
                ax.set_title(f"{ax.get_title()}: {study.panel_title(p, 70)}", fontsize=8)
        for col in grid.T:
            shared_y(col)
        fig.suptitle(title)
    source = ("comparison.parquet" if "comparison.parquet" not in run.problems
              else "computed from cases.parquet, comparison.parquet being unusable")
    caption = ("100 (a - b) / b of the σ and of the maximum of the filtered contact force, a and b at the same "
               f"speed and realisation (a vs b), as in the table below ({source}). Bars: mean over the "
               "realisations; error bars: Student-t 95 % interval of that mean (none with one realisation).")
    missing = [labels[n] for n in known if n not in names]
    if missing:
        caption += f" Not shown (no pairable ok cases): {', '.join(missing)}."
    if study is not None:
        caption += " " + study.caption()
    return FigureOutcome(title, caption, file=save(fig, out_dir, "method_comparison.png"))
