"""Several pantographs on one train (issue 15): the reference solver, the numpy twin and the
Taichi kernels with k heads, each with its own penalty contact, solved together."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from helpers import small_design

from sweep.catenary.mesh import build_mesh
from sweep.dynamics import DynamicsSettings
from sweep.dynamics.batch import CaseSpec, run_cases
from sweep.dynamics.reference import simulate
from sweep.pantograph import faiveley_cx, tune_uplift
from sweep.statics.tcud import solve_tcud
from sweep.stats.contact import lowpass_force
from sweep.dynamics.cases import UniformProfile, prepare_case
from sweep.irregularity.keypoints import keypoint_frame

S = DynamicsSettings(time_step_s=2e-3)


@pytest.fixture(scope="module")
def state():
    return solve_tcud(build_mesh(small_design(spans=(50.0,) * 4), 0.5))


def test_one_offset_is_the_single_pantograph_bitwise(state):
    p = tune_uplift(faiveley_cx(), 300.0)
    a = simulate(state, p, 300.0, 60.0, 70.0, S)
    b = simulate(state, p, 300.0, 60.0, 70.0, S, pantograph_offsets_m=(0.0,))
    for f in ("contact_force_N", "head_displacement_m", "contact_wire_uplift_m", "steady_arm_max_uplift_m"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    assert b.trailing == () and b.n_pantographs == 1


def test_two_heads_each_start_at_the_static_force(state):
    """Both heads press with the tuned static force at t = 0 (each its own z_p0); the
    trailing head's chainage is the leading one's less the offset, and it runs the whole
    stretch: the leading one runs on by the offset."""
    p = tune_uplift(faiveley_cx(), 300.0)
    o = simulate(state, p, 300.0, 80.0, 90.0, S, pantograph_offsets_m=(0.0, 40.0))
    assert o.n_pantographs == 2
    t = o.head(1)
    assert o.contact_force_N[0] == pytest.approx(o.static_contact_force_N, abs=1e-9)
    assert t.contact_force_N[0] == pytest.approx(o.static_contact_force_N, abs=1e-9)
    np.testing.assert_allclose(t.x_m, o.x_m - 40.0)
    assert t.x_m[0] == 40.0 and t.x_m[-1] == pytest.approx(90.0, abs=0.2)
    assert np.all(np.isfinite(t.contact_force_N)) and not np.array_equal(t.contact_force_N, o.contact_force_N)


@pytest.mark.parametrize("offsets, words", [
    ((10.0,), "the first 0"), ((0.0, 40.0, 20.0), "increasing"), ((0.0,) + tuple(range(1, 5)), "1 to 4"),
    ((0.0, 75.0), "outside the anchor"),
])
def test_bad_offsets_are_refused(state, offsets, words):
    p = tune_uplift(faiveley_cx(), 300.0)
    with pytest.raises(ValueError, match=words):
        simulate(state, p, 300.0, 60.0, 70.0, S, pantograph_offsets_m=offsets)


def test_one_offset_is_the_single_pantograph_twin_bitwise(state):
    p = tune_uplift(faiveley_cx(), 300.0)
    a = run_cases([CaseSpec("a", state, p, 300.0, 60.0, 80.0, None, S)], backend="numpy")[0].output
    b = run_cases([CaseSpec("b", state, p, 300.0, 60.0, 80.0, None, S, pantograph_offsets_m=(0.0,))],
                  backend="numpy")[0].output
    np.testing.assert_array_equal(a.contact_force_N, b.contact_force_N)


# Twin against the reference with two heads 40 m apart, per head, as the one-head bound
# (tests/test_kernels.py: filtered RMS <= 1 % of sigma).
def test_twin_matches_the_reference_for_each_head():
    st = solve_tcud(build_mesh(small_design(spans=(50.0,) * 5), 0.25))
    p = tune_uplift(faiveley_cx(), 300.0)
    spec = CaseSpec("two", st, p, 300.0, 60.0, 130.0, None, DynamicsSettings(), pantograph_offsets_m=(0.0, 40.0))
    tw, ref = (run_cases([spec], backend=b)[0] for b in ("numpy", "reference"))
    assert tw.ok and ref.ok, (tw.error, ref.error)
    for h in range(2):
        a, b = tw.output.head(h), ref.output.head(h)
        np.testing.assert_array_equal(a.x_m, b.x_m)
        m = (a.x_m >= 75.0) & (a.x_m <= 120.0)
        fa, fb = lowpass_force(a.contact_force_N, 1e-3), lowpass_force(b.contact_force_N, 1e-3)
        rms = np.sqrt(np.mean((fa - fb)[m] ** 2))
        print(h, rms, np.std(fb[m]))
        assert rms <= 0.01 * np.std(fb[m])


# --- the kernels ------------------------------------------------------------------------

KERNEL_RUN_M = (50.0, 100.0)  # on the three 50 m spans; the trailing heads start at 20 m


@pytest.fixture(scope="module")
def three_spans():
    design = small_design(spans=(50.0, 50.0, 50.0))
    ideal = solve_tcud(build_mesh(design, 0.5))
    kp = keypoint_frame(design)
    offsets = kp.assign(offset_m=0.004 * np.sin(2 * np.pi * kp["x_m"].to_numpy() / 37.0))
    tcud = prepare_case(design, offsets, "tcud", 0.5)[0]
    _, z_r = prepare_case(design, offsets, "rigid", 0.5, ideal_state=ideal)
    return ideal, tcud, z_r


def head_spec(state, name, offsets, speed_kmh=300.0, z_r=None, settings=None, run_m=KERNEL_RUN_M):
    p = tune_uplift(faiveley_cx(), speed_kmh)
    return CaseSpec(name, state, p, speed_kmh, *run_m, z_r, settings or DynamicsSettings(),
                    pantograph_offsets_m=offsets)


def heads_batch(three_spans):
    ideal, tcud, z_r = three_spans
    return [head_spec(ideal, "ideal-2", (0.0, 30.0)), head_spec(tcud, "tcud-2", (0.0, 25.0), 280.0),
            head_spec(ideal, "rigid-2", (0.0, 30.0), 320.0, z_r=z_r),
            head_spec(ideal, "ideal-3", (0.0, 20.0, 40.0), 300.0, run_m=(60.0, 100.0)), head_spec(ideal, "one", (0.0,))]


def histories(out):
    return [getattr(out.head(h), f) for h in range(out.n_pantographs) for f in FIELDS]


FIELDS = ("contact_force_N", "head_displacement_m", "contact_wire_uplift_m")

# Kernel vs twin with several heads: observed here (2026-12-15) forces within 2.7e-6 N (the
# trailing head of rigid-2; 1.5e-7 N and less in the other cases, every one of which loses
# contact on these short spans) and displacements within 1.3e-10 m, solve counts identical.
# The bounds are today's for the kernel against the twin off the mixed batch
# (tests/test_kernels.py, BRANCH_*): round-off decides where a slack iteration stops, and
# contact loss amplifies it.
HEADS_FORCE_BOUND_N = 5e-5
HEADS_DISPLACEMENT_BOUND_M = 2e-9


def test_kernels_match_the_twin_for_every_head(three_spans):
    """Two and three heads on ideal, tcud and rigid cases (and a one-head case) in one call:
    the kernels (one launch per number of heads) against the twin, head by head."""
    specs = heads_batch(three_spans)
    tk, tw = run_cases(specs, backend="taichi"), run_cases(specs, backend="numpy")
    worst_f = worst_u = 0.0
    for a, b in zip(tk, tw):
        assert a.ok and b.ok, (a.case_id, a.error, b.error)
        assert a.output.n_pantographs == b.output.n_pantographs == len(a.output.trailing) + 1
        for h in range(a.output.n_pantographs):
            x, y = a.output.head(h), b.output.head(h)
            np.testing.assert_array_equal(x.x_m, y.x_m)
            worst_f = max(worst_f, np.max(np.abs(x.contact_force_N - y.contact_force_N)))
            worst_u = max(worst_u, *(np.max(np.abs(getattr(x, f) - getattr(y, f))) for f in FIELDS[1:]))
        np.testing.assert_array_equal(a.output.solves, b.output.solves)
    assert worst_f < HEADS_FORCE_BOUND_N and worst_u < HEADS_DISPLACEMENT_BOUND_M


def test_several_heads_are_independent_of_their_batch_and_lanes(three_spans):
    """A two-head case alone, in a batch with other cases (one of them failing), and in a
    group of two lanes next to another two-head case: bit-identical histories; the failing
    case fails alone, with its step."""
    from sweep.dynamics.linearised import prepare_all, run_prepared_taichi

    specs = heads_batch(three_spans)
    bad = replace(specs[1], case_id="bad", settings=DynamicsSettings(max_displacement_m=1e-3))
    alone = run_prepared_taichi(prepare_all(specs[:1]), lanes=1)[0]
    mixed = run_prepared_taichi(prepare_all([bad] + specs), lanes=1)
    paired = run_prepared_taichi(prepare_all([specs[2], specs[0]]), lanes=2)[1]
    assert mixed[0][0] != 0 and mixed[0][2] is None
    assert all(code == 0 for code, _, _ in mixed[1:])
    for other in (mixed[1], paired):
        for x, y in zip(histories(alone[2]), histories(other[2])):
            np.testing.assert_array_equal(x, y)


def test_the_trailing_head_meets_the_rigid_irregularity_at_its_own_chainage(three_spans):
    """rigid applies z_r at each head: with a 2 mm bump in z_r between 25 and 35 m, which
    only the trailing head passes (it runs 20..100 m, the leading one 50..130 m), the
    histories equal the run without z_r bit for bit until the trailing head reaches it."""
    ideal, _, _ = three_spans
    x = np.arange(0.0, 150.05, 0.1)
    bump = UniformProfile(0.0, 0.1, np.where((x > 25.0) & (x < 35.0), 0.002, 0.0))
    a, b = (run_cases([head_spec(ideal, "s", (0.0, 30.0), z_r=z)], backend="taichi")[0].output
            for z in (None, bump))
    k = int(np.argmax(a.head(1).x_m > 25.0))  # the first step on the bump
    assert a.x_m[0] > 35.0 and k > 10
    for h in range(2):
        np.testing.assert_array_equal(a.head(h).contact_force_N[:k], b.head(h).contact_force_N[:k])
    assert not np.array_equal(a.head(1).contact_force_N[k:], b.head(1).contact_force_N[k:])
