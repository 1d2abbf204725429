"""As-built dropper positions (``irregularity.dropper_position_std_m``,
docs/model.md#as-built-dropper-positions): bitwise nothing changes at 0; at σ > 0 the draws
are seeded per (seed, k), keep order and clearance, are truncated at ±3σ with the right
spread, TCUD meets the targets at the moved droppers, every method of a realisation runs on
its as-built design, and a σ the catenary cannot take is one line, exit 2."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pyarrow.parquet as pq
import pytest

from helpers import assert_same_tables, small_design, tiny_scenario, write
from sweep.cli.app import run
from sweep.irregularity.as_built import (
    MIN_CLEARANCE_M,
    TRUNCATED_STD_FACTOR,
    as_built_positions,
    largest_std_m,
    std_problem,
)
from sweep.irregularity.config import IrregularityConfig

STOCHASTIC = 'source = "stochastic"\nn_realisations = {n}\nseed = 5'


def _scenario(tmp_path, name="s.toml", sigma=None, n=2, speeds=(250,), methods=("ideal", "tcud", "rigid"),
              batch_cases=16):
    text = tiny_scenario(speeds, methods, batch_cases=batch_cases).replace('source = "record"',
                                                                           STOCHASTIC.format(n=n))
    if sigma is not None:
        text = text.replace("seed = 5", f"seed = 5\ndropper_position_std_m = {sigma}")
    return write(tmp_path / name, text)


def _plan(path):
    from sweep.study.plan import build_plan
    from sweep.scenario import load_scenario

    return build_plan(load_scenario(path))


def _meta(path):
    return json.loads(pq.read_schema(path).metadata[b"pantosweep"])


def _chainages(design, positions):
    starts = design.support_x_m
    return np.concatenate([starts[s] + np.asarray(p) for s, p in enumerate(positions)])


# --- sigma = 0: bitwise as without the key ------------------------------------------------------

def test_zero_std_is_bitwise_the_run_without_the_key(tmp_path):
    """Two realisations x ideal/tcud/rigid (ideal shared over the realisations): the key at 0
    gives exactly the tables (case ids, compute sharing and values), the fingerprint and the
    settings / irregularity provenance of the file without it; the key is not in the dump."""
    from sweep.run.driver import run_sweep

    without, with_zero = _scenario(tmp_path, "a.toml"), _scenario(tmp_path, "b.toml", sigma=0.0)
    assert "dropper_position_std_m" not in IrregularityConfig(dropper_position_std_m=0.0).model_dump()
    assert IrregularityConfig(dropper_position_std_m=0.1).model_dump()["dropper_position_std_m"] == 0.1
    pa, pb = _plan(without), _plan(with_zero)
    assert pa.fingerprint == pb.fingerprint and pa.irregularity_dict() == pb.irregularity_dict()
    assert pb.realisation_design(1) is pb.design and pb.as_built_positions(1) is None
    sa, sb = run_sweep(without, tmp_path / "a"), run_sweep(with_zero, tmp_path / "b")
    assert (sa.n_cases, sa.n_computed) == (sb.n_cases, sb.n_computed) == (6, 5)  # ideal shared
    assert_same_tables(tmp_path / "a", tmp_path / "b")
    ma, mb = _meta(tmp_path / "a" / "cases.parquet"), _meta(tmp_path / "b" / "cases.parquet")
    for key in ("fingerprint", "settings", "irregularity", "defect_sets", "n_realisations"):
        assert ma[key] == mb[key], key
    assert "as_built_droppers_m" not in mb


# --- the draws --------------------------------------------------------------------------------

def test_positions_are_seeded_per_realisation(tmp_path):
    """Realisation k's positions depend on (seed, k) only: the same when drawn again, in any
    order and whatever the number of realisations; other k or seed, other positions. The
    irregularity's own draws are the same numbers with and without the key."""
    from sweep.run.profiles import realisation_profiles

    d = small_design((50.0, 55.0, 48.0))
    a = [as_built_positions(d, 0.1, 3, k) for k in range(4)]
    assert [as_built_positions(d, 0.1, 3, k) for k in reversed(range(4))] == a[::-1]
    assert len(set(a)) == 4 and as_built_positions(d, 0.1, 4, 0) != a[0]
    assert as_built_positions(d, 0.0, 3, 0) == d.dropper_positions_m

    two, five = _plan(_scenario(tmp_path, "two.toml", 0.05, n=2)), _plan(_scenario(tmp_path, "five.toml", 0.05, n=5))
    assert [five.as_built_positions(k) for k in (1, 0)] == [two.as_built_positions(k) for k in (1, 0)]
    assert two.as_built_positions(0) != two.as_built_positions(1) != two.design.dropper_positions_m
    off = _plan(_scenario(tmp_path, "off.toml", None, n=2))
    on, plain = realisation_profiles(two, {0, 1}), realisation_profiles(off, {0, 1})
    for k in (0, 1):
        np.testing.assert_array_equal(on[k].filtered.z_m, plain[k].filtered.z_m)
        assert not np.array_equal(on[k].keypoints.x_m, plain[k].keypoints.x_m)


