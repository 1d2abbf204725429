"""Defect sets: statistics against speed next to the intact catenary, and the
force along the track around each set's defects."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import matplotlib.pyplot as plt

from sweep.defects.model import NO_DEFECTS
from sweep.report.common import (MAX_FORCE_LIMIT_N, FigureOutcome, dodge_offsets, method_color, method_label, save,
                                 single_speed_axis, skipped, speed_label)
from sweep.report.force_figures import filter_band
from sweep.report.loading import RunOutput
from sweep.report.selection import over_realisations
from sweep.run.comparison import DEFECT_VS_NONE

DEFECT_FILES_GLOB = "defect*.png"
# (column, panel title) of the statistics against speed
_PANELS = (("max_N", "maximum (N)"), ("min_N", "minimum (N)"), ("std_N", "σ (N)"), ("contact_loss_pct", "contact loss (%)"))
# Half-width of the stretch shown around a set's defects (m)
AROUND_M = 30.0


def defect_sets(run: RunOutput) -> list[str]:
    """The run's defect sets in the sweep's order ("none" first when present)."""
    sets = list(dict.fromkeys(run.cases["defect_set"]))
    return sorted(sets, key=lambda s: s != NO_DEFECTS)


def base_set(run: RunOutput) -> str:
    """The set the method figures show: "none" when the sweep has it, else the first."""
    return defect_sets(run)[0]


def restricted(run: RunOutput, defect_set: str) -> RunOutput:
    """``run`` with the cases and method comparisons of one defect set only."""
    c = run.comparison
    if "defect_set" in c.columns:
        c = c[(c["defect_set"] == defect_set) & (c["comparison"] != DEFECT_VS_NONE)]
    return replace(run, cases=run.cases[run.cases["defect_set"] == defect_set], comparison=c)


def defects_vs_speed(run: RunOutput, out_dir: Path, point: str = "") -> FigureOutcome | None:
    """One row of panels per defect set: max, min, σ and contact loss against speed, each
    method with the set (solid) and on the intact catenary (dashed). None without sets.
    ``point``: the study point ``run`` holds, said in the title (`sweep.report.points`)."""
    title = "Defect sets against the intact catenary" + (f", {point}" if point else "")
    sets = [s for s in defect_sets(run) if s != NO_DEFECTS]
    if not sets:
        return None
    if NO_DEFECTS not in set(run.cases["defect_set"]):
        return skipped(title, 'the sweep has no "none" set to compare with')
    methods = run.methods()
    speeds = run.ok["speed_kmh"]
    # every (set, method) series of a panel a little off its speed, so that none hides another
    offsets, spacing = dodge_offsets(2 * len(methods), speeds)
    fig, axes = plt.subplots(len(sets), len(_PANELS), figsize=(3.6 * len(_PANELS), 2.8 * len(sets)),
                             constrained_layout=True, squeeze=False)
    for row, ds in zip(axes, sets):
        for ax, (column, label) in zip(row, _PANELS):
            for j, (ds_shown, ls) in enumerate(((ds, "-"), (NO_DEFECTS, "--"))):
                agg = over_realisations(run.ok[run.ok["defect_set"] == ds_shown], column)
                for k, m in enumerate(methods):
                    a = agg[agg["method"] == m]
                    if len(a):
                        ax.plot(a["speed_kmh"] + offsets[2 * k + j], a["mean"], ls, marker="o" if j == 0 else "s",
                                ms=3, mfc="none" if j else None, color=method_color(m, methods),
                                label=f"{method_label(m)}{'' if ls == '-' else ' (none)'}")
            if column == "max_N":
                ax.axhline(MAX_FORCE_LIMIT_N, color="k", ls="-.", lw=1)
            single_speed_axis(ax, speeds, spacing)
            ax.set_title(f"{ds}: {label}", fontsize=9)
            ax.set_xlabel("speed (km/h)")
            ax.grid(alpha=0.3)
        row[0].legend(fontsize=7)
    if point:
        fig.suptitle(title, fontsize=10)
    name = save(fig, out_dir, "defects_vs_speed.png")
    return FigureOutcome(title, f"Solid: with the defect set; dashed: the same method on the intact catenary "
                                f"(means over realisations; {filter_band(run)} filtered force over the analysis "
                                f"window). Dash-dot: the {MAX_FORCE_LIMIT_N:g} N limit. Each series is drawn a "
                                f"little off its speed so that none hides another.", file=name)


def _locations_m(run: RunOutput, ds: str) -> list[float]:
    sets = run.meta.get("defect_sets") if isinstance(run.meta, dict) else None
    items = sets.get(ds, []) if isinstance(sets, dict) else []
    return [float(d["at_m"]) for d in items if isinstance(d, dict) and "at_m" in d]


def defect_force(run: RunOutput, out_dir: Path, point: str = "") -> list[FigureOutcome]:
    """Per defect set, at the highest speed: the filtered force around the set's defects,
    with and without them (realisation 0, every method); ``point`` as `defects_vs_speed`."""
    title = "Contact force around the defects"
    sets = [s for s in defect_sets(run) if s != NO_DEFECTS]
    if not sets:
        return []
    if run.timeseries_dir is None:
        return [skipped(title, run.problems.get("timeseries", "no time series"))]
    ok = run.ok[run.ok["realisation"] == run.ok["realisation"].min()]
    if ok.empty:
        return [skipped(title, "no case finished ok")]
    v = float(ok["speed_kmh"].max())
    methods = run.methods()
    out = []
    for ds in sets:
        where = _locations_m(run, ds)
        at = ok[(ok["speed_kmh"] == v) & ok["defect_set"].isin([ds, NO_DEFECTS])]
        t = f"{title} of {ds!r} at {speed_label(v)} km/h" + (f", {point}" if point else "")
        if not where or at.empty:
            out.append(skipped(t, "no defect chainages in the run's metadata" if not where else "no ok case"))
            continue
        lo, hi = min(where) - AROUND_M, max(where) + AROUND_M
        ts = run.read_force(list(at["case_id"]))
        ts = ts[(ts["x_m"] >= lo) & (ts["x_m"] <= hi)]
        fig, ax = plt.subplots(figsize=(10, 3.6), constrained_layout=True)
        for _, case in at.iterrows():
            c = ts[ts["case_id"] == case["case_id"]].sort_values("x_m")
            shown = case["defect_set"] == ds
            ax.plot(c["x_m"], c["force_filtered_N"], "-" if shown else "--", lw=0.9 if shown else 0.7,
                    color=method_color(case["method"], methods),
                    label=f"{method_label(case['method'])}{'' if shown else ' (none)'}")
        for x in where:
            ax.axvline(x, color="k", lw=0.6, alpha=0.5)
        ax.set_xlabel("chainage x (m)")
        ax.set_ylabel(f"contact force, {filter_band(run)} (N)")
        ax.set_title(t)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
        safe = "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in ds)
        name = save(fig, out_dir, f"defect_force_{safe}.png")
        out.append(FigureOutcome(t, f"Filtered force within {AROUND_M:g} m of the set's defects (vertical lines), "
                                    "solid with the set, dashed on the intact catenary; realisation "
                                    f"{int(ok['realisation'].min())}.", file=name))
    return out


def defect_summary(run: RunOutput, study_columns: tuple[str, ...] = ()):
    """Speed rows of defect_vs_none (mean over realisations): the table of report.html
    (with the ``study_columns`` it has, a study's point and keys, before ``speed_kmh``)."""
    c = run.comparison
    if "defect_set" not in c.columns:
        return None
    rows = c[(c["comparison"] == DEFECT_VS_NONE) & (c["level"] == "speed")]
    if rows.empty:
        return None
    extra = [k for k in study_columns if k in rows.columns]
    return rows[["defect_set", "method", "quantity", *extra, "speed_kmh", "n", "value", "ci95_low", "ci95_high"]] \
        .sort_values(["defect_set", "method", "quantity", *extra[:1], "speed_kmh"]).reset_index(drop=True)

