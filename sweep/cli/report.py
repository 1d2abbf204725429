"""``pantosweep report DIR [--out REPORT_DIR] [--format png|svg|pdf]``: figures and report.html
of a run."""

from __future__ import annotations

from pathlib import Path

import typer

from sweep.cli.base import app


@app.command(short_help="Figures and report.html of a sweep's output directory.")
def report(
    run_dir: Path = typer.Argument(..., metavar="DIR", help="Output directory of `pantosweep run`."),
    out: Path | None = typer.Option(None, "--out", metavar="REPORT_DIR", help="Report directory (default DIR/report)."),
    fmt: str = typer.Option("png", "--format", metavar="png|svg|pdf",
                            help="File format of the figures; report.html embeds png and svg, links pdf."),
) -> None:
    """Write the report of a sweep: contact force along the track, boxplots, σ / mean /
    maximum against speed, PSD, method comparison (figure files) and report.html, with the
    summary and EN 50367 acceptance table."""
    from sweep.errors import InputError
    from sweep.report import build_report
    from sweep.report.common import FIGURE_FORMATS

    if fmt not in FIGURE_FORMATS:
        raise InputError(f"--format {fmt!r}: expected one of {', '.join(FIGURE_FORMATS)}")
    rep = build_report(run_dir, out, fmt=fmt)
    typer.echo(f"report written to {rep.html_path} ({len(rep.written)} figures)")
    for f in rep.skipped:
        typer.echo(f"  not drawn: {f.title}: {f.skipped}")