def test_order_clearance_and_truncation():
    """At the largest σ the catenary takes (where the clearance is tightest) and over many
    realisations: every dropper stays in its span, in order, at least MIN_CLEARANCE_M from
    its neighbours and the supports, and within ±3σ of its design position; a larger σ is
    refused."""
    d = small_design((50.0, 55.0, 48.0))
    sigma = largest_std_m(d)
    assert std_problem(d, sigma) is None and std_problem(d, 1.001 * sigma) is not None
    design_x = _chainages(d, d.dropper_positions_m)
    span = d.dropper_table()["span"]
    worst_gap, worst_dev = np.inf, 0.0
    for k in range(2000):
        pos = as_built_positions(d, sigma, 11, k)
        assert [len(p) for p in pos] == [len(p) for p in d.dropper_positions_m]
        for L, p in zip(d.span_lengths_m, pos):
            edges = np.concatenate([[0.0], p, [L]])
            gaps = np.diff(edges)
            worst_gap = min(worst_gap, gaps.min())
        worst_dev = max(worst_dev, np.abs(_chainages(d, pos) - design_x).max())
    assert worst_gap >= MIN_CLEARANCE_M - 1e-12
    assert worst_dev <= 3.0 * sigma + 1e-12
    assert worst_dev > 2.9 * sigma  # the tails are drawn (P(|z| > 2.9) ~ 1e-3 per dropper)
    assert np.all(np.diff(span) >= 0)


def test_spread_is_the_truncated_gaussian():
    """δ/σ over 20000 realisations x 15 droppers (N = 3e5): mean 0 and standard deviation
    TRUNCATED_STD_FACTOR (0.9866; the untruncated 1 would fail) within 4 standard errors of
    the estimate (mean: s / sqrt(N) = 0.0018; std: s sqrt((kurtosis - 1) / (4 N)) = 0.0012,
    kurtosis 2.92 of the ±3-truncated normal); neighbouring droppers uncorrelated within
    4 / sqrt(N)."""
    d = small_design((50.0, 55.0, 48.0))
    sigma = 0.05
    design_x = _chainages(d, d.dropper_positions_m)
    z = np.array([(_chainages(d, as_built_positions(d, sigma, 2, k)) - design_x) / sigma for k in range(20000)])
    n = z.size
    assert abs(z.mean()) < 4 * TRUNCATED_STD_FACTOR / np.sqrt(n)
    se_std = TRUNCATED_STD_FACTOR * np.sqrt((2.92 - 1.0) / (4 * n))
    assert abs(z.std() - TRUNCATED_STD_FACTOR) < 4 * se_std
    assert abs(z.std() - 1.0) > 4 * se_std
    assert np.abs(z).max() <= 3.0
    r = np.corrcoef(z[:, :-1].ravel(), z[:, 1:].ravel())[0, 1]
    assert abs(r) < 4 / np.sqrt(n)


# --- the run ----------------------------------------------------------------------------------

