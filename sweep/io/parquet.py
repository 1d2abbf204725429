"""Parquet tables written atomically (`sweep.io.atomic`), with the run's provenance in the
schema metadata."""

from __future__ import annotations

import json
import platform
import subprocess
from importlib import metadata
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from sweep.io.atomic import atomic_target

PROVENANCE_KEY = b"pantosweep"


def _version(dist: str) -> str | None:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def _git_commit() -> str | None:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=Path(__file__).resolve().parent,
            capture_output=True,
            text=True,
            timeout=5,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


def provenance(**extra: Any) -> dict[str, Any]:
    """Package versions, git commit and host facts, plus ``extra`` (scenario text,
    settings...)."""
    info: dict[str, Any] = {
        "versions": {
            d: _version(d) for d in ("pantosweep", "numpy", "scipy", "pandas", "pyarrow", "taichi", "SALib")
        },
        "python": platform.python_version(),
        "git_commit": _git_commit(),
    }
    info.update(extra)
    return info


def write_parquet_atomic(df: pd.DataFrame, path: str | Path, meta: dict[str, Any] | None = None) -> Path:
    """Write ``df`` to ``path`` atomically; ``meta`` goes as JSON under the schema
    metadata key ``pantosweep``."""
    path = Path(path)
    table = pa.Table.from_pandas(df, preserve_index=False)
    if meta is not None:
        md = dict(table.schema.metadata or {})
        md[PROVENANCE_KEY] = json.dumps(meta, default=str).encode()
        table = table.replace_schema_metadata(md)
    with atomic_target(path) as tmp:
        pq.write_table(table, tmp)
    return path


def read_provenance(path: str | Path) -> dict[str, Any] | None:
    """The provenance JSON of a table written by `write_parquet_atomic`, without
    reading its data."""
    md = pq.read_schema(path).metadata or {}
    raw = md.get(PROVENANCE_KEY)
    return json.loads(raw) if raw else None
