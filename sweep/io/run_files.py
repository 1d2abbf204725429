"""The names of a run directory that more than the run itself reads (`sweep.run.store`
writes them; the report, the summary and the sensitivity analysis read them), and what to
say of a directory whose tables are missing. Standard library only."""

from __future__ import annotations

import json
from pathlib import Path

RUN_FILE = "run.json"
PARTS = "parts"
SUSPENDED = "suspended"  # parts/suspended/: batches stopped between two chunks (`sweep.run.monitor`)


def missing_tables(run_dir: str | Path, expected: str = "expected the output directory of `pantosweep run`") -> str:
    """What to say of a DIR without cases.parquet: a run that has not finished (stopped, or
    running) says how much it holds and how to continue it; anything else, ``expected``."""
    d = Path(run_dir)
    try:
        info = json.loads((d / RUN_FILE).read_text())
    except (OSError, ValueError):
        return f"{d}: no cases.parquet; {expected}"
    parts = d / PARTS
    n = len(list(parts.glob("*.case.parquet"))) if parts.is_dir() else 0
    n_saved = len(list((parts / SUSPENDED).glob("*.npz"))) if (parts / SUSPENDED).is_dir() else 0
    held = f"{n} finished case{'s' if n != 1 else ''}" + (
        f" and the state of {n_saved} stopped batch{'es' if n_saved != 1 else ''}" if n_saved else "")
    scenario = info.get("scenario_file") or "SCENARIO"
    return (f"{d}: the run of {scenario} has not finished ({held} kept; the tables are written when it does): "
            f"continue it with `pantosweep run {scenario} --out {d} --resume`")