def _batches(plan):
    from sweep.run.cases import expand_cases, make_batches, run_context
    from sweep.run.profiles import realisation_profiles

    cases = [c for c in expand_cases(plan) if c.computed]
    profiles = realisation_profiles(plan, {c.realisation for c in cases if c.needs_offsets})
    return cases, profiles, make_batches(plan, run_context(plan, "cpu"), cases, profiles)


def test_every_method_runs_on_its_realisations_as_built_design(tmp_path):
    """Two realisations x ideal/tcud/rigid at σ = 0.05 m: every case is computed (ideal too),
    every batch holds one realisation and carries its as-built design, and the static state
    it solves has its mesh's droppers at the drawn chainages; the key points the targets
    are sampled at are the as-built ones."""
    from sweep.run.worker import static_state

    plan = _plan(_scenario(tmp_path, sigma=0.05, speeds=(250, 300)))
    cases, profiles, batches = _batches(plan)
    assert len(cases) == 12 and all(c.compute_id == c.case_id for c in cases)
    by_id = {c.case_id: c for c in cases}
    seen = set()
    for b in batches:
        (k,) = {by_id[t.case_id].realisation for t in b.tasks}
        drawn = plan.realisation_design(k)
        assert b.context.design.dropper_positions_m == plan.as_built_positions(k) == drawn.dropper_positions_m
        state = static_state(b.context, b.geometry_id, b.geometry_offsets, b.defects)
        np.testing.assert_allclose(state.mesh.dropper_x_m, _chainages(plan.design, drawn.dropper_positions_m),
                                   rtol=0, atol=1e-9)
        assert not np.allclose(state.mesh.dropper_x_m, plan.design.dropper_table()["x_m"], rtol=0, atol=1e-6)
        seen |= {(by_id[t.case_id].method, k) for t in b.tasks}
    assert seen == {(m, k) for m in plan.methods for k in (0, 1)}
    for k in (0, 1):
        np.testing.assert_array_equal(profiles[k].keypoints.x_m, plan.realisation_design(k).keypoints()["x_m"])
    # ideal and rigid of a realisation share its static state; the realisations do not
    geo = {(c.method, c.realisation): c.geometry_id for c in cases}
    assert geo[("ideal", 0)] == geo[("rigid", 0)] != geo[("ideal", 1)] == geo[("rigid", 1)]
    assert len({b.geometry_id for b in batches}) == 4


def test_tcud_meets_the_targets_at_the_moved_droppers(tmp_path):
    """The tcud static state of each realisation, checked by a forward solve from the TCUD
    shape lowered by 2 cm: the contact-wire height at every as-built key point is the design
    height there plus the irregularity sampled there (the filtered profile at that chainage),
    within statics.target_tolerance_m."""
    from sweep.statics.forward import solve_static
    from sweep.statics.shape import CHECK_DROP_M
    from sweep.run.worker import static_state

    path = _scenario(tmp_path, sigma=0.05, methods=("tcud",))
    plan = _plan(path)
    tol = plan.scenario.statics.target_tolerance_m
    _, profiles, batches = _batches(plan)
    assert len(batches) == 2
    for b in batches:
        state = static_state(b.context, b.geometry_id, b.geometry_offsets, b.defects)
        mesh = state.mesh
        X = state.X_m.copy()
        X[mesh.forward_free[:, 2], 2] -= CHECK_DROP_M
        check = solve_static(mesh, state.l0_cable_m, state.l0_dropper_m, X_start_m=X,
                             dropper_released=state.dropper_released, tolerance_N=1e-7)
        k = next(k for k in profiles if plan.realisation_design(k) is b.context.design)
        kp = plan.realisation_design(k).keypoints()
        nodes = np.concatenate([mesh.dropper_nodes[:, 1], mesh.steady_arm_nodes])
        nodes = nodes[np.argsort(mesh.x0_m[nodes, 0], kind="stable")]
        x, z = mesh.x0_m[nodes, 0], check.X_m[nodes, 2]  # the key points' chainages, the checked heights
        np.testing.assert_allclose(x, kp["x_m"], rtol=0, atol=1e-9)
        target = mesh.design.design_height_m(x) + profiles[k].filtered(x)
        assert np.max(np.abs(z - target)) <= tol


