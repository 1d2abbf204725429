"""Monte Carlo convergence of the paired method differences: the running mean of Δσ and its
Student-t 95 % interval against the number of realisations, per comparison and speed. It is
how a user decides whether a study ran enough realisations (the interval must be narrow
against the effect, and the mean settled)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.ticker import MaxNLocator

from sweep.report.common import FigureOutcome, panel_grid, save, skipped
from sweep.report.loading import RunOutput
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


def delta_convergence(run: RunOutput, out_dir: Path) -> FigureOutcome | None:
    """The figure of a Monte Carlo run (at least `MIN_REALISATIONS` realisations of some
    paired comparison at some speed); None for any other run (nothing to converge)."""
    title = "Monte Carlo convergence of the paired Δσ"
    c = run.comparison
    pairs = c[(c["level"] == "pair") & (c["quantity"] == QUANTITY)]
    if pairs.empty or int(pairs.groupby(["comparison", "speed_kmh"]).size().max()) < MIN_REALISATIONS:
        return None
    names = [name for name, _, _ in COMPARISONS if name in set(pairs["comparison"])]
    if not names:
        return skipped(title, "no known method comparison among the paired differences")
    labels = {name: f"{a} vs {b}" for name, a, b in COMPARISONS}
    fig, axes = panel_grid(len(names), width_in=6.0, height_in=4.0)
    for ax, name in zip(axes, names):
        p = pairs[pairs["comparison"] == name]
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
        ax.set_title(labels.get(name, name))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
    caption = ("Running mean of the paired Δσ = 100 (σa − σb)/σb over the first n realisations (in realisation "
               "order), per speed; band: its Student-t 95 % interval. A study has run enough realisations when the "
               "mean has settled and the band is narrow against the effect.")
    return FigureOutcome(title, caption, file=save(fig, out_dir, "delta_convergence.png"))
