"""The previous method's z_r (docs/model.md#rigid-method): the whole filtered irregularity profile, or the
key points joined (``irregularity.rigid_profile``), through the sweep's own path (record ->
pipeline -> `sweep.run.profiles` -> batches -> numpy backend).

- A record that is linear in chainage passes the filter unchanged, so both variants give
  the same z_r and the same rigid forces, to round-off.
- A record whose filtered content vanishes at every dropper and steady arm leaves the TCUD
  targets at the nominal heights (tcud = ideal to round-off) but moves the rigid forces.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from helpers import tiny_scenario, write

from sweep.irregularity.pipeline import Window, process_irregularity
from sweep.irregularity.records import uniform_grid
from sweep.run.cases import expand_cases, make_batches, run_context
from sweep.study.plan import build_plan
from sweep.run.profiles import realisation_profiles
from sweep.run.worker import run_batch
from sweep.scenario import load_scenario


def scenario(record: Path, rigid_profile: str) -> str:
    return tiny_scenario((300,), record=record.as_posix(), irregularity=f'rigid_profile = "{rigid_profile}"',
                         window_m="[45, 100]", extra="timeseries = false")


def write_record(path: Path, x_m: np.ndarray, irregularity_m: np.ndarray) -> Path:
    pd.DataFrame({"chainage_m": x_m, "irregularity_m": irregularity_m}).to_parquet(path)
    return path


def scenario_for(tmp_path: Path, record: Path, rigid_profile: str):
    return load_scenario(write(tmp_path / f"{rigid_profile}.toml", scenario(record, rigid_profile)))


def plan_for(tmp_path: Path, record: Path, rigid_profile: str):
    return build_plan(scenario_for(tmp_path, record, rigid_profile))


def run_plan(plan) -> dict[str, object]:
    """Every case of the plan through the worker: method -> CaseOutcome."""
    cases = [c for c in expand_cases(plan) if c.computed]
    profiles = realisation_profiles(plan, {c.realisation for c in cases if c.needs_offsets})
    out = {}
    for b in make_batches(plan, run_context(plan, "cpu"), cases, profiles):
        for c, o in zip(b.tasks, run_batch(b)):
            assert o.status == "ok", o.error
            out[c.method] = o
    return out


def grid(scn) -> np.ndarray:
    """The pipeline's window grid: the section plus the margins."""
    cfg = scn.irregularity
    return uniform_grid(-cfg.margin_m, scn.catenary.length_m + cfg.margin_m, cfg.grid_step_m)


def test_linear_record_gives_both_rigid_variants_alike(tmp_path):
    """z = 2 mm + 10 µm/m x: the zero-phase filter (odd edge padding) passes a straight
    line, so the filtered profile and the key points joined agree to 1e-15 m along the run,
    and the rigid forces of the two variants to 1e-7 N (the slack-dropper iteration's
    tolerance: 1e-15 m of z_r is 5e-11 N of contact force; observed 3e-9 N)."""
    x = grid(scenario_for(tmp_path, tmp_path / "linear.parquet", "filtered"))
    write_record(tmp_path / "linear.parquet", x, 2e-3 + 1e-5 * x)
    plan_f = plan_for(tmp_path, tmp_path / "linear.parquet", "filtered")
    plan_k = plan_for(tmp_path, tmp_path / "linear.parquet", "keypoints")
    prof = realisation_profiles(plan_f, {0})[0]
    xs = np.linspace(plan_f.start_x_m, plan_f.end_x_m, 2001)
    np.testing.assert_allclose(prof.filtered(xs), 2e-3 + 1e-5 * xs, rtol=0, atol=1e-15)
    np.testing.assert_allclose(prof.keypoints(xs), prof.filtered(xs), rtol=0, atol=1e-15)
    a = run_plan(plan_f)["rigid"].stats[0]
    b = run_plan(plan_k)["rigid"].stats[0]
    for q in ("mean_N", "std_N", "max_N", "min_N"):
        assert a[q] == pytest.approx(b[q], abs=1e-7)


def test_content_between_key_points_moves_rigid_only(tmp_path):
    """A record built so that its *filtered* irregularity is zero at every key point (a
    0.1 1/m wave minus the combination of bumps at the key points that cancels it there,
    solved through the pipeline itself, which is linear): the TCUD targets are the nominal
    heights, so tcud equals ideal to 1e-6 N, while the rigid method (filtered profile) sees
    about 2 mm of irregularity between the key points and its sigma moves by more than
    1 N. The key-point variant of rigid sees nothing either."""
    scn = scenario_for(tmp_path, tmp_path / "between.parquet", "filtered")
    design, cfg = scn.catenary, scn.irregularity
    x = grid(scn)

    def keypoints_of(raw):
        return process_irregularity(design, cfg, Window(x, raw)).keypoints["offset_m"].to_numpy()

    base = 2e-3 * np.sin(2 * np.pi * 0.1 * x)
    kx = design.keypoints()["x_m"]
    bumps = np.exp(-0.5 * ((x[:, None] - kx[None, :]) / 2.0) ** 2)  # one 2 m Gaussian per key point
    a = np.column_stack([keypoints_of(bumps[:, j]) for j in range(kx.size)])
    raw = base - bumps @ np.linalg.solve(a, keypoints_of(base))
    write_record(tmp_path / "between.parquet", x, raw)
    plan = build_plan(scn)

    prof = realisation_profiles(plan, {0})[0]
    assert np.max(np.abs(prof.keypoints.z_m)) < 1e-15
    inside = (prof.filtered.x_m > plan.start_x_m) & (prof.filtered.x_m < plan.end_x_m)
    assert np.max(np.abs(prof.filtered.z_m[inside])) > 1e-3  # the content the key points miss

    res = run_plan(plan)
    ideal, tcud, rigid = (res[m].stats[0] for m in ("ideal", "tcud", "rigid"))
    for q in ("mean_N", "std_N", "max_N", "min_N"):
        assert tcud[q] == pytest.approx(ideal[q], abs=1e-6)
    assert abs(rigid["std_N"] - ideal["std_N"]) > 1.0
    keypoints_rigid = run_plan(plan_for(tmp_path, tmp_path / "between.parquet", "keypoints"))["rigid"].stats[0]
    assert keypoints_rigid["std_N"] == pytest.approx(ideal["std_N"], abs=1e-6)
