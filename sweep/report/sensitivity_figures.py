"""Figures of the global sensitivity analysis (`sweep.stats.sensitivity`) and
`write_sensitivity`, which `pantosweep sensitivity` and `pantosweep report` both call:
``sensitivity.parquet`` (with provenance) and, per quantity, ``sensitivity_<quantity>``
(the indices with their intervals) and ``scatter_<quantity>`` (the quantity against each
sampled parameter)."""

from __future__ import annotations

import textwrap
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from sweep.errors import InputError
from sweep.stats.variance_share import MEASURES as VARIANCE_MEASURES
from sweep.io.parquet import provenance, read_provenance, write_parquet_atomic
from sweep.report.common import FigureOutcome, method_color, panel_grid, save, skipped
from sweep.stats.sensitivity import (CORRELATION_MEASURES, DEFAULT_QUANTITIES, DEFAULT_RESAMPLES, PCE_MIN_Q2,
                                     PRIMARY_MEASURES, RESULT_COLUMNS, SensitivityResult, analysis_method,
                                     check_quantities, grid_keys, group_label, load_study_run, per_sample,
                                     sampled_design, sensitivity_analysis, top_parameters)

SENSITIVITY_TABLE = "sensitivity.parquet"
# The figure files (any figure format), for a report to remove those of an earlier one
SENSITIVITY_FILES_GLOBS = ("sensitivity_*.png", "scatter_*.png")
MAX_PANELS = 12  # panels of one index figure (groups beyond are left out, the caption says so)
_MEASURE_LABELS = {"S1": "S1 (first order)", "ST": "ST (total)", "mu_star": "μ* (mean |EE|)",
                   "sigma": "σ of EE", "spearman": "Spearman ρ", "src": "SRC"}


@dataclass
class SensitivityOutput:
    """What `write_sensitivity` wrote: the analysis, the table's path and the figures."""

    result: SensitivityResult
    table_path: Path
    design: dict[str, Any]
    quantities: list[str]
    figures: list[FigureOutcome] = field(default_factory=list)


def _version(package: str) -> str | None:
    from importlib import metadata

    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:  # pragma: no cover
        return None


def existing_analysis(out_dir: str | Path) -> str | None:
    """What the sensitivity analysis in ``out_dir`` analysed, in words (None: none there)."""
    path = Path(out_dir) / SENSITIVITY_TABLE
    if not path.exists():
        return None
    try:
        meta = read_provenance(path) or {}
    except Exception:  # noqa: BLE001 - unreadable: still a file the user may want
        return f"{path} (unreadable)"
    return (f"{path} (an analysis of {', '.join(meta.get('quantities') or ['?'])}, method {meta.get('method', '?')}, "
            f"{meta.get('n_resamples', '?')} resamples, seed {meta.get('seed', '?')})")


def _remove_previous(out_dir: Path) -> None:
    """The files of the analysis in ``out_dir`` (its table and its quantities' figures), before
    another replaces it: no figure of an older analysis is left beside the new one."""
    path = out_dir / SENSITIVITY_TABLE
    try:
        quantities = (read_provenance(path) or {}).get("quantities") or []
    except Exception:  # noqa: BLE001
        quantities = []
    for q in quantities:
        for stem in ("sensitivity", "scatter"):
            for f in out_dir.glob(f"{stem}_{q}.*"):
                f.unlink(missing_ok=True)
    path.unlink(missing_ok=True)


def write_sensitivity(run_dir: str | Path, fig_dir: str | Path | None = None,
                      quantities: Iterable[str] = DEFAULT_QUANTITIES, seed: int = 0,
                      n_resamples: int = DEFAULT_RESAMPLES, conf_level: float = 0.95,
                      option: str = "quantity", method: str | None = None,
                      overwrite: bool = False) -> SensitivityOutput:
    """Analyse ``run_dir`` (`sweep.stats.sensitivity.sensitivity_analysis`) by ``method``
    (None: the design's default), write ``sensitivity.parquet`` atomically with its
    provenance (the study, the method, the settings and the notes) and the figures into
    ``fig_dir`` (default ``run_dir``) in the current `sweep.report.common.figure_format`.
    An analysis already there is replaced only with ``overwrite`` (its files removed
    first), else `InputError` saying what it holds; so is any error of the analysis (a
    bad quantity named as ``option``, e.g. ``--quantity``)."""
    run_dir = Path(run_dir)
    out = Path(fig_dir) if fig_dir is not None else run_dir
    cases, study, path = load_study_run(run_dir)
    qs = check_quantities(cases, study, quantities, str(path), option)
    analysis_method(sampled_design(study)["design"], method)  # a bad method first: nothing is computed
    held = existing_analysis(out)
    if held is not None and not overwrite:
        raise InputError(f"{held} is there already: add --overwrite to replace it (its figures too), or keep it "
                         "and analyse into another directory")
    result = sensitivity_analysis(cases, study, qs, seed=seed, n_resamples=n_resamples, conf_level=conf_level,
                                  source=str(path), method=method)
    extra = {"openturns": _version("openturns"), "pce_min_q2": PCE_MIN_Q2} if result.method == "pce" else {}
    meta = provenance(command="sensitivity", source=str(path), quantities=qs, method=result.method, seed=int(seed),
                      n_resamples=int(n_resamples), conf_level=float(conf_level), salib=_version("SALib"), **extra,
                      study=study, notes=result.notes)
    out.mkdir(parents=True, exist_ok=True)
    if held is not None:
        _remove_previous(out)
    table_path = write_parquet_atomic(result.table, out / SENSITIVITY_TABLE, meta)
    figures = []
    for q in qs:
        figures += [index_figure(result.table, q, out, result.method), scatter_figure(cases, study, q, out)]
    return SensitivityOutput(result, table_path, sampled_design(study), qs, figures)


