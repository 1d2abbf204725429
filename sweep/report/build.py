"""`build_report`: all figures and tables of a run directory, then ``report.html``."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from sweep.io.atomic import write_text_atomic
from sweep.report.common import FigureOutcome
from sweep.report.convergence_figure import delta_convergence
from sweep.report.defect_figures import (DEFECT_FILES_GLOB, base_set, defect_force, defect_summary, defects_vs_speed,
                                         restricted)
from sweep.report.force_figures import boxplots, filter_note, force_along_track
from sweep.report.html import render_html
from sweep.report.loading import RunOutput, load_run
from sweep.report.psd_figure import psd_figure
from sweep.report.speed_figures import comparison_summary, method_comparison, stat_vs_speed
from sweep.report.train_figures import (TRAIN_FILES_GLOB, leading, several, train_force, trains,
                                        trailing_summary, trains_vs_speed)

# Files a report writes (removed first, so none is left over from an earlier report)
REPORT_FILES = ("boxplots.png", "std_vs_speed.png", "mean_vs_speed.png", "max_vs_speed.png", "psd.png",
                "method_comparison.png", "delta_convergence.png", "report.html")
ALONG_TRACK_GLOB = "force_along_track_*kmh.png"
# Columns of the per-method, per-speed summary table (averaged over realisations)
SUMMARY_COLUMNS = ("mean_N", "std_N", "stat_max_N", "stat_min_N", "max_N", "min_N",
                   "contact_loss_pct", "max_uplift_mm")


@dataclass
class Report:
    html_path: Path
    figures: list[FigureOutcome]

    @property
    def written(self) -> list[FigureOutcome]:
        return [f for f in self.figures if f.file is not None]

    @property
    def skipped(self) -> list[FigureOutcome]:
        return [f for f in self.figures if f.file is None]


def summary_table(run: RunOutput) -> pd.DataFrame | str:
    """Mean over realisations of the statistics per method and speed, with n_ok."""
    if run.ok.empty:
        return "No case finished ok."
    cols = [c for c in SUMMARY_COLUMNS if c in run.ok.columns]
    g = run.ok.groupby(["method", "speed_kmh"])
    t = g[cols].mean().join(g.size().rename("n_ok")).reset_index()
    t["method"] = pd.Categorical(t["method"], categories=run.methods(), ordered=True)
    t = t.sort_values(["method", "speed_kmh"]).astype({"method": str})
    return t[["method", "speed_kmh", "n_ok", *cols]]


def build_report(run_dir: str | Path, out_dir: str | Path | None = None) -> Report:
    """Write the figures and ``report.html`` of ``run_dir`` into ``out_dir``
    (default ``run_dir/report``). `InputError` if ``run_dir`` is not a run output."""
    full = load_run(run_dir)
    out = Path(out_dir) if out_dir is not None else full.run_dir / "report"
    out.mkdir(parents=True, exist_ok=True)
    for old in [*(out / n for n in REPORT_FILES), *out.glob(ALONG_TRACK_GLOB), *out.glob(DEFECT_FILES_GLOB),
                *out.glob(TRAIN_FILES_GLOB)]:
        old.unlink(missing_ok=True)
    lead = leading(full)  # the method and defect figures: the leading pantograph of the first train
    base = base_set(full)
    run = restricted(lead, base)  # the method figures: one defect set ("none" when swept)
    comp = comparison_summary(run)
    figures = [*force_along_track(run, out), boxplots(run, out),
               *(stat_vs_speed(run, out, c) for c in ("std_N", "mean_N", "max_N")),
               psd_figure(run, out), method_comparison(run, out, comp)]
    mc = delta_convergence(run, out)  # Monte Carlo runs only
    if mc is not None:
        figures.append(mc)
    if len(set(full.cases["defect_set"])) > 1:
        for f in figures:
            f.caption = f"{f.caption} Defect set: {base!r}.".strip()
    dv = defects_vs_speed(lead, out)
    if dv is not None:
        figures += [dv, *defect_force(lead, out)]
    if len(trains(full)) > 1 or several(full):
        train = trains(full)[0]
        for f in figures:
            f.caption = f"{f.caption} Train {train} m, its leading pantograph.".strip()
    tv = trains_vs_speed(full, out, base)
    if tv is not None:
        figures += [tv, *train_force(full, out, base)]
    note = filter_note(run)
    for f in figures:  # every figure but the PSD (of the unfiltered force) shows filtered statistics
        if f.file is not None and f.file != "psd.png" and note:
            f.caption = f"{f.caption} {note}".strip()
    source = ("comparison.parquet" if "comparison.parquet" not in run.problems
              else "computed from cases.parquet")
    tables: list[tuple[str, pd.DataFrame | str]] = [
        ("Statistics per method and speed (mean over realisations)", summary_table(run)),
        (f"Method comparison ({source}): paired differences a - b per speed, mean over the realisations",
         comp if not comp.empty else "No method pair has ok cases at a common speed and realisation."),
    ]
    tl = trailing_summary(full)
    if tl is not None:
        tables.append(("Trailing pantographs against the leading one: a (trailing) - b (leading), same case, per "
                       "speed, mean over the realisations", tl))
    ds = defect_summary(lead)
    if ds is not None:
        tables.append(("Defect sets against the intact catenary: a (with the set) - b (none), same method, per "
                       "speed, mean over the realisations", ds))
    tables.append(("All cases (cases.parquet)", full.cases))
    path = write_text_atomic(out / "report.html", render_html(full, figures, tables))
    return Report(path, figures)
