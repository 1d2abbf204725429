"""A study's columns in the result tables (docs/outputs.md#parameter-studies).

cases.parquet and psd.parquet get ``point`` (the study's point, 0 without a study),
``sample`` (the design's sample index, -1 without a sampled design) and one typed column per
gridded or sampled key, named by the key, after ``seed``; comparison.parquet the same after
``pantograph`` (its pairs lie within one point). A case that several points share (the
key does not change it, e.g. an ideal case under an irregularity key: its id is the same)
is computed once and has a row per point.

A study's time series files carry ``sample`` and the keys too. A file is its case's, so
for a case that several points share a column whose value differs among them is null
(the case does not depend on it), and ``sample`` is null where they are different samples.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from sweep.study.points import NO_SAMPLE, Study, column_value, point_columns

POINT_COLUMNS = ("point", "sample")
_DTYPES = {"float": float, "int": np.int64, "bool": bool, "str": str}
_NULLABLE = {"float": "float64", "int": "Int64", "bool": "boolean", "str": "string"}


def point_frame(study: Study) -> pd.DataFrame:
    """One row per point: point, sample and the keys' values (typed)."""
    kinds = point_columns(study)
    data: dict[str, Any] = {
        "point": np.array([p.index for p in study.points], np.int64),
        "sample": np.array([p.sample for p in study.points], np.int64),
    }
    for key, kind in kinds.items():
        data[key] = pd.Series([column_value(p.values[key], kind) for p in study.points], dtype=_DTYPES[kind])
    return pd.DataFrame(data)


def with_points(table: pd.DataFrame, entries, study: Study, after: str = "seed") -> pd.DataFrame:
    """``table`` (rows of unique case ids) with a row per (point, case) of ``entries``
    (`sweep.run.cases.Case` of every point, in order) and the point's columns after
    ``after``."""
    frame = point_frame(study)
    link = pd.DataFrame({"case_id": [c.case_id for c in entries],
                         "point": np.array([c.point for c in entries], np.int64)})
    rows = link.merge(frame, on="point", how="left", validate="many_to_one")
    out = rows.merge(table, on="case_id", how="left")
    return _ordered(out, list(table.columns), list(frame.columns), after)


def comparison_with_points(table: pd.DataFrame, study: Study) -> pd.DataFrame:
    """comparison.parquet rows (with ``point``) given the point's sample and keys."""
    frame = point_frame(study)
    out = table.merge(frame, on="point", how="left", validate="many_to_one")
    return _ordered(out, [c for c in table.columns if c != "point"], list(frame.columns), "pantograph")


def _ordered(df: pd.DataFrame, base: list[str], study_cols: list[str], after: str) -> pd.DataFrame:
    base = [c for c in base if c not in study_cols]
    i = base.index(after) + 1 if after in base else len(base)
    return df[base[:i] + study_cols + base[i:]].reset_index(drop=True)


def timeseries_columns(study: Study, entries) -> dict[str, dict[str, Any]]:
    """Per case id, the study's columns its time series file carries (module docstring);
    empty without a study."""
    if not study.is_study:
        return {}
    kinds = point_columns(study)
    by_case: dict[str, list[int]] = {}
    for c in entries:
        by_case.setdefault(c.case_id, []).append(c.point)
    points = study.points
    out = {}
    for cid, pts in by_case.items():
        cols: dict[str, Any] = {}
        samples = {points[p].sample for p in pts}
        cols["sample"] = samples.pop() if len(samples) == 1 else None
        for key, kind in kinds.items():
            vals = {repr(column_value(points[p].values[key], kind)) for p in pts}
            cols[key] = column_value(points[pts[0]].values[key], kind) if len(vals) == 1 else None
        out[cid] = cols
    return out


def timeseries_dtypes(study: Study) -> dict[str, str]:
    """The pandas dtypes of the study's time-series columns (nullable: module docstring)."""
    if not study.is_study:
        return {}
    return {"sample": "Int64", **{k: _NULLABLE[kind] for k, kind in point_columns(study).items()}}


__all__ = ["NO_SAMPLE", "POINT_COLUMNS", "comparison_with_points", "point_frame", "timeseries_columns",
           "timeseries_dtypes", "with_points"]