def _groups(table: pd.DataFrame) -> tuple[list[dict[str, Any]], list[str]]:
    """The distinct groups of ``table`` (dicts of the group and grid columns) and the
    columns that tell them apart (speed and method always)."""
    cols = [c for c in table.columns if c != "quantity" and c not in RESULT_COLUMNS]
    keys = table[cols].drop_duplicates().to_dict("records")
    shown = [c for c in cols if c in ("speed_kmh", "method") or table[c].nunique(dropna=False) > 1]
    return keys, shown


def _select(table: pd.DataFrame, key: dict[str, Any]) -> pd.DataFrame:
    m = np.ones(len(table), dtype=bool)
    for c, v in key.items():
        col = table[c]
        m &= (col.isna().to_numpy() if pd.isna(v) else (col == v).to_numpy())
    return table[m]


def _panel_measures(method: str, g: pd.DataFrame) -> tuple[str, ...]:
    """The method's own measures where the group has them, else the correlation measures."""
    own = PRIMARY_MEASURES.get(method)
    return own if own and g["measure"].isin(own).any() else CORRELATION_MEASURES


def index_figure(table: pd.DataFrame, quantity: str, out_dir: Path, method: str | None = None) -> FigureOutcome:
    """The indices of ``quantity`` as horizontal grouped bars per parameter with their
    interval as error bars, one panel per speed and method (and other group column that
    varies): the analysis ``method``'s own measures (S1 and ST, μ* and σ; None: the
    design's default method), else (the correlation method, or a group where a sample
    failed or the PCE's Q² was too low) Spearman ρ and SRC."""
    title = f"Sensitivity of {quantity}"
    t = table[table["quantity"] == quantity].drop(columns="quantity")
    if t.empty:
        return skipped(title, f"no group of {quantity} could be analysed (see the notes)")
    design = str(t["design"].iloc[0])
    method = method or analysis_method(design)
    keys, shown = _groups(t)
    drawn = keys[:MAX_PANELS]
    names = list(dict.fromkeys(t.loc[~t["measure"].isin(VARIANCE_MEASURES), "parameter"]))  # not the shares
    fig, axes = panel_grid(len(drawn), width_in=4.8, height_in=max(2.6, 0.9 * len(names) + 1.2))
    used: set[tuple[str, ...]] = set()
    for ax, key in zip(axes, drawn):
        g = _select(t, key)
        measures = _panel_measures(method, g)
        used.add(measures)
        height = 0.8 / len(measures)
        for k, m in enumerate(measures):
            r = g[g["measure"] == m].set_index("parameter").reindex(names)
            v = r["value"].to_numpy(float)
            # an interval need not hold its estimate (a percentile bootstrap, SALib's on few
            # samples): the bar's error bar then reaches the interval's far end only
            err = np.clip(np.vstack([v - r["ci_low"].to_numpy(float), r["ci_high"].to_numpy(float) - v]), 0, None)
            pos = np.arange(len(names)) + (k - (len(measures) - 1) / 2) * height
            color = f"C{k}" if measures != CORRELATION_MEASURES or method not in PRIMARY_MEASURES else f"C{k + 2}"
            ax.barh(pos, np.nan_to_num(v), height, xerr=None if np.isnan(err).all() else np.nan_to_num(err),
                    capsize=2, color=color, label=_MEASURE_LABELS.get(m, m))
        ax.axvline(0, color="k", lw=0.7)
        ax.set_yticks(range(len(names)), names, fontsize=7)
        ax.invert_yaxis()
        ax.set_title(textwrap.fill(group_label(key, shown), 48), fontsize=9)
        ax.grid(alpha=0.3, axis="x")
        ax.legend(fontsize=7)
    fig.suptitle(title)
    what = {("S1", "ST"): "S1 and ST with SALib's bootstrap interval" if method == "saltelli" else
            "S1 and ST of a polynomial chaos expansion (PCE) with their percentile bootstrap interval",
            ("mu_star", "sigma"): "μ* with SALib's bootstrap interval and σ of the elementary effects (no interval)",
            CORRELATION_MEASURES: "Spearman ρ (Fisher-z interval) and the SRC (percentile bootstrap interval)"}
    parts = [what[m] for m in sorted(used, key=lambda m: m == CORRELATION_MEASURES)]
    caption = (f"{design} design{'' if method == design else f', {method}'}; bars: {'; or '.join(parts)} of "
               f"{quantity} (per sample the mean over its ok realisations) for each sampled parameter.")
    if method == "pce" and ("S1", "ST") in used:
        caption += f" The PCE's leave-one-out Q² is in sensitivity.parquet (column q2, at least {PCE_MIN_Q2:g})."
    if method in PRIMARY_MEASURES and CORRELATION_MEASURES in used:
        caption += (" Panels with Spearman ρ and SRC: the PCE's Q² was below "
                    f"{PCE_MIN_Q2:g} there (or too few samples)." if method == "pce" else
                    " Panels with Spearman ρ and SRC: a sample failed there, the design's own indices need all.")
    if len(keys) > MAX_PANELS:
        caption += f" The first {MAX_PANELS} of {len(keys)} groups are shown; sensitivity.parquet has all."
    return FigureOutcome(title, caption, file=save(fig, out_dir, f"sensitivity_{quantity}.png"))


