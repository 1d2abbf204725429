"""Reading a ``pantosweep run`` output directory for the report.

Only ``cases.parquet`` is required; ``timeseries/``, ``psd.parquet`` and
``comparison.parquet`` are optional and each missing or unreadable piece is recorded in
`RunOutput.problems` so the report can say why a figure is absent. Without a usable
``comparison.parquet`` the comparison is computed from ``cases.parquet`` by the run's own
`sweep.run.comparison.comparison_table`.

The metadata are the provenance `sweep.run.driver` writes into ``cases.parquet``:
``scenario_name``, ``scenario_text``, ``scenario_file`` and ``settings``
(`sweep.study.plan.RunPlan.settings_dict`: ``settings.catenary``, ``settings.analysis``...).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow.dataset as ds

from sweep.errors import InputError
from sweep.io.parquet import read_provenance
from sweep.io.run_files import missing_tables
from sweep.run.comparison import COLUMNS as COMPARISON_COLUMNS
from sweep.defects.model import NO_DEFECTS
from sweep.run.comparison import comparison_table
from sweep.run.store import PSD_COLUMNS, TIMESERIES_COLUMNS

try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    import tomli as tomllib

# Columns the figures and tables need; the rest of the cases.parquet schema (sweep.run.store) is optional here.
REQUIRED_CASE_COLUMNS = (
    "case_id", "speed_kmh", "method", "realisation", "status", "error",
    "mean_N", "std_N", "stat_max_N", "stat_min_N", "max_N", "min_N",
    "q1_N", "median_N", "q3_N", "whisker_low_N", "whisker_high_N",
)
METHOD_ORDER = ("ideal", "tcud", "rigid")
# The columns of the run's time series and PSD (`sweep.run.store`'s schema) the report reads.
TIMESERIES_READ = ("case_id", "x_m", "force_filtered_N")
PSD_READ = ("case_id", "frequency_per_m", "psd")  # (runs before defect sets have no defect_set)
if not (set(TIMESERIES_READ) <= set(TIMESERIES_COLUMNS) and set(PSD_READ) <= set(PSD_COLUMNS)):
    raise ImportError("sweep.report.loading reads columns the run does not write (sweep.run.store)")


@dataclass
class RunOutput:
    """The pieces of a run directory (``None`` where absent)."""

    run_dir: Path
    cases: pd.DataFrame
    meta: dict[str, Any]
    psd: pd.DataFrame | None
    comparison: pd.DataFrame  # comparison.parquet, else computed from the cases
    timeseries_dir: Path | None
    problems: dict[str, str] = field(default_factory=dict)  # piece -> why it is unusable
    pantograph: int | None = None  # `read_force` reads this pantograph's series (None: every one)

    @property
    def ok(self) -> pd.DataFrame:
        return self.cases[self.cases["status"] == "ok"]

    @property
    def failed(self) -> pd.DataFrame:
        return self.cases[self.cases["status"] != "ok"]

    def methods(self) -> list[str]:
        """Methods with at least one ok case, paper order first."""
        present = set(self.ok["method"])
        return [m for m in METHOD_ORDER if m in present] + sorted(present - set(METHOD_ORDER))

    def scenario_name(self) -> str:
        return scenario_name(self.meta, self.run_dir)

    def setting(self, *keys: str) -> Any:
        """``meta["settings"][keys[0]][keys[1]]...`` (the run's resolved settings), ``None``
        where absent: ``run.setting("analysis", "window_m")``."""
        d: Any = self.meta.get("settings")
        for k in keys:
            if not isinstance(d, dict):
                return None
            d = d.get(k)
        return d

    def read_force(self, case_ids: list[str]) -> pd.DataFrame:
        """Filtered force along the track of ``case_ids`` (columns case_id, pantograph, x_m,
        force_filtered_N) of `pantograph` (all when None); empty when there is no usable
        time-series directory. Series of a run before trains are pantograph 0."""
        columns = ["case_id", "pantograph", "x_m", "force_filtered_N"]
        if self.timeseries_dir is None or not case_ids:
            return pd.DataFrame(columns=columns)
        dataset = ds.dataset(self.timeseries_dir, format="parquet", partitioning="hive")
        where = ds.field("case_id").isin(case_ids)
        if "pantograph" not in dataset.schema.names:
            return dataset.to_table(columns=list(TIMESERIES_READ), filter=where).to_pandas() \
                .assign(pantograph=0)[columns]
        if self.pantograph is not None:
            where = where & (ds.field("pantograph") == self.pantograph)
        return dataset.to_table(columns=columns, filter=where).to_pandas()


def scenario_name(meta: dict[str, Any], run_dir: Path) -> str:
    """The scenario's name from the provenance (``scenario_name``, else ``name`` in
    ``scenario_text``), else the scenario file's stem, else the directory name."""
    v = meta.get("scenario_name")
    if isinstance(v, str) and v:
        return v
    text = meta.get("scenario_text")
    if isinstance(text, str):
        try:
            name = tomllib.loads(text).get("name")
        except tomllib.TOMLDecodeError:
            name = None
        if isinstance(name, str) and name:
            return name
    f = meta.get("scenario_file")
    return Path(f).stem if isinstance(f, str) and f else run_dir.name


