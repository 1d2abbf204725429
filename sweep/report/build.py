"""`build_report`: all figures and tables of a run directory, then ``report.html``."""

from __future__ import annotations

import html
from dataclasses import dataclass, replace
from pathlib import Path

import pandas as pd

from sweep.errors import InputError
from sweep.io.atomic import write_text_atomic
from sweep.report.common import FIGURE_FORMATS, FigureOutcome, figure_format
from sweep.report.convergence_figure import delta_convergence
from sweep.report.defect_figures import (DEFECT_FILES_GLOB, base_set, defect_force, defect_summary, defects_vs_speed,
                                         restricted)
from sweep.report.force_figures import boxplots, filter_note, force_along_track
from sweep.report.html import render_html, sensitivity_html
from sweep.report.loading import RunOutput, load_run
from sweep.report.points import at_point, study_view
from sweep.report.psd_figure import psd_figure
from sweep.report.sensitivity_figures import SENSITIVITY_FILES_GLOBS, scatter_figure, summary_rows, write_sensitivity
from sweep.report.speed_figures import comparison_summary, method_comparison, stat_vs_speed
from sweep.report.study_figures import GRID_KEY_FILE, grid_key_figure
from sweep.report.train_figures import (TRAIN_FILES_GLOB, leading, several, train_force, trains,
                                        trailing_summary, trains_vs_speed)
from sweep.run.summary import html_table
from sweep.run.summary import grid_keys_of, summary_table
from sweep.stats.sensitivity import DEFAULT_QUANTITIES, PCE_MIN_Q2, sampled_design

# Files a report writes, in any of the FIGURE_FORMATS (removed first, so none is left over
# from an earlier report)
REPORT_FILES = ("boxplots.png", "std_vs_speed.png", "mean_vs_speed.png", "max_vs_speed.png", "psd.png",
                "method_comparison.png", "delta_convergence.png", GRID_KEY_FILE, "report.html")
ALONG_TRACK_GLOB = "force_along_track_*kmh.png"
SUMMARY_INTRO = (
    "One row per method and speed (and defect set, train and pantograph where the run has several): the cases "
    "that finished ok and failed; over the ok realisations the mean force F_m, σ (their mean), the largest "
    "maximum and the smallest minimum, the contact loss (mean); Δσ = 100 (σa − σb)/σb against the paired "
    "method (tcud against ideal, rigid against tcud: the speed rows of the method comparison) with its "
    "Student-t 95 % interval where there are at least 2 realisations; and the EN 50367 acceptance of every "
    "case (σ, F_m + 3σ and contact loss against the limits below): pass or fail, with several realisations "
    "the share that passes.")
SAMPLED_INTRO = (" A sampled design's samples are pooled here with the realisations (per grid point, where there is a "
                 "grid): each row spans the samples; the figures are per point and the section Sensitivity has the "
                 "quantities per sample.")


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


def _old_files(out: Path) -> list[Path]:
    """The files an earlier report (in any figure format) left in ``out``."""
    found = [out / "report.html"]
    for fmt in FIGURE_FORMATS:
        found += [(out / n).with_suffix(f".{fmt}") for n in REPORT_FILES if n != "report.html"]
        for glob in (ALONG_TRACK_GLOB, DEFECT_FILES_GLOB, TRAIN_FILES_GLOB, *SENSITIVITY_FILES_GLOBS):
            found += out.glob(str(Path(glob).with_suffix(f".{fmt}")))
    return found


def build_report(run_dir: str | Path, out_dir: str | Path | None = None, fmt: str = "png") -> Report:
    """Write the figures (``fmt``: png, svg or pdf) and ``report.html`` of ``run_dir`` into
    ``out_dir`` (default ``run_dir/report``). `InputError` if ``run_dir`` is not a run output
    or ``fmt`` is not a figure format."""
    if fmt not in FIGURE_FORMATS:
        raise InputError(f"figure format {fmt!r}: expected one of {', '.join(FIGURE_FORMATS)}")
    full = load_run(run_dir)
    out = Path(out_dir) if out_dir is not None else full.run_dir / "report"
    out.mkdir(parents=True, exist_ok=True)
    for old in _old_files(out):
        old.unlink(missing_ok=True)
    with figure_format(fmt):
        return _build(full, out)