def scatter_figure(cases: pd.DataFrame, study: dict[str, Any], quantity: str, out_dir: Path) -> FigureOutcome:
    """``quantity`` (per sample the mean over its ok realisations) against each sampled
    parameter, one panel per parameter, coloured by speed (marker by method)."""
    title = f"{quantity} against the sampled parameters"
    ps = per_sample(cases, study, quantity)
    ps = ps[ps["y"].notna()]
    if ps.empty:
        return skipped(title, f"no sample has an ok case with a finite {quantity}")
    names = list(sampled_design(study)["names"])
    speeds = sorted(ps["speed_kmh"].unique())
    methods = list(dict.fromkeys(ps["method"]))
    markers = "o^sDvP*X"
    cmap = plt.get_cmap("viridis")  # more speeds than the 10 cycle colours: a sequential map, no yellow end
    colors = {s: (f"C{k}" if len(speeds) <= 10 else cmap(0.9 * k / (len(speeds) - 1))) for k, s in enumerate(speeds)}
    size = float(np.clip(2000.0 / max(len(ps), 1), 2.0, 16.0))
    fig, axes = panel_grid(len(names))
    for ax, p in zip(axes, names):
        for s in speeds:
            for mi, m in enumerate(methods):
                g = ps[(ps["speed_kmh"] == s) & (ps["method"] == m)]
                if g.empty:
                    continue
                label = f"{s:g} km/h" + (f", {m}" if len(methods) > 1 else "")
                ax.scatter(g[p], g["y"], s=size, alpha=0.6, color=colors[s] if len(speeds) > 1
                           else method_color(m, methods), marker=markers[mi % len(markers)], lw=0,
                           label=label, rasterized=True)
        ax.set_xlabel(p, fontsize=8)
        ax.set_ylabel(quantity)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, markerscale=max(1.0, 16.0 / size) ** 0.5)
    fig.suptitle(title)
    others = [c for c in ("defect_set", "pantograph_positions_m", "pantograph", *grid_keys(study))
              if ps[c].nunique(dropna=False) > 1]
    caption = (f"One point per sample and group: the mean of {quantity} over the sample's ok realisations; "
               "colour: speed" + (", marker: method" if len(methods) > 1 else "") + ".")
    if others:
        caption += f" The groups of {', '.join(others)} are drawn on top of each other."
    return FigureOutcome(title, caption, file=save(fig, out_dir, f"scatter_{quantity}.png"))


def summary_rows(output: SensitivityOutput, k: int = 3) -> pd.DataFrame:
    """The report's small table: per quantity and group the ``k`` top parameters
    (`sweep.stats.sensitivity.top_parameters`)."""
    top = top_parameters(output.result.table, k)
    if top.empty:
        return top
    keep = ["quantity", *[c for c in top.columns if c not in ("quantity", *RESULT_COLUMNS, "rank")
                          and (c in ("speed_kmh", "method") or top[c].nunique(dropna=False) > 1)],
            "rank", "parameter", "measure", "value", "ci_low", "ci_high", "n_samples"]
    if top["q2"].notna().any():
        keep.append("q2")
    return top[keep]
