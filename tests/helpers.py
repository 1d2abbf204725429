"""Small catenary designs shared by the tests."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from sweep.catenary.design import (
    CatenaryDesign,
    DropperProperties,
    SteadyArmProperties,
    WireProperties,
    dropper_layout,
)


def small_design(
    spans=(50.0, 50.0),
    presag_ratio=0.001,
    stagger_m=0.3,
    dropper_EA_N=1.0e6,
    tensioned_end="start",
) -> CatenaryDesign:
    """A short simple catenary with the paper's wires (a few spans)."""
    spans = tuple(float(s) for s in spans)
    return CatenaryDesign(
        name="test",
        span_lengths_m=spans,
        dropper_positions_m=tuple(dropper_layout(s, 5.0, 10.0) for s in spans),
        encumbrance_m=1.6,
        contact_height_m=5.3,
        presag_mid_span_m=tuple(presag_ratio * s for s in spans),
        stagger_m=stagger_m,
        messenger_stagger_m=stagger_m,
        contact=WireProperties(1.08, 1.44e7, 27000.0),
        messenger=WireProperties(1.07, 1.2e7, 21000.0),
        dropper=DropperProperties(0.089, 0.165, 0.195, axial_stiffness_N=dropper_EA_N),
        steady_arm=SteadyArmProperties(1.2, 0.85),
        tensioned_end=tensioned_end,
    )


def write(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` (parents created); returns the path."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def run_tables(out: Path) -> dict[str, pd.DataFrame]:
    """The three tables and the time series of a `pantosweep run` output, in a canonical
    order, without wall_s."""
    ts = pd.read_parquet(out / "timeseries")
    ts = ts.assign(method=ts["method"].astype(str), speed_kmh=ts["speed_kmh"].astype(str))
    return {
        "cases": pd.read_parquet(out / "cases.parquet").drop(columns="wall_s"),
        "psd": pd.read_parquet(out / "psd.parquet").sort_values(["case_id", "frequency_per_m"], ignore_index=True),
        "comparison": pd.read_parquet(out / "comparison.parquet"),
        "timeseries": ts.sort_values(["case_id", "t_s"], ignore_index=True)[sorted(ts.columns)],
    }


def assert_same_tables(a: Path, b: Path) -> None:
    """Two run outputs have exactly equal tables (wall_s aside)."""
    ta, tb = run_tables(a), run_tables(b)
    for name in ta:
        pd.testing.assert_frame_equal(ta[name], tb[name], check_exact=True, obj=name)


RECORD = (Path(__file__).resolve().parents[1] / "data" / "synthetic_contact_wire_record.csv").as_posix()


def tiny_scenario(speeds=(250, 300), methods=("ideal", "tcud", "rigid"), extra: str = "", record: str = RECORD,
                  batch_cases: int = 16, irregularity: str = "", window_m: str = "[45, 70]", sweep: str = "") -> str:
    """A scenario whose dynamics runs take a fraction of a second (numpy backend, 3 spans of
    the paper's catenary, 1 m elements, 2 ms steps, the given record): ``irregularity``
    lines go into ``[irregularity]``, ``sweep`` lines into ``[sweep]``, ``extra`` lines at
    the end (``[output]``, or tables such as ``[defects.NAME]``)."""
    return f"""
[catenary]
preset = "paper"
n_spans = 3                      # supports at 0, 50, 105, 153 m
[mesh]
contact_element_m = 1.0
[irregularity]
source = "record"
record = "{record}"
{irregularity}
[sweep]
speeds_kmh = {list(speeds)}
methods = {list(methods)}
{sweep}
[dynamics]
backend = "numpy"
time_step_s = 0.002
batch_cases = {batch_cases}
[analysis]
window_m = {window_m}              # [45, 70] holds the steady arm at 50 m
lead_m = 15
[output]
timeseries_decimation = 2
{extra}
"""


# The reference run of `test_cli_run` and `test_run_reliability` (`full_run` in conftest.py):
# 4 speeds x 3 methods, one case per batch: parts arrive one by one (the kill test needs that).
SPEEDS = (240, 260, 280, 300)

# The kernel tests' cases (`spec`): the run and, within it, the window of the statistics.
RUN_M = (20.0, 120.0)
WINDOW_M = (40.0, 110.0)

# A sample of the pantograph's inputs only (the head's mass, relative, and the contact
# stiffness): cases that share one static state (tests/test_run_dask.py,
# benchmarks/study_planning.py).
PANTOGRAPH_SAMPLE = """
[sweep.sample]
design = "{design}"
n = {n}
seed = {seed}
[sweep.sample.parameters."pantograph.mass_kg[0]"]
distribution = "uniform"
low = 0.9
high = 1.1
relative = true
[sweep.sample.parameters."dynamics.contact_stiffness_N_m"]
distribution = "uniform"
low = 40000
high = 60000
"""


def pantograph_sample(design: str = "sobol", n: int = 4, seed: int = 3, extra: str = "") -> str:
    """`PANTOGRAPH_SAMPLE` with ``extra`` lines in its [sweep.sample] table (a precision target)."""
    return PANTOGRAPH_SAMPLE.format(design=design, n=n, seed=seed).replace(f"seed = {seed}\n", f"seed = {seed}\n{extra}\n", 1)

FIELDS = ("contact_force_N", "head_displacement_m", "contact_wire_uplift_m", "steady_arm_max_uplift_m")

# Kernel vs twin on the mixed batch, about 10x what is observed here (2026-12-15): forces
# 9.7e-8 N (slack tolerance 1e-7 N) and 1.3e-7 N (1e-9 N), displacements 6.5e-12 m, solve
# counts identical at every step.
TWIN_FORCE_BOUND_N = 1e-6
TWIN_DISPLACEMENT_BOUND_M = 1e-10
TWIN_SOLVES_DIFFERING_MAX = 0.01  # share of steps whose solve counts may differ

# Linearised model against the reference solver: RMS of the force difference, a share of
# the reference's standard deviation.
REF_RMS_OF_SIGMA = 0.01


def spec(state, speed_kmh=300.0, name="c", pantograph=None, z_r=None, **settings):
    """A `CaseSpec` over ``RUN_M`` with the tuned ``pantograph`` (default Faiveley CX)."""
    from sweep.dynamics.batch import CaseSpec
    from sweep.pantograph import faiveley_cx, tune_uplift

    p = tune_uplift(pantograph or faiveley_cx(), speed_kmh)
    return CaseSpec(name, state, p, speed_kmh, *RUN_M, z_r, settings_of(**settings))


def settings_of(**kw):
    """DynamicsSettings with ``kw`` (the `LinearisedSettings` names routed there)."""
    from dataclasses import fields

    from sweep.dynamics import DynamicsSettings, LinearisedSettings

    lin = {k: kw.pop(k) for k in list(kw) if k in {f.name for f in fields(LinearisedSettings)}}
    return DynamicsSettings(**kw, linearised=LinearisedSettings(**lin))
