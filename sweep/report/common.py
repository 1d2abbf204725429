"""Shared pieces of the report figures: outcome record, method labels and colours, saving."""

from __future__ import annotations

import contextlib
import contextvars
import io
from dataclasses import dataclass
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from sweep.io.atomic import write_bytes_atomic  # noqa: E402
from sweep.run.store import speed_label  # noqa: E402,F401 - speeds in file names and titles

METHOD_LABELS = {
    "ideal": "ideal (no irregularity)",
    "tcud": "TCUD (irregularity in the initial shape)",
    "rigid": "rigid (previous method, z_r in contact)",
}
_METHOD_COLORS = {"ideal": "C0", "tcud": "C3", "rigid": "C2"}
MAX_FORCE_LIMIT_N = 350.0  # EN 50367 / paper Fig. 19 (AC)
# Figure file formats of `pantosweep report --format` (the first is the default)
FIGURE_FORMATS = ("png", "svg", "pdf")
_FORMAT: contextvars.ContextVar[str] = contextvars.ContextVar("figure_format", default=FIGURE_FORMATS[0])


@dataclass
class FigureOutcome:
    """One figure of the report: written (``file`` relative to the report dir) or
    skipped with the reason."""

    title: str
    caption: str
    file: str | None = None
    skipped: str | None = None


def skipped(title: str, reason: str) -> FigureOutcome:
    return FigureOutcome(title=title, caption="", skipped=reason)


def method_label(method: str) -> str:
    return METHOD_LABELS.get(method, method)


def method_color(method: str, methods: list[str]) -> str:
    if method in _METHOD_COLORS:
        return _METHOD_COLORS[method]
    return f"C{(3 + methods.index(method)) % 10}"


def panel_grid(n: int, width_in: float = 4.2, height_in: float = 3.3):
    """A figure with ``n`` panels on up to 3 columns; returns (fig, flat axes list)."""
    ncols = min(3, n)
    nrows = -(-n // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(width_in * ncols, height_in * nrows),
                             constrained_layout=True, squeeze=False)
    flat = list(axes.ravel())
    for ax in flat[n:]:
        ax.set_visible(False)
    return fig, flat[:n]


@contextlib.contextmanager
def figure_format(fmt: str):
    """Within the block `save` writes ``fmt`` files (one of `FIGURE_FORMATS`)."""
    if fmt not in FIGURE_FORMATS:
        raise ValueError(f"figure format {fmt!r}: expected one of {', '.join(FIGURE_FORMATS)}")
    token = _FORMAT.set(fmt)
    try:
        yield fmt
    finally:
        _FORMAT.reset(token)


def save(fig, out_dir: Path, name: str) -> str:
    """Save ``fig`` as ``out_dir/name`` (atomically) in the current `figure_format` (the
    suffix of ``name`` replaced by it) and close it; returns the file name written."""
    fmt = _FORMAT.get()
    name = Path(name).with_suffix(f".{fmt}").name
    buf = io.BytesIO()
    try:
        fig.savefig(buf, format=fmt, dpi=110, **({"metadata": {"Date": None}} if fmt == "svg" else {}))
    finally:
        plt.close(fig)
    write_bytes_atomic(out_dir / name, buf.getvalue())
    return name


SINGLE_SPEED_SPAN_KMH = 10.0  # the x axis of a figure at a single speed: ± half of it


def dodge_offsets(n_series: int, speeds) -> tuple[np.ndarray, float]:
    """Horizontal offsets (km/h) of ``n_series`` series drawn at ``speeds``, so that their
    markers and error bars sit side by side, and the spacing they are scaled to: the
    smallest gap between the speeds (offsets 3 % of it apart, spanning at most 30 %), or at a
    single speed `SINGLE_SPEED_SPAN_KMH` (offsets 10 % of it apart, at most 60 %)."""
    v = np.unique(np.asarray(speeds, dtype=float))
    gaps = np.diff(v)
    n = max(n_series, 1)
    if gaps.size:
        spacing = float(gaps.min())
        step = spacing * min(0.03, 0.3 / n)
    else:
        spacing = SINGLE_SPEED_SPAN_KMH
        step = spacing * min(0.1, 0.6 / n)
    return (np.arange(n_series) - (n_series - 1) / 2) * step, spacing


def single_speed_axis(ax, speeds, spacing: float) -> None:
    """At a single speed: the x axis spans ± half the dodge spacing around it, ticked there."""
    v = np.unique(np.asarray(speeds, dtype=float))
    if v.size == 1:
        ax.set_xlim(v[0] - spacing / 2, v[0] + spacing / 2)
        ax.set_xticks(v)


def shared_y(axes) -> None:
    """The same y limits on every axes of ``axes`` that holds data (the union of theirs), so
    that panels of several points compare at a glance."""
    lims = [ax.get_ylim() for ax in axes if ax.has_data()]
    if lims:
        lo, hi = min(lo for lo, _ in lims), max(hi for _, hi in lims)
        for ax in axes:
            ax.set_ylim(lo, hi)
