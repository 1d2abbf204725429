"""The linearised model's second-order cable force (`cable_remainder`) and its window; its
factors in line order and the local solves (`LinearCatenary.local_solve`)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.sparse as sp
from helpers import small_design

from sweep.catenary.mesh import build_mesh
from sweep.dynamics import DynamicsSettings, linear_model
from sweep.dynamics.linear_model import (LOCAL_REL_ERROR, build_linear_catenary, cable_remainder, correction_window,
                                         local_windows, remainder_window, row_chainage_m)
from sweep.errors import ConvergenceError
from sweep.statics.tcud import solve_tcud


@pytest.fixture(scope="module")
def cat():
    return build_linear_catenary(solve_tcud(build_mesh(small_design(spans=(50.0, 50.0, 50.0)), 0.5)),
                                 DynamicsSettings())


def _uplift(cat, centre_m, width_m, amp_m):
    """A smooth vertical bump of the whole catenary around ``centre_m`` (x increments too)."""
    x = cat.state.X_m[:, 0]
    bump = amp_m * np.exp(-(((x - centre_m) / width_m) ** 2))
    u3 = np.stack([0.1 * bump, np.zeros_like(x), bump], 1).ravel()
    free = cat.dof_of >= 0
    u = np.zeros(cat.n)
    u[cat.dof_of[free]] = u3[free]
    return u


def test_remainder_is_second_order(cat):
    """f(d0 + du) - f(d0) - K du: no zeroth or first order part, so halving u quarters it
    (the ratio tends to 4 as u -> 0; the third-order part moves it a little)."""
    u = _uplift(cat, 75.0, 10.0, 0.05)
    r = [np.linalg.norm(cable_remainder(cat, u * s)) for s in (1.0, 0.5, 0.25)]
    assert r[0] > 0
    assert 3.9 < r[0] / r[1] < 4.1 and 3.95 < r[1] / r[2] < 4.05
    assert np.max(np.abs(cable_remainder(cat, 0 * u))) < 1e-9


def test_window_is_the_elements_near_the_head(cat):
    x = np.array([30.0, 75.0, 140.0])
    lo, hi = remainder_window(cat, x, 12.0)
    mid = cat.cable_x_m
    assert np.all(np.diff(mid) >= 0)
    for xi, a, b in zip(x, lo, hi):
        inside = np.flatnonzero(np.abs(mid - xi) <= 12.0)
        assert (a, b) == (inside[0], inside[-1] + 1)
    lo, hi = remainder_window(cat, x, math.inf)
    assert np.all(lo == 0) and np.all(hi == len(mid))


def test_windowed_remainder_equals_full_when_the_motion_is_inside(cat):
    """Elements that do not move carry no second-order force, so a window that holds the
    moving part gives the full remainder; a window that cuts it does not."""
    u = _uplift(cat, 75.0, 3.0, 0.05)  # negligible beyond ~15 m from 75 m
    full = cable_remainder(cat, u)
    lo, hi = remainder_window(cat, np.array([75.0]), 30.0)
    np.testing.assert_allclose(cable_remainder(cat, u, int(lo[0]), int(hi[0])), full, atol=1e-9 * np.abs(full).max())
    lo, hi = remainder_window(cat, np.array([75.0]), 2.0)
    assert np.abs(cable_remainder(cat, u, int(lo[0]), int(hi[0])) - full).max() > 0.1 * np.abs(full).max()


@pytest.mark.parametrize("bad", [0.0, -5.0, math.nan])
def test_window_must_be_positive(cat, bad):
    with pytest.raises(ValueError, match="geometric_window_m"):
        remainder_window(cat, np.array([75.0]), bad)


# --- the factors in line order and the local solves ---------------------------------------

def _S(cat):
    co = cat.coefficients
    return (cat.K + co.a1 * cat.beta_s * cat.K_damp
            + sp.diags(cat.mass_kg * (co.a0 + co.a1 * cat.alpha_1_s))).tocsr()


def test_factors_are_in_line_order_and_solve(cat):
    """The DOFs, and so the factor rows, run along the line (chainage sorted), the factors
    are banded and ``solve`` solves S x = b."""
    x_row = row_chainage_m(cat)
    assert np.all(np.diff(x_row) >= 0)
    assert np.array_equal(cat.lu.perm_r, np.arange(cat.n)) and np.array_equal(cat.lu.perm_c, np.arange(cat.n))
    assert 0 < cat.bandwidth < cat.n // 10
    b = np.random.default_rng(3).normal(size=cat.n)
    x = cat.solve(b)
    assert np.max(np.abs(_S(cat) @ x - b)) <= 1e-12 * np.max(np.abs(b))


def _loads(cat):
    """(name, right-hand side, window) of every contact-wire node's e_i and dropper's g."""
    for j, d in enumerate(cat.cw_dof):
        if d >= 0:
            yield f"cw {j}", np.eye(1, cat.n, d)[0], cat.cw_window[j]
    for j in range(len(cat.dropper_dof)):
        g = np.zeros(cat.n)
        ok = cat.dropper_dof[j] >= 0
        g[cat.dropper_dof[j][ok]] = cat.dropper_g[j][ok]
        yield f"dropper {j}", g, cat.dropper_window[j]


@pytest.mark.parametrize("time_step_s, most_m", [(1e-3, 60.0), (2e-3, 100.0)])
def test_local_solves_meet_their_bound_at_every_load(time_step_s, most_m):
    """Windows grown from a 5 m half-width (too short: the check makes them grow) bound
    the truncation of every contact-wire node's and every dropper's local solve, not only
    the probes' that chose the width, at two time steps (a longer one decays more slowly:
    57 and 85 m here); the full probe set (every node and dropper) chooses the same
    half-width as the default probes; the windows are shorter than the line, and the local
    solve is zero outside its window."""
    cat = build_linear_catenary(solve_tcud(build_mesh(small_design(spans=(50.0, 50.0, 50.0)), 0.5)),
                                DynamicsSettings(time_step_s=time_step_s))
    full_m = local_windows(cat, half_width_m=5.0, probe_stride=(1, 1)).local_half_width_m
    cat = local_windows(cat, half_width_m=5.0)  # the default probes (the full set under --full-probes)
    assert cat.local_half_width_m == full_m
    assert 5.0 < cat.local_half_width_m < most_m
    short = 0
    for name, b, (lo, first, hi) in _loads(cat):
        full, loc = cat.solve(b), cat.local_solve(b, (lo, first, hi))
        assert np.max(np.abs(loc - full)) <= LOCAL_REL_ERROR * np.max(np.abs(full)), name
        assert lo <= first < hi
        outside = np.ones(cat.n, bool)
        outside[lo:hi] = False
        assert not np.any(loc[outside]), name
        short += hi - lo < cat.n
    assert short > 0


def test_local_windows_fail_loudly_where_the_bound_cannot_be_met(monkeypatch):
    """A bound that no window meets (0: even the whole line's local solve differs from
    SuperLU's by round-off) raises, naming the largest window, the error reached and the
    bound, instead of returning the whole line's windows unchecked."""
    cat = build_linear_catenary(solve_tcud(build_mesh(small_design(spans=(50.0, 50.0)), 1.0)), DynamicsSettings())
    monkeypatch.setattr(linear_model, "LOCAL_REL_ERROR", 0.0)
    with pytest.raises(ConvergenceError, match=r"LOCAL_REL_ERROR = 0 does not hold at the largest window \(half-width "
                                               r"[0-9.]+ m, beyond the whole [0-9.]+ m line\): relative error [0-9.e-]+ at "):
        local_windows(cat)


def test_full_probes_are_an_option(monkeypatch):
    """`linear_model.FULL_PROBES_ENV` (the tests' ``--full-probes``) makes the check probe every
    contact-wire node and dropper; by default every 16th and 4th."""
    monkeypatch.delenv(linear_model.FULL_PROBES_ENV, raising=False)
    assert linear_model.default_probe_stride() == linear_model.PROBE_STRIDE == (16, 4)
    monkeypatch.setenv(linear_model.FULL_PROBES_ENV, "1")
    assert linear_model.default_probe_stride() == (1, 1)
    monkeypatch.setenv(linear_model.FULL_PROBES_ENV, "0")
    assert linear_model.default_probe_stride() == (16, 4)


def test_a_window_that_is_too_short_is_not_accepted(cat):
    """At 5 m the truncation is far above the bound (so the bound is what chose the width)."""
    worst = 0.0
    x_row = row_chainage_m(cat)
    for _, b, (lo, first, hi) in _loads(cat):
        xs = x_row[first]
        lo5, hi5 = np.searchsorted(x_row, xs - 5.0, "left"), np.searchsorted(x_row, xs + 5.0, "right")
        full = cat.solve(b)
        worst = max(worst, np.max(np.abs(cat.local_solve(b, (lo5, first, max(hi5, first + 1))) - full))
                    / np.max(np.abs(full)))
    assert worst > 1e3 * LOCAL_REL_ERROR


def test_a_window_of_the_whole_line_is_the_full_solve(cat):
    _, b, _ = next(_loads(cat))
    np.testing.assert_allclose(cat.local_solve(b, (0, 0, cat.n)), cat.solve(b), rtol=0,
                               atol=1e-14 * np.max(np.abs(cat.solve(b))))


@pytest.fixture(scope="module")
def long_cat():
    """Six spans at 0.5 m: the geometric corrections' windows are shorter than the line."""
    return build_linear_catenary(solve_tcud(build_mesh(small_design(spans=(50.0,) * 6), 0.5)), DynamicsSettings())


def test_geometric_corrections_meet_their_bound(long_cat):
    """The local re-solve of a remainder change (`correction_window`) against the full solve:
    for a head every 7 m along the line with a 15 m window and the change between two
    uplifts there (5 and 6 cm: axial and vertical components), within `LOCAL_REL_ERROR` of
    the full solve's largest entry, zero outside its window, and the windows shorter than the
    line; their half-width is at least the loads' (axial loads reach further)."""
    cat = long_cat
    assert cat.correction_half_width_m >= cat.local_half_width_m
    short = 0
    for x in np.arange(10.0, 290.0, 7.0):
        lo_c, hi_c = (int(v[0]) for v in remainder_window(cat, np.array([x]), 15.0))
        drn = (cable_remainder(cat, _uplift(cat, x, 8.0, 0.05), lo_c, hi_c)
               - cable_remainder(cat, _uplift(cat, x, 8.0, 0.06), lo_c, hi_c))
        lo, first, hi = correction_window(cat, lo_c, hi_c)
        assert lo <= first < hi and not np.any(drn[:first]) and not np.any(drn[hi:])
        full, loc = cat.solve(drn), cat.local_solve(drn, (lo, first, hi))
        assert np.max(np.abs(loc - full)) <= LOCAL_REL_ERROR * np.max(np.abs(full)), x
        assert not np.any(loc[:lo]) and not np.any(loc[hi:])
        short += hi - lo < cat.n
    assert short > 0
    assert correction_window(cat, 5, 5) == (0, 0, 0)


def test_one_full_solve_per_step_gives_the_full_re_solves(monkeypatch):
    """The twin's geometric iteration with its local re-solves against the same iteration
    re-solving on the whole line (what it did before): the same solve counts, forces within
    the kernel-to-twin bound (observed 4.2e-7 N on a σ of 58 N), and a step of either makes
    one full solve (`CaseOutput.full_solves`), the rest local."""
    from helpers import TWIN_FORCE_BOUND_N, spec

    from sweep.dynamics import twin

    state = solve_tcud(build_mesh(small_design(spans=(50.0,) * 4), 0.25))
    specs = [spec(state, 350.0, "a", geometric_window_m=30.0)]
    local = twin.run_numpy(specs)[0].output
    monkeypatch.setattr(twin, "correction", lambda pc, k, drn: pc.cat.solve(drn))
    full = twin.run_numpy(specs)[0].output
    assert local.solves[1:].mean() > 1.3  # corrections happen
    np.testing.assert_array_equal(local.solves, full.solves)
    assert np.max(np.abs(local.contact_force_N - full.contact_force_N)) <= TWIN_FORCE_BOUND_N
    np.testing.assert_array_equal(local.full_solves[1:], 1)
