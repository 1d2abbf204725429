"""What the benchmarks that document a sweep share: run the scenario (or read a complete
run directory as it is, resume a partial one) and format its numbers."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from sweep.cli.app import run as cli

REPO = Path(__file__).resolve().parents[1]


def run_or_read(scenario: Path, run_dir: Path) -> float | None:
    """``pantosweep run scenario --out run_dir`` unless ``run_dir`` holds a finished run
    (``--resume`` when it holds a partial one); the wall time in s, or None when read.
    Exits with the command's code on bad input."""
    if (run_dir / "cases.parquet").exists():
        return None
    t0 = time.perf_counter()
    code = cli(["run", str(scenario), "--out", str(run_dir), *(["--resume"] if run_dir.exists() else [])])
    if code not in (0, 1):
        raise SystemExit(code)
    return time.perf_counter() - t0


def source_phrase(run_s: float | None, run_dir: Path) -> str:
    """How the tables came about, for a generated document."""
    return f"the run took {run_s:.0f} s on this machine). " if run_s is not None else \
        f"read from the run in `{run_dir.name}/`). "


def fmt(v: float, digits: int = 1) -> str:
    return "—" if not np.isfinite(v) else f"{v:.{digits}f}"
