"""Monte Carlo convergence of the paired method differences: the running mean of Δσ and its
Student-t 95 % interval against the number of realisations, per comparison and speed. It is
how a user decides whether a study ran enough realisations (the interval must be narrow
against the effect, and the mean settled)."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.ticker import MaxNLocator

from sweep.report.common import FigureOutcome, panel_grid, save, skipped
from sweep.report.loading import RunOutput
from sweep.report.points import MAX_POINTS, study_view
from sweep.run.comparison import COMPARISONS, mean_ci95

MIN_REALISATIONS = 3
QUANTITY = "delta_std_pct"


def running_interval(values: np.ndarray) -> pd.DataFrame:
    """Running mean of ``values`` (in realisation order) with its Student-t 95 % interval
    after n = 1..N values (NaN interval for n = 1). Columns n, mean, low, high."""
    v = np.asarray(values, dtype=float)
    rows = [mean_ci95(v[:k]) for k in range(1, v.size + 1)]
    return pd.DataFrame({"n": np.arange(1, v.size + 1), "mean": [r[0] for r in rows], "low": [r[1] for r in rows],
                         "high": [r[2] for r in rows]})


def _convergence_panel(ax, p: pd.DataFrame) -> None:
    """The running mean and interval of the pair rows ``p`` (one comparison) per speed."""
    shown = []  # the y range: the intervals from 5 realisations on (those of 2-4 are very wide)
    for k, (v, g) in enumerate(p.groupby("speed_kmh")):
        r = running_interval(g.sort_values("realisation")["value"].to_numpy())
        ax.plot(r["n"], r["mean"], color=f"C{k}", lw=1.2, label=f"{v:g} km/h")
        ax.fill_between(r["n"], r["low"], r["high"], color=f"C{k}", alpha=0.15, lw=0)
        late = r[r["n"] >= min(5, len(r))]
        shown.extend([late["mean"].min(), late["mean"].max(), late["low"].min(), late["high"].max()])
    shown = [y for y in shown if np.isfinite(y)] + [0.0]
    pad = 0.1 * (max(shown) - min(shown) or 1.0)
    ax.set_ylim(min(shown) - pad, max(shown) + pad)
    ax.axhline(0.0, color="k", lw=0.7)
    ax.set_xlabel("realisations")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))  # it counts realisations
    ax.set_ylabel("running mean of Δσ (%)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)


def _monte_carlo(pairs: pd.DataFrame) -> bool:
    """Some comparison at some speed has at least `MIN_REALISATIONS` paired realisations."""
    return not pairs.empty and int(pairs.groupby(["comparison", "speed_kmh"]).size().max()) >= MIN_REALISATIONS


def delta_convergence(run: RunOutput, out_dir: Path) -> FigureOutcome | None:
    """The figure of a Monte Carlo run (at least `MIN_REALISATIONS` realisations of some
    paired comparison at some speed); None for any other run (nothing to converge). A study:
    a row of panels per point with such realisations (`sweep.report.points`), the points
    never pooled."""
    title = "Monte Carlo convergence of the paired Δσ"
    c = run.comparison
    pairs = c[(c["level"] == "pair") & (c["quantity"] == QUANTITY)]
    study = study_view(run) if "point" in pairs.columns else None
    if study is not None:
        return _per_point(run, out_dir, pairs, study, title)
    if not _monte_carlo(pairs):
        return None
    names = [name for name, _, _ in COMPARISONS if name in set(pairs["comparison"])]
    if not names:
        return skipped(title, "no known method comparison among the paired differences")
    labels = {name: f"{a} vs {b}" for name, a, b in COMPARISONS}
    fig, axes = panel_grid(len(names), width_in=6.0, height_in=4.0)
    for ax, name in zip(axes, names):
        _convergence_panel(ax, pairs[pairs["comparison"] == name])
        ax.set_title(labels.get(name, name))
    return FigureOutcome(title, _CAPTION, file=save(fig, out_dir, "delta_convergence.png"))


_CAPTION = ("Running mean of the paired Δσ = 100 (σa − σb)/σb over the first n realisations (in realisation "
            "order), per speed; band: its Student-t 95 % interval. A study has run enough realisations when the "
            "mean has settled and the band is narrow against the effect.")


def _per_point(run: RunOutput, out_dir: Path, pairs: pd.DataFrame, study, title: str) -> FigureOutcome | None:
    monte_carlo = [p for p in study.points if _monte_carlo(pairs[pairs["point"] == p])]
    if not monte_carlo:
        return None
    names = [name for name, _, _ in COMPARISONS if name in set(pairs["comparison"])]
    if not names:
        return skipped(title, "no known method comparison among the paired differences")
    labels = {name: f"{a} vs {b}" for name, a, b in COMPARISONS}
    drawn = monte_carlo[:MAX_POINTS]
    fig, grid = plt.subplots(len(drawn), len(names), figsize=(6.0 * len(names), 3.6 * len(drawn) + 0.6),
                             constrained_layout=True, squeeze=False)
    for row, point in zip(grid, drawn):
        at = pairs[pairs["point"] == point]
        for ax, name in zip(row, names):
            _convergence_panel(ax, at[at["comparison"] == name])
            ax.set_title(f"{labels.get(name, name)}: {study.panel_title(point, 60)}", fontsize=8)
    n = len(monte_carlo)
    title = f"{title}, per {study.noun}" + (f", the first {len(drawn)} of {n}" if n > len(drawn) else "")
    fig.suptitle(title)
    caption = _CAPTION.replace("per speed;", f"per speed and {study.noun} (its realisations only: the points of "
                                             "the study are never pooled);")
    if n > len(drawn):
        caption += (f" The first {len(drawn)} of the {n} {study.noun}s with {MIN_REALISATIONS} or more realisations "
                    "are drawn.")
    if n < len(study.points):
        caption += (f" {len(study.points) - n} of the {len(study.points)} {study.noun}s have fewer than "
                    f"{MIN_REALISATIONS} paired realisations and are not drawn.")
    return FigureOutcome(title, caption, file=save(fig, out_dir, "delta_convergence.png"))