def _build(full: RunOutput, out: Path) -> Report:
    study = study_view(full)  # a grid or a sample: the figures are per point, or say which one they show
    if study is not None:
        full = replace(full, comparison=study.with_columns(full.comparison))
    lead = leading(full)  # the method and defect figures: the leading pantograph of the first train
    base = base_set(full)
    run = restricted(lead, base)  # the method figures: one defect set ("none" when swept)
    comp = comparison_summary(run)
    figures = [*force_along_track(run, out), boxplots(run, out),
               *(stat_vs_speed(run, out, c) for c in ("std_N", "mean_N", "max_N")),
               psd_figure(run, out), method_comparison(run, out, comp)]
    gk = grid_key_figure(run, out, comp)  # a one-key grid only
    if gk is not None:
        figures.append(gk)
    mc = delta_convergence(run, out)  # Monte Carlo runs only
    if mc is not None:
        figures.append(mc)
    # The defect and train figures show one point of a study: the first
    first = study.points[0] if study is not None else None
    point = study.one_point_note(first) if study is not None else ""
    lead_fig = at_point(lead, first) if study is not None else lead
    full_fig = at_point(full, first) if study is not None else full
    if len(set(full.cases["defect_set"])) > 1:
        for f in figures:
            f.caption = f"{f.caption} Defect set: {base!r}.".strip()
    dv = defects_vs_speed(lead_fig, out, point)
    if dv is not None:
        figures += [dv, *defect_force(lead_fig, out, point)]
    if len(trains(full)) > 1 or several(full):
        train = trains(full)[0]
        for f in figures:
            f.caption = f"{f.caption} Train {train} m, its leading pantograph.".strip()
    tv = trains_vs_speed(full_fig, out, base, point)
    if tv is not None:
        figures += [tv, *train_force(full_fig, out, base, point)]
    note = filter_note(run)
    for f in figures:  # every figure but the PSD (of the unfiltered force) shows filtered statistics
        if f.file is not None and Path(f.file).stem != "psd" and note:
            f.caption = f"{f.caption} {note}".strip()
    source = ("comparison.parquet" if "comparison.parquet" not in run.problems
              else "computed from cases.parquet")
    per = f"per {study.noun} and speed" if study is not None else "per speed"  # a study's rows: its columns too
    columns = study.columns if study is not None else ()
    tables: list[tuple[str, pd.DataFrame | str]] = [
        (f"Method comparison ({source}): paired differences a - b {per}, mean over the realisations",
         comp if not comp.empty else "No method pair has ok cases at a common speed and realisation."),
    ]
    tl = trailing_summary(full, columns)
    if tl is not None:
        tables.append(("Trailing pantographs against the leading one: a (trailing) - b (leading), same case, "
                       f"{per}, mean over the realisations", tl))
    ds = defect_summary(lead, columns)
    if ds is not None:
        tables.append(("Defect sets against the intact catenary: a (with the set) - b (none), same method, "
                       f"{per}, mean over the realisations", ds))
    tables.append(("All cases (cases.parquet)", full.cases))
    intro = SUMMARY_INTRO + (SAMPLED_INTRO if study is not None and study.sampled else "")
    summary = f"<p>{html.escape(intro)}</p>\n{html_table(summary_table(full.cases, full.comparison, grid_keys=grid_keys_of(full.meta)))}"
    sensitivity, sens_figures = _sensitivity(full, out)
    path = write_text_atomic(out / "report.html", render_html(full, figures, tables, out_dir=out, summary=summary,
                                                              sensitivity=sensitivity))
    return Report(path, figures + sens_figures)


def _sensitivity(full: RunOutput, out: Path) -> tuple[str | None, list[FigureOutcome]]:
    """The section "Sensitivity" of a run with a sampled design (`pantosweep sensitivity`'s
    analysis of std_N and max_N: DIR/sensitivity.parquet, its figures in ``out``); (None, [])
    for any other run."""
    design = sampled_design(full.meta.get("study"))
    if design is None:
        return None, []
    try:
        # The report's own analysis, in its own directory: never the one `pantosweep sensitivity`
        # wrote into the run directory (replaced only where the report is written elsewhere).
        res = write_sensitivity(full.run_dir, out, DEFAULT_QUANTITIES,
                                overwrite=Path(out).resolve() != Path(full.run_dir).resolve())
    except InputError as err:  # the quantities against each sampled parameter are still drawn
        scatter = _scatter_only(full, out)
        return sensitivity_html(f"Not analysed: {err}", scatter, "No sensitivity table.", [], out_dir=out), scatter
    names = design.get("names") or []
    intro = (f"Global sensitivity of {' and '.join(res.quantities)} to the {len(names)} sampled parameters of the "
             f"{design.get('design')} design ({design.get('n_points', '?')} samples), per speed and method (and "
             "defect set, train, pantograph and grid point where the run has several); per sample the mean over "
             "its ok realisations. All indices are in sensitivity.parquet beside this report; `pantosweep "
             "sensitivity DIR --quantity COLUMN` analyses other columns into the run directory.")
    if res.result.method == "pce":
        intro += (" S1 and ST are those of a polynomial chaos expansion fitted per group (OpenTURNS), left out where "
                  f"its leave-one-out Q² is below {PCE_MIN_Q2:g}.")
    top = summary_rows(res)
    table = top if not top.empty else "No group could be analysed (see the notes)."
    return sensitivity_html(intro, res.figures, table, res.result.note_lines(), out_dir=out), res.figures


def _scatter_only(full: RunOutput, out: Path) -> list[FigureOutcome]:
    """The scatter figures (`scatter_figure`) of a sampled run whose analysis failed (none
    where its cases cannot be read per sample either: `InputError`)."""
    figures = []
    for q in DEFAULT_QUANTITIES:
        try:
            figures.append(scatter_figure(full.cases, full.meta.get("study"), q, out))
        except InputError:
            break
    return figures
