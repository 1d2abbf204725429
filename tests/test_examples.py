"""The shipped examples are tests: every scenario in ``scenarios/`` plans (its run sections
checked against its catenary, its input files found), and ``benchmarks/gpu.py`` exits 3
with one line where there is no CUDA device."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from sweep.run.cases import expand_cases
from sweep.run.plan import build_plan
from sweep.scenario import load_scenario

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = sorted((REPO / "scenarios").glob("*.toml"))


def test_the_shipped_scenarios_are_there():
    names = {p.name for p in SCENARIOS}
    assert {"quick.toml", "paper.toml", "monte_carlo.toml", "paper_monte_carlo.toml",
            "paper_record_14_spans.toml"} <= names


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_every_scenario_plans(path):
    """Loads, plans and expands into cases with unique ids; below the wave speed."""
    plan = build_plan(load_scenario(path))
    cases = expand_cases(plan)
    assert len(cases) == len(plan.speeds_kmh) * plan.n_realisations * len(plan.methods)
    assert len({c.case_id for c in cases}) == len(cases)


def _cuda_here() -> bool:
    code = "from kernels import runtime\ntry:\n    runtime.init('cuda')\nexcept runtime.ArchUnavailableError:\n" \
           "    raise SystemExit(3)\n"
    return subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, timeout=120).returncode == 0


def test_gpu_benchmark_exits_3_without_a_device():
    if _cuda_here():
        pytest.skip("a CUDA device is present")
    r = subprocess.run([sys.executable, "benchmarks/gpu.py", "--run-m", "5"], cwd=REPO, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 3, r.stdout + r.stderr
    assert "Traceback" not in r.stderr and "CUDA" in (r.stdout + r.stderr)