def _read_optional_table(path: Path, columns: tuple[str, ...] | None, problems: dict[str, str]) -> pd.DataFrame | None:
    if not path.exists():
        problems[path.name] = f"{path.name} is absent"
        return None
    try:
        df = pd.read_parquet(path)
    except Exception as err:  # noqa: BLE001 - any read failure only drops this piece
        problems[path.name] = f"{path.name} could not be read ({type(err).__name__}: {err})"
        return None
    missing = [c for c in columns or () if c not in df.columns]
    if missing:
        problems[path.name] = f"{path.name} lacks the columns {missing}"
        return None
    return df


def _timeseries_dir(run_dir: Path, problems: dict[str, str]) -> Path | None:
    d = run_dir / "timeseries"
    if not d.is_dir():
        problems["timeseries"] = "timeseries/ is absent (time series were switched off for this run)"
        return None
    try:
        names = ds.dataset(d, format="parquet", partitioning="hive").schema.names
    except Exception as err:  # noqa: BLE001
        problems["timeseries"] = f"timeseries/ could not be read ({type(err).__name__}: {err})"
        return None
    missing = [c for c in TIMESERIES_READ if c not in names]
    if missing:
        problems["timeseries"] = f"timeseries/ lacks the columns {missing}"
        return None
    return d


def load_run(run_dir: str | Path) -> RunOutput:
    """Load a run directory; `InputError` if it is not one (no readable cases.parquet
    with the columns of `sweep.run.store.CASE_COLUMNS`)."""
    run_dir = Path(run_dir)
    expected = "expected the output directory of `pantosweep run SCENARIO --out DIR` (with cases.parquet)"
    if not run_dir.is_dir():
        raise InputError(f"{run_dir}: not a directory; {expected}")
    cases_path = run_dir / "cases.parquet"
    if not cases_path.is_file():
        raise InputError(missing_tables(run_dir, expected))
    try:
        cases = pd.read_parquet(cases_path)
        meta = read_provenance(cases_path) or {}
    except Exception as err:  # noqa: BLE001
        raise InputError(f"{cases_path}: not a readable Parquet table ({type(err).__name__}: {err})") from err
    missing = [c for c in REQUIRED_CASE_COLUMNS if c not in cases.columns]
    if missing:
        raise InputError(f"{cases_path}: missing columns {missing}; expected the cases table of `pantosweep run`")
    cases = cases.copy()
    if "defect_set" not in cases.columns:  # a run before defect sets existed
        cases["defect_set"] = NO_DEFECTS
    if "pantograph" not in cases.columns:  # before trains (schema version 1): one pantograph
        cases["pantograph_positions_m"], cases["pantograph"], cases["pantograph_offset_m"] = "0", 0, 0.0
    cases["speed_kmh"] = cases["speed_kmh"].astype(float)
    cases["realisation"] = cases["realisation"].astype(int)
    cases["case_id"] = cases["case_id"].astype(str)
    cases["error"] = cases["error"].fillna("").astype(str)
    problems: dict[str, str] = {}
    psd = _read_optional_table(run_dir / "psd.parquet", PSD_READ, problems)
    if psd is not None:
        psd = psd.astype({"case_id": str})
        if "pantograph" not in psd.columns:
            psd["pantograph"] = 0
    comparison = _read_optional_table(run_dir / "comparison.parquet", COMPARISON_COLUMNS, problems)
    if comparison is None:
        comparison = comparison_table(cases)
        problems["comparison.parquet"] += "; the method comparison is computed from cases.parquet"
    ts = _timeseries_dir(run_dir, problems)
    return RunOutput(run_dir, cases, meta if isinstance(meta, dict) else {}, psd, comparison, ts, problems)


def mean_of(value: Any) -> float | None:
    """Mean of a number or a list of numbers from the metadata (``None`` if unusable)."""
    try:
        arr = np.asarray(value, dtype=float).ravel()
    except (TypeError, ValueError):
        return None
    arr = arr[np.isfinite(arr)]
    return float(arr.mean()) if arr.size and arr.mean() > 0 else None
