"""``pantosweep report DIR [--out REPORT_DIR]``: figures and report.html of a run."""

from __future__ import annotations

from pathlib import Path

import typer

from sweep.cli.base import app


@app.command()
def report(
    run_dir: Path = typer.Argument(..., metavar="DIR", help="Output directory of `pantosweep run`."),
    out: Path | None = typer.Option(None, "--out", metavar="REPORT_DIR", help="Report directory (default DIR/report)."),
) -> None:
    """Write the report of a sweep: contact force along the track, boxplots, σ / mean /
    maximum against speed, PSD, method comparison (PNG files) and report.html."""
    from sweep.report import build_report

    rep = build_report(run_dir, out)
    typer.echo(f"report written to {rep.html_path} ({len(rep.written)} figures)")
    for f in rep.skipped:
        typer.echo(f"  not drawn: {f.title}: {f.skipped}")