def test_ideal_cases_of_realisations_differ_and_provenance_lists_positions(tmp_path):
    """At σ = 0.05 m the ideal cases of two realisations are two computations with their
    own ids and different results; the tables' provenance lists every realisation's
    positions; the plan says so."""
    from sweep.run.driver import run_sweep

    path = _scenario(tmp_path, sigma=0.05, methods=("ideal",))
    s = run_sweep(path, tmp_path / "out")
    assert (s.n_cases, s.n_computed, s.n_static_states) == (2, 2, 2)
    import pandas as pd

    t = pd.read_parquet(tmp_path / "out" / "cases.parquet").sort_values("realisation")
    assert t["case_id"].nunique() == 2 and t["std_N"].nunique() == 2
    plan = _plan(path)
    meta = _meta(tmp_path / "out" / "cases.parquet")
    assert meta["as_built_droppers_m"] == {str(k): [list(p) for p in plan.as_built_positions(k)] for k in (0, 1)}
    assert meta["irregularity"]["config"]["dropper_position_std_m"] == 0.05


def test_as_built_keypoints_in_the_record_and_shape(tmp_path):
    """A record (one realisation, 0) draws its positions from irregularity.seed: its key
    points, the TCUD targets of `keypoint_targets`, are at realisation 0's as-built
    droppers."""
    from sweep.irregularity.pipeline import keypoint_targets, realisation_design
    from sweep.scenario import load_scenario

    text = tiny_scenario().replace('source = "record"', 'source = "record"\nseed = 8\ndropper_position_std_m = 0.1')
    scn = load_scenario(write(tmp_path / "r.toml", text))
    kp = keypoint_targets(scn.catenary, scn.irregularity, scn.base_dir)
    built = realisation_design(scn.catenary, scn.irregularity, 0)
    assert built.dropper_positions_m == as_built_positions(scn.catenary, 0.1, 8, 0)
    np.testing.assert_array_equal(kp["x_m"].to_numpy(), built.keypoints()["x_m"])
    assert _plan(tmp_path / "r.toml").as_built_positions(0) == built.dropper_positions_m


def test_impossible_std_is_one_line_exit_2(tmp_path, capsys):
    """A σ whose 3σ exceeds a dropper's room, a design whose droppers are already closer than
    the clearance, and a negative σ: each one line naming the key, exit 2."""
    big = _scenario(tmp_path, "big.toml", sigma=1.5)
    assert run(["plan", str(big), "--no-calibrate"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "irregularity.dropper_position_std_m = 1.5: expected a standard deviation of at most 1.41667 m" in err
    assert "dropper 1 of span 2" in err

    near = tiny_scenario().replace('n_spans = 3', 'n_spans = 3\ndropper_positions_m = [[5, 5.4, 45], [5, 50], '
                                   '[5, 43]]').replace('source = "record"', 'source = "record"\n'
                                                                            'dropper_position_std_m = 0.01')
    assert run(["plan", str(write(tmp_path / "near.toml", near)), "--no-calibrate"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no standard deviation > 0 fits this catenary" in err

    neg = _scenario(tmp_path, "neg.toml", sigma=-0.1)
    assert run(["plan", str(neg), "--no-calibrate"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "irregularity.dropper_position_std_m = -0.1" in err


def test_defects_follow_their_dropper(tmp_path):
    """A dropper named by span and number keeps its identity: the as-built design has the
    design's droppers per span, in order, so its index is the same and its chainage the
    moved one."""
    from sweep.defects.model import Defect, dropper_index, location_m

    d = small_design((50.0, 55.0, 48.0))
    built = replace(d, dropper_positions_m=as_built_positions(d, 0.2, 1, 0))
    defect = Defect("dropper_broken", span=2, dropper=3)
    assert dropper_index(built, 2, 3) == dropper_index(d, 2, 3)
    assert location_m(built, defect) == pytest.approx(d.support_x_m[1] + built.dropper_positions_m[1][2])
    assert location_m(built, defect) != location_m(d, defect)
