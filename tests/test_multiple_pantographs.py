"""Several pantographs on one train (issue 15, in progress): the reference solver so far."""

from __future__ import annotations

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


def test_the_kernels_refuse_several_pantographs_clearly(state):
    p = tune_uplift(faiveley_cx(), 300.0)
    spec = CaseSpec("two", state, p, 300.0, 80.0, 90.0, None, S, pantograph_offsets_m=(0.0, 40.0))
    r = run_cases([spec], backend="taichi")[0]
    assert r.status == "failed" and "not yet the taichi kernels" in r.error
    assert run_cases([spec], backend="numpy")[0].ok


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
