"""``report.html``: one self-contained page: inline CSS, PNG figures embedded as base64 data
URIs, SVG figures inline; PDF figures (which browsers do not show inside a page) are linked
to the files next to it."""

from __future__ import annotations

import base64
import html
import json
import re
from pathlib import Path
from typing import Any

import pandas as pd

from sweep.report.common import FigureOutcome
from sweep.report.loading import RunOutput

_CSS = """
body { font-family: sans-serif; max-width: 1200px; margin: 1em auto; padding: 0 1em; color: #222; }
table.data { border-collapse: collapse; font-size: 0.85em; margin: 0.5em 0 1.5em; }
table.data th, table.data td { border: 1px solid #bbb; padding: 2px 6px; text-align: right; }
table.data th { background: #eee; }
figure { margin: 1em 0 2em; } figure img, figure svg { max-width: 100%; height: auto; }
table.summary td:first-child, table.summary th { text-align: left; } p.limits { font-size: 0.85em; color: #444; }
figcaption { font-size: 0.9em; color: #444; }
.skipped { color: #a40; } .failed { color: #b00; font-weight: bold; }
pre { background: #f6f6f6; padding: 0.5em; overflow-x: auto; font-size: 0.8em; }
"""
FAILED_COLUMNS = ("case_id", "speed_kmh", "method", "realisation", "seed", "error")


def _fmt(v: float) -> str:
    return f"{v:.6g}"


def table_html(df: pd.DataFrame) -> str:
    """A DataFrame as an escaped HTML table (any columns)."""
    return df.to_html(index=False, classes="data", border=0, float_format=_fmt, na_rep="NaN", escape=True)


PDF_NOTE = ("The figures are PDF files: browsers do not show PDF inside a page, so they are linked, not "
            "embedded; keep them next to report.html (or run `pantosweep report --format png` or svg for a page "
            "that holds them).")
_SVG_START = re.compile(r"<svg[\s>]")


def inline_svg(text: str) -> str:
    """An SVG file's markup for a page: from its ``<svg`` element on (the XML declaration and
    DOCTYPE dropped)."""
    m = _SVG_START.search(text)
    if m is None:
        raise ValueError("no <svg> element in the file")
    return text[m.start():].strip()


def _image_html(f: FigureOutcome, out_dir: Path | None) -> str:
    """The figure file in the page: PNG as a data URI, SVG inline, PDF (or with no
    ``out_dir``) a link."""
    name, t = html.escape(f.file or ""), html.escape(f.title)
    suffix = Path(f.file or "").suffix.lower()
    if out_dir is not None and suffix == ".png":
        data = base64.b64encode((out_dir / f.file).read_bytes()).decode("ascii")
        return f'<img src="data:image/png;base64,{data}" alt="{t}" data-file="{name}">'
    if out_dir is not None and suffix == ".svg":
        return f'<div class="svg" data-file="{name}">{inline_svg((out_dir / f.file).read_text(encoding="utf-8"))}</div>'
    if suffix == ".pdf":
        return f'<p><a href="{name}">{name}</a> (PDF, linked)</p>'
    return f'<img src="{name}" alt="{t}">'


def _figure_html(f: FigureOutcome, out_dir: Path | None = None) -> str:
    t = html.escape(f.title)
    if f.file is None:
        return f'<p class="skipped"><b>{t}</b>: not drawn: {html.escape(f.skipped or "")}</p>'
    return (f"<figure>{_image_html(f, out_dir)}"
            f"<figcaption><b>{t}.</b> {html.escape(f.caption)}</figcaption></figure>")


def _provenance_html(meta: dict[str, Any]) -> str:
    if not meta:
        return "<p>cases.parquet carries no provenance metadata.</p>"
    text = meta.get("scenario_text")
    rest = {k: v for k, v in meta.items() if k != "scenario_text"}
    parts = ["<details><summary>Provenance (versions, settings)</summary>",
             f"<pre>{html.escape(json.dumps(rest, indent=2, default=str))}</pre></details>"]
    if isinstance(text, str):
        parts.append(f"<details><summary>Scenario file</summary><pre>{html.escape(text)}</pre></details>")
    return "\n".join(parts)


def sensitivity_html(intro: str, figures: list[FigureOutcome], table: pd.DataFrame | str, notes: list[str],
                     out_dir: Path | None = None) -> str:
    """The body of the section "Sensitivity" (runs with a sampled design): ``intro``, the
    notes on groups not (fully) analysed, the figures and the table of top parameters (or
    a sentence saying why there is none)."""
    out = [f"<p>{html.escape(intro)}</p>"]
    if notes:
        out.append("<ul>" + "".join(f'<li class="skipped">{html.escape(n)}</li>' for n in notes) + "</ul>")
    if any(f.file and Path(f.file).suffix.lower() == ".pdf" for f in figures):
        out.append(f"<p>{html.escape(PDF_NOTE)}</p>")
    out += [_figure_html(f, out_dir) for f in figures]
    out.append(table_html(table) if isinstance(table, pd.DataFrame) else f'<p class="skipped">{html.escape(table)}</p>')
    return "\n".join(out)


def render_html(run: RunOutput, figures: list[FigureOutcome], tables: list[tuple[str, pd.DataFrame | str]],
                out_dir: Path | None = None, summary: str | None = None, sensitivity: str | None = None) -> str:
    """The report page. ``tables``: (heading, DataFrame or a sentence saying why it is absent);
    ``out_dir``: where the figure files are, read to embed them (None: linked);
    ``summary``: the HTML of the section "Summary and EN 50367 acceptance";
    ``sensitivity``: the HTML of the section "Sensitivity" (`sensitivity_html`; None: no such
    section, as for a run without a sampled design)."""
    name = html.escape(run.scenario_name())
    n_ok, n_failed = len(run.ok), len(run.failed)
    out = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>pantosweep report: {name}</title>",
           f"<style>{_CSS}</style></head><body>",
           f"<h1>pantosweep report: {name}</h1>",
           f"<p>Run directory: <code>{html.escape(str(run.run_dir))}</code><br>",
           f"Cases: {len(run.cases)} &mdash; <b>{n_ok} ok</b>, "
           f"<span class='{'failed' if n_failed else ''}'>{n_failed} failed</span>; "
           f"methods with ok cases: {html.escape(', '.join(run.methods()) or 'none')}.</p>",
           _provenance_html(run.meta)]
    if summary is not None:
        out += ["<h2>Summary and EN 50367 acceptance</h2>", summary]
    out.append("<h2>Failed cases</h2>")
    if n_failed:
        cols = [c for c in FAILED_COLUMNS if c in run.failed.columns]
        out.append(table_html(run.failed[cols]))
    else:
        out.append("<p>None.</p>")
    if run.problems:
        out.append("<h2>Missing pieces</h2><ul>")
        out += [f"<li>{html.escape(p)}</li>" for p in run.problems.values()]
        out.append("</ul>")
    out.append("<h2>Figures</h2>")
    if any(f.file and Path(f.file).suffix.lower() == ".pdf" for f in figures):
        out.append(f"<p>{html.escape(PDF_NOTE)}</p>")
    out += [_figure_html(f, out_dir) for f in figures]
    if sensitivity is not None:
        out += ["<h2>Sensitivity</h2>", sensitivity]
    out.append("<h2>Tables</h2>")
    for heading, t in tables:
        out.append(f"<h3>{html.escape(heading)}</h3>")
        out.append(table_html(t) if isinstance(t, pd.DataFrame) else f'<p class="skipped">{html.escape(t)}</p>')
    out.append("</body></html>")
    return "\n".join(out) + "\n"
