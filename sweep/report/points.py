"""A parameter study's points in the report (docs/studies.md): which points a figure draws,
their labels, and a run restricted to one point.

A run with a grid or a sample has a row per case and point in its tables (`point`,
`sample` and a column per key: `sweep.study.tables`). The report's figures never pool the
points: a figure is drawn per point (a panel or a row of panels each, the first
`MAX_POINTS`) or shows one point and says which. A run without a study (no keys in the
provenance's ``study``) has no `StudyView`, and its figures are drawn as before.
"""

from __future__ import annotations

import textwrap
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import pandas as pd

from sweep.report.loading import RunOutput

MAX_POINTS = 8  # points a per-point figure draws (the first ones; the title says so beyond)


@dataclass(frozen=True)
class StudyView:
    """The points of a study run: ``grid`` and ``sampled`` keys (those with a column in
    cases.parquet), ``table`` one row per point (point, sample and the keys)."""

    grid: tuple[str, ...]
    sampled: tuple[str, ...]
    table: pd.DataFrame

    @property
    def keys(self) -> tuple[str, ...]:
        return (*self.grid, *self.sampled)

    @property
    def columns(self) -> tuple[str, ...]:
        """The columns that say which point a table row is of: point, sample (a sampled
        design), the keys."""
        return ("point", *(("sample",) if self.sampled else ()), *self.keys)

    @property
    def points(self) -> list[int]:
        return [int(p) for p in self.table["point"]]

    def shown(self) -> list[int]:
        """The points a per-point figure draws: the first `MAX_POINTS`."""
        return self.points[:MAX_POINTS]

    @property
    def noun(self) -> str:
        return "sample" if self.sampled and not self.grid else "grid point" if not self.sampled else "point"

    def label(self, point: int) -> str:
        """``"point 2: KEY=24000, KEY2=7"`` (a sample: ``"sample 5 (point 5): ..."``)."""
        row = self.table[self.table["point"] == point].iloc[0]
        head = f"point {point}"
        if self.sampled:
            s = int(row["sample"])
            head = f"sample {s}" + (f" (point {point})" if s != point or self.grid else "")
        values = ", ".join(f"{k}={_value_text(row[k], k in self.sampled)}" for k in self.keys)
        return f"{head}: {values}" if values else head

    def panel_title(self, point: int, width: int = 60) -> str:
        return textwrap.fill(self.label(point), width)

    def title_note(self) -> str:
        """What a per-point figure's title adds: ``"per grid point"``, or ``"per grid point,
        the first 8 of 20"``."""
        n = len(self.table)
        if n <= MAX_POINTS:
            return f"per {self.noun}"
        return f"per {self.noun}, the first {MAX_POINTS} of {n}"

    def caption(self) -> str:
        """The sentence a per-point figure's caption ends with."""
        n = len(self.table)
        text = (f"Drawn per {self.noun} (its values in the panel titles): the points of the study are never pooled "
                "as realisations.")
        if n > MAX_POINTS:
            text += f" The first {MAX_POINTS} of the {n} {self.noun}s are drawn; cases.parquet has every one."
        if self.sampled:
            text += (" The quantities against each sampled parameter over all samples: the scatter figures of "
                     "the section Sensitivity.")
        return text

    def with_columns(self, df: pd.DataFrame) -> pd.DataFrame:
        """``df`` (rows with ``point``) with the study's `columns` it lacks, from the point's
        row: a comparison computed from the cases carries the point only."""
        missing = [k for k in self.columns if k not in df.columns]
        if not missing or "point" not in df.columns:
            return df
        return df.merge(self.table[["point", *missing]], on="point", how="left")

    def one_point_note(self, point: int) -> str:
        """The title suffix of a figure that shows one point."""
        return f"at {self.label(point)}"


def _value_text(v: Any, sampled: bool) -> str:
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v)).lower()
    if isinstance(v, (float, np.floating)):
        if sampled:  # a draw: 4 significant digits; a grid value as written
            return np.format_float_positional(v, precision=4, fractional=False, trim="-")
        return np.format_float_positional(v, trim="-")
    return str(v)


def study_view(run: RunOutput) -> StudyView | None:
    """The run's study (its provenance's ``study`` grid and sample keys), None for a run
    without one or whose cases lack the ``point`` column."""
    study = run.meta.get("study") if isinstance(run.meta, dict) else None
    if not isinstance(study, dict) or "point" not in run.cases.columns:
        return None
    grid = study.get("grid") or {}
    sample = study.get("sample") or {}
    grid_keys = tuple(k for k in (grid if isinstance(grid, dict) else {}) if k in run.cases.columns)
    names = sample.get("names") if isinstance(sample, dict) else None
    sampled = tuple(k for k in (names or []) if k in run.cases.columns and k not in grid_keys)
    if not grid_keys and not sampled:
        return None
    cols = ["point", *(["sample"] if sampled and "sample" in run.cases.columns else []), *grid_keys, *sampled]
    table = run.cases[cols].drop_duplicates("point").sort_values("point").reset_index(drop=True)
    if "sample" not in table.columns:
        table["sample"] = -1
    return StudyView(grid_keys, sampled, table)


def at_point(run: RunOutput, point: int) -> RunOutput:
    """``run`` with the rows of one point only: its cases, method comparisons and PSDs (a
    case that several points share has a row in each)."""
    cases = run.cases[run.cases["point"] == point]
    c = run.comparison
    if "point" in c.columns:
        c = c[c["point"] == point]
    psd = run.psd
    if psd is not None:
        psd = psd[psd["point"] == point] if "point" in psd.columns else psd[psd["case_id"].isin(set(cases["case_id"]))]
    return replace(run, cases=cases, comparison=c, psd=psd)
