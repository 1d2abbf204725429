"""A one-key grid: σ, the maximum and Δσ against the grid's key, one line per speed and
method (the classic chart of, say, the contact-wire tension against speed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from sweep.report.common import MAX_FORCE_LIMIT_N, FigureOutcome, method_label, save, skipped
from sweep.report.loading import RunOutput
from sweep.report.points import at_point, study_view
from sweep.report.selection import over_realisations
from sweep.run.comparison import COMPARISONS

GRID_KEY_FILE = "stats_vs_grid_key.png"
_STYLES = {"ideal": ("-", "o"), "tcud": ("--", "s"), "rigid": (":", "^")}
_OTHER_STYLES = (("-.", "D"), ("-", "v"), ("--", "P"))
# (column, y label) of the panels from the cases table
_CASE_PANELS = (("std_N", "σ of the contact force (N)"), ("max_N", "maximum contact force (N)"))


def _style(method: str, methods: list[str]) -> tuple[str, str]:
    if method in _STYLES:
        return _STYLES[method]
    return _OTHER_STYLES[methods.index(method) % len(_OTHER_STYLES)] if method in methods else _OTHER_STYLES[0]


def _x_positions(values: list) -> tuple[dict, list | None]:
    """Key value -> x: the value itself for numbers, else its position in the grid's order
    (returned as the tick labels)."""
    numeric = all(isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))
                  for v in values)
    if numeric:
        return {v: float(v) for v in values}, None
    return {v: float(k) for k, v in enumerate(values)}, [str(v).lower() if isinstance(v, (bool, np.bool_)) else str(v)
                                                         for v in values]


def key_statistics(run: RunOutput, column: str) -> pd.DataFrame:
    """``column`` per grid point, method and speed over the point's realisations
    (`over_realisations`), with the point and the key's value."""
    study = study_view(run)
    key = study.grid[0]
    parts = []
    for _, row in study.table.iterrows():
        agg = over_realisations(at_point(run, int(row["point"])).ok, column)
        parts.append(agg.assign(point=int(row["point"]), **{key: row[key]}))
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()


def grid_key_figure(run: RunOutput, out_dir: Path, comparison: pd.DataFrame) -> FigureOutcome | None:
    """Panels σ, maximum (means over each point's realisations, ±1 sd) and Δσ (the speed rows
    of ``comparison``, `comparison_summary`, with their 95 % interval) against the key of a
    one-key grid; None for any other run."""
    study = study_view(run)
    if study is None or len(study.grid) != 1:
        return None
    key = study.grid[0]
    title = f"σ, maximum and Δσ against {key}"
    if study.sampled:
        return skipped(title, "the grid is crossed with a sample (each grid value holds many samples: the section "
                              "Sensitivity analyses them per grid point)")
    stats = {c: key_statistics(run, c) for c, _ in _CASE_PANELS}
    if all(s.empty for s in stats.values()):
        return skipped(title, "no case finished ok")
    values = list(dict.fromkeys(study.table[key]))
    x_of, ticks = _x_positions(values)
    methods = run.methods()
    speeds = sorted(run.ok["speed_kmh"].unique())
    cmap = plt.get_cmap("viridis")
    colors = {s: (f"C{k}" if len(speeds) <= 10 else cmap(0.9 * k / (len(speeds) - 1))) for k, s in enumerate(speeds)}
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.8), constrained_layout=True)
    for ax, (column, ylabel) in zip(axes, _CASE_PANELS):
        s = stats[column]
        for speed in speeds:
            for m in methods:
                a = s[(s["speed_kmh"] == speed) & (s["method"] == m)] if len(s) else s
                if a.empty:
                    continue
                a = a.assign(_x=a[key].map(x_of)).sort_values("_x")
                ls, marker = _style(m, methods)
                ax.errorbar(a["_x"], a["mean"], yerr=a["sd"].fillna(0.0), ls=ls, marker=marker, ms=4, capsize=3,
                            color=colors[speed], label=f"{speed:g} km/h, {m}")
        if column == "max_N":
            ax.axhline(MAX_FORCE_LIMIT_N, color="k", ls="-.", lw=1)
        ax.set_ylabel(ylabel)
    ax = axes[2]
    labels = {name: (a, f"{a} vs {b}") for name, a, b in COMPARISONS}
    d = comparison[comparison["quantity"] == "delta_std_pct"] if key in comparison.columns else comparison.iloc[0:0]
    for speed in speeds:
        for name, (a_method, label) in labels.items():
            t = d[(d["speed_kmh"] == speed) & (d["comparison"] == name)]
            if t.empty:
                continue
            t = t.assign(_x=t[key].map(x_of)).sort_values("_x")
            v = t["value"].to_numpy(float)
            err = np.vstack([v - t["ci95_low"].to_numpy(float), t["ci95_high"].to_numpy(float) - v])
            ls, marker = _style(a_method, methods)
            ax.errorbar(t["_x"], v, yerr=None if np.isnan(err).all() else np.nan_to_num(err), ls=ls, marker=marker,
                        ms=4, capsize=3, color=colors[speed], label=f"{speed:g} km/h, {label}")
    ax.axhline(0, color="k", lw=0.7)
    ax.set_ylabel("Δσ = 100 (σa − σb)/σb (%)")
    for ax, panel in zip(axes, ("(a) standard deviation", "(b) maximum", "(c) Δσ of the method pairs")):
        ax.set_title(panel)
        ax.set_xlabel(key)
        ax.grid(alpha=0.3)
        if ticks is not None:
            ax.set_xticks(list(x_of.values()), ticks)
        if ax.has_data():
            ax.legend(fontsize=7, ncol=2 if len(speeds) * len(methods) > 6 else 1)
    fig.suptitle(title)
    n_max = max(int(s["n"].max()) for s in stats.values() if len(s))
    spread = ("one realisation per point, method and speed" if n_max <= 1 else
              f"markers: mean over each grid point's realisations (up to {n_max}), error bars ±1 standard deviation")
    caption = (f"Against the grid's key {key}, one line per speed (colour) and method (line style: "
               f"{', '.join(f'{method_label(m)} {_style(m, methods)[0]}' for m in methods)}): (a) σ and (b) the "
               f"maximum of the filtered contact force, {spread}; dash-dot: the {MAX_FORCE_LIMIT_N:g} N limit; (c) "
               "the paired Δσ of each method pair per grid point (the speed rows of the method comparison table, "
               "a's line style), error bars its Student-t 95 % interval (none with one realisation).")
    return FigureOutcome(title, caption, file=save(fig, out_dir, GRID_KEY_FILE))
