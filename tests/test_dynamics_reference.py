"""Reference dynamics solver (`sweep.dynamics.reference`): exact oracles on a taut wire,
then pantograph-catenary checks on small catenaries.

Wire oracles use one contact wire between two anchors (no droppers), built here as a
`CatenaryMesh`; its static state comes from `solve_static`. ``EA`` is lowered to 1e6 N on
the wire so that the Irvine parameter ``lambda^2 = (w L/H)^2 EA/H`` is small (0.004 for 20 m,
0.016 for 40 m) and the sagged wire behaves as a taut string for vertical motion.
"""

from __future__ import annotations

import numpy as np
import pytest
from helpers import small_design

from sweep.catenary.mesh import ANCHOR, CONTACT, CW_INNER, CatenaryMesh, build_mesh
from sweep.dynamics import DynamicsSettings, NewmarkScheme, NewtonSettings, prepare_case, simulate
from sweep.dynamics.newmark import newmark_step
from sweep.dynamics.reference import CoupledSystem
from sweep.errors import ConvergenceError
from sweep.irregularity.keypoints import keypoint_frame
from sweep.pantograph import faiveley_cx, tune_uplift
from sweep.statics.forward import solve_static
from sweep.statics.tcud import solve_tcud
from sweep.stats.contact import lowpass_force

RHO_KG_M, T_N, EA_N = 1.08, 27000.0, 1.0e6
UNDAMPED = DynamicsSettings(rayleigh_alpha_1_s=0.0, rayleigh_beta_s=0.0)


def taut_wire(length_m: float, element_m: float = 0.25):
    """Static state of one wire (anchors at both ends, all inner DOFs free), unstretched
    lengths ``h / (1 + T/EA)``; returns the state, the horizontal tension H (N) and the
    mass per current length (kg/m)."""
    n_el = int(round(length_m / element_m))
    n = n_el + 1
    x0 = np.zeros((n, 3))
    x0[:, 0] = np.linspace(0.0, length_m, n)
    x0[:, 2] = 5.3
    kind = np.full(n, CW_INNER)
    kind[[0, -1]] = ANCHOR
    free = np.zeros((n, 3), bool)
    free[1:-1] = True
    nodes = np.stack([np.arange(n - 1), np.arange(1, n)], axis=1)
    e = np.zeros(0)
    mesh = CatenaryMesh(
        design=small_design(), x0_m=x0, wire=np.full(n, CONTACT), kind=kind, cable_nodes=nodes,
        cable_wire=np.full(n_el, CONTACT), cable_weight_N_m=np.full(n_el, RHO_KG_M * 9.81),
        cable_mass_kg_m=np.full(n_el, RHO_KG_M), cable_EA_N=np.full(n_el, EA_N),
        dropper_nodes=np.zeros((0, 2), int), dropper_EA_N=e, dropper_k_N_m=e, dropper_x_m=e,
        dropper_span=np.zeros(0, int), point_mass_kg=np.zeros(n), point_load_N=np.zeros((n, 3)),
        tcud_unknown=free, tcud_equation=free, forward_free=free, tension_element=np.array([0, 0]),
        tension_end=np.array([0, 0]), tension_N=np.array([T_N, T_N]), steady_arm_nodes=np.zeros(0, int),
        support_nodes=np.zeros(0, int), anchor_nodes=np.array([0, n - 1]), contact_element_m=element_m,
    )
    h = length_m / n_el
    l0 = np.full(n_el, h / (1.0 + T_N / EA_N))
    st = solve_static(mesh, l0, np.zeros(0))
    H = float(np.mean(np.abs(st.forces.cable_f_i[:, 0])))
    return st, H, RHO_KG_M * l0[0] / h


def _free_run(st, shape_z, dt, n_steps, sample_every=1):
    """Release the wire from ``shape_z`` (n,) vertical displacements, at rest, undamped."""
    s = CoupledSystem(st, None, 1.0, 0.5 * st.X_m[-1, 0], UNDAMPED)
    q = s.start_up()
    q[:] = 0.0
    z_dofs = s.dof_of[3 * np.arange(st.mesh.n_nodes) + 2]
    ok = z_dofs >= 0
    q[z_dofs[ok]] = shape_z[ok]
    R, _ = s.residual_and_jacobian(0.0, q, np.zeros_like(q), np.zeros_like(q), 0.0, 0.0)
    a = -R / s.mass
    v = np.zeros_like(q)
    hist = [(0.0, q.copy(), v.copy())]
    for k in range(1, n_steps + 1):
        q, v, a, _ = newmark_step(s, k * dt, dt, q, v, a, NewmarkScheme(), NewtonSettings(1e-7, 1e-12, 20))
        if k % sample_every == 0:
            hist.append((k * dt, q.copy(), v.copy()))
    return s, hist


def test_undamped_string_conserves_energy():
    """A 20 m wire (H = 27 kN) released from 2 cm x sin(pi x/L), no damping, dt = 1 ms,
    0.5 s (two periods of the first mode). Energy E = kinetic (lumped masses) + elastic,
    the elastic part the exact work of the internal forces along the straight path from the
    static state, V(u) = int_0^1 r(s u).u ds (6-point Gauss). Average acceleration keeps E
    within 1e-6 of E(0) (observed 8e-8: the only errors are O(dt^2) of the nonlinear
    cable and the quadrature)."""
    st, H, rho = taut_wire(20.0)
    x = st.X_m[:, 0]
    s, hist = _free_run(st, 0.02 * np.sin(np.pi * x / 20.0), 1e-3, 500, sample_every=25)
    gx, gw = np.polynomial.legendre.leggauss(6)
    gs, gw = 0.5 * (gx + 1), 0.5 * gw

    def energy(q, v):
        V = sum(w * float(s.catenary_force(si * q)[0] @ q[: s.n_f]) for si, w in zip(gs, gw))
        return 0.5 * float(np.sum(s.mass * v * v)) + V

    E = np.array([energy(q, v) for _, q, v in hist])
    assert E[0] > 1.0  # kinetic 0 at release; elastic 1.33 J (stretch included)
    assert np.max(np.abs(E / E[0] - 1.0)) < 1e-6


def test_second_mode_frequency_is_wave_speed_over_length():
    """A 20 m wire released from 1 mm x sin(2 pi x/L) (second, antisymmetric mode: no
    sag/stretch coupling) vibrates at f2 = c/L with c = sqrt(H/rho) (~158 m/s, 7.9 Hz);
    the period measured from the zero crossings at x = L/4 over 3 periods agrees within
    0.2 % (observed -0.03 %; dt = 0.5 ms: Newmark period elongation (omega dt)^2/12 = 5e-5)."""
    L = 20.0
    st, H, rho = taut_wire(L)
    x = st.X_m[:, 0]
    s, hist = _free_run(st, 1e-3 * np.sin(2 * np.pi * x / L), 5e-4, 800)
    node = int(np.argmin(np.abs(x - L / 4)))
    dof = s.dof_of[3 * node + 2]
    t = np.array([h[0] for h in hist])
    z = np.array([h[1][dof] for h in hist])
    idx = np.flatnonzero((z[:-1] > 0) & (z[1:] <= 0))  # downward zero crossings
    tc = t[idx] - z[idx] * (t[idx + 1] - t[idx]) / (z[idx + 1] - z[idx])
    period = np.mean(np.diff(tc))
    assert len(tc) >= 3
    assert 1.0 / period == pytest.approx(np.sqrt(H / rho) / L, rel=2e-3)


def _moving_load_series(x_load, t, a0, v, F, H, rho, L, n_modes=3000):
    """Exact string displacement under a constant force F moving at v from a0 (start: the
    static deflection, at rest), modal sum over sin(n pi x/L)."""
    n = np.arange(1, n_modes + 1)[:, None]
    k = n * np.pi / L
    w2 = H / rho * k**2
    Om = k * v
    A = 2 * F / (rho * L)
    th = k * a0
    D2 = w2 - Om**2
    qn = A * np.sin(Om * t + th) / D2 + (A * np.sin(th) / w2 - A * np.sin(th) / D2) * np.cos(np.sqrt(w2) * t) \
        - A * Om * np.cos(th) / (np.sqrt(w2) * D2) * np.sin(np.sqrt(w2) * t)
    return np.sum(qn * np.sin(k * x_load), axis=0)


def test_moving_load_on_string():
    """A constant upward force F = 100 N moves at v = c/2 along a 40 m wire from 2 m to
    38 m, starting from the static deflection under the load, no damping.

    Exact (string of tension H, mass rho): modal sum with q_n'' + w_n^2 q_n =
    (2F/rho L) sin(n pi (a0 + v t)/L). Its steady-state part is q_n = (2F/rho L)
    sin(n pi a/L) / ((n pi/L)^2 (c^2 - v^2)), i.e. the static deflection under a tension
    H (1 - v^2/c^2): the quasi-static tent F a (L - a)/(H L) scaled by 1/(1 - v^2/c^2)
    = 4/3; the rest is the free vibration started by the load's motion. The computed
    wire displacement under the load agrees with the full series within 1.5 % of its
    maximum (6.2 cm) at every step (observed 0.86 %; residual: sag coupling
    lambda^2 = 0.016, element size)."""
    L, F = 40.0, 100.0
    st, H, rho = taut_wire(L)
    c = np.sqrt(H / rho)
    v = 0.5 * c
    r = simulate(st, None, v * 3.6, 2.0, 38.0, UNDAMPED, moving_load_N=F)
    exact = _moving_load_series(r.x_m, r.t_s, 2.0, v, F, H, rho, L)
    assert exact.max() > 0.05
    assert np.max(np.abs(r.contact_wire_uplift_m - exact)) < 0.015 * exact.max()
    # The steady-state amplification is visible at mid-span: between static and the series.
    mid = np.argmin(np.abs(r.x_m - L / 2))
    assert r.contact_wire_uplift_m[mid] > 1.1 * F * L / (4 * H)


# --- pantograph-catenary -------------------------------------------------------------------
@pytest.fixture(scope="module")
def three_spans():
    d = small_design(spans=(50.0, 50.0, 50.0))
    return d, solve_tcud(build_mesh(d, 0.5))


def test_quasi_static_pantograph_gives_static_force():
    """At 1 km/h (2 m in 7.2 s, dt = 0.02 s) inertia and damping vanish: the contact force
    equals the tuned static force (EN 50367 curve at 1 km/h: 70.001 N) within 1 % at every
    step; no contact loss, no slack dropper."""
    d = small_design(spans=(50.0, 50.0))
    st = solve_tcud(build_mesh(d, 1.0))
    p = tune_uplift(faiveley_cx(), 1.0)
    r = simulate(st, p, 1.0, 60.0, 62.0, DynamicsSettings(time_step_s=0.02))
    target = 0.00097 + 70.0
    assert r.static_contact_force_N == pytest.approx(target)
    assert np.max(np.abs(r.contact_force_N / target - 1.0)) < 0.01
    assert not r.contact_loss.any() and r.slack_droppers.max() == 0


@pytest.fixture(scope="module")
def run_300(three_spans):
    """Faiveley CX at 300 km/h (tuned to 157.3 N) from 60 to 100 m, dt = 1 and 0.5 ms."""
    d, st = three_spans
    p = tune_uplift(faiveley_cx(), 300.0)
    return {dt: simulate(st, p, 300.0, 60.0, 100.0, DynamicsSettings(time_step_s=dt)) for dt in (1e-3, 5e-4)}


def test_time_step_convergence_and_mean(run_300):
    """Halving dt (1 -> 0.5 ms) moves the standard deviation of the 0-20 Hz filtered
    contact force (`sweep.stats.contact.lowpass_force`) over 65-95 m by less than 1 % and
    its mean by less than 0.5 % (observed -0.13 % and +0.01 %). The window leaves 5 m at
    each end: the start-up response of the moving pantograph and the zero-phase filter's
    end transient (a window running to the last sample gave 2.9 % on a 60-85 m run). The
    long-window study is docs/convergence_reference.md. Newton needs at most 4 iterations
    per step."""
    stats = {}
    for dt, r in run_300.items():
        sel = (r.x_m >= 65.0) & (r.x_m <= 95.0)
        f = lowpass_force(r.contact_force_N, dt)
        stats[dt] = (f[sel].mean(), f[sel].std())
        assert r.solves[1:].max() <= 4
    (m1, s1), (m2, s2) = stats[1e-3], stats[5e-4]
    assert abs(s2 / s1 - 1) < 0.01
    assert abs(m2 / m1 - 1) < 0.005


def test_slack_droppers_under_uplift(three_spans, run_300):
    """At 300 km/h the wire lifts by several cm around the pantograph and droppers ahead of
    and behind it go slack (tension-only). The per-step count of the reference solver is
    checked against the linearised model's, an independent implementation (its own
    tension-only iteration): within one dropper at 95 % of the steps or more (observed
    97.5 %; equal at 77 %: a dropper at the threshold flips between the two models), the
    same largest count (7), mean counts within 5 % (2.51 vs 2.53), more than at the static
    start."""
    from sweep.dynamics.batch import CaseSpec, run_cases

    _, st = three_spans
    r = run_300[1e-3]
    p = tune_uplift(faiveley_cx(), 300.0)
    lin = run_cases([CaseSpec("lin", st, p, 300.0, 60.0, 100.0, None, DynamicsSettings())], backend="numpy")[0]
    assert lin.ok, lin.error
    a, b = r.slack_droppers, lin.output.slack_droppers
    assert len(a) == len(b)
    assert np.mean(np.abs(a - b) <= 1) >= 0.95
    assert a.max() == b.max() >= 3 and a.max() > a[0]
    assert abs(a.mean() / b.mean() - 1) < 0.05


@pytest.fixture(scope="module")
def short_cases():
    d = small_design(spans=(50.0, 50.0))
    zero = keypoint_frame(d, 0.0)
    ideal = prepare_case(d, None, "ideal", 0.5)
    cases = {"ideal": ideal,
             "rigid": prepare_case(d, zero, "rigid", 0.5, ideal_state=ideal[0]),
             "tcud": prepare_case(d, zero, "tcud", 0.5)}
    p = tune_uplift(faiveley_cx(), 300.0)
    s = DynamicsSettings(time_step_s=2e-3)
    return {k: simulate(state, p, 300.0, 55.0, 70.0, s, z_r=z_r) for k, (state, z_r) in cases.items()}


def test_rigid_with_zero_offsets_equals_ideal(short_cases):
    """``rigid`` with z_r = 0 everywhere gives bit-identical histories to ``ideal``."""
    a, b = short_cases["ideal"], short_cases["rigid"]
    assert np.array_equal(a.contact_force_N, b.contact_force_N)
    assert np.array_equal(a.steady_arm_max_uplift_m, b.steady_arm_max_uplift_m)


def test_tcud_with_zero_offsets_equals_ideal(short_cases):
    """``tcud`` with zero key-point offsets builds the same targets, hence the same state
    and bit-identical histories."""
    a, b = short_cases["ideal"], short_cases["tcud"]
    assert np.array_equal(a.contact_force_N, b.contact_force_N)
    assert np.array_equal(a.head_displacement_m, b.head_displacement_m)


def test_rigid_constant_offset_is_absorbed(three_spans):
    """A constant rigid offset z_r = +1 mm (wire 'higher') is absorbed at start-up (the head
    reference follows it), so the force history is unchanged to 1e-6 N: only variations of
    z_r along the track act as hard spots."""
    d, st = three_spans
    p = tune_uplift(faiveley_cx(), 300.0)
    s = DynamicsSettings(time_step_s=2e-3)
    a = simulate(st, p, 300.0, 60.0, 66.0, s)
    b = simulate(st, p, 300.0, 60.0, 66.0, s, z_r=lambda x: 1e-3)
    np.testing.assert_allclose(b.contact_force_N, a.contact_force_N, atol=1e-6)


def test_rigid_rise_unloads_the_contact_as_eq14(three_spans):
    """Eq. 14, f_c = K_s (z_p - z_c - z_r): a rigid offset that rises by 1 mm over 0.5 m
    from 63 m on leaves the force untouched before 63 m and then unloads the contact (the
    wire seen by the head moves away from it) by several newtons."""
    d, st = three_spans
    p = tune_uplift(faiveley_cx(), 300.0)
    s = DynamicsSettings(time_step_s=1e-3)
    a = simulate(st, p, 300.0, 60.0, 65.0, s)
    b = simulate(st, p, 300.0, 60.0, 65.0, s, z_r=lambda x: 1e-3 * np.clip((np.asarray(x) - 63.0) / 0.5, 0.0, 1.0))
    df = b.contact_force_N - a.contact_force_N
    assert np.max(np.abs(df[a.x_m <= 63.0])) < 1e-6
    rise = (a.x_m > 63.0) & (a.x_m <= 63.5)
    assert np.min(df[rise]) < -5.0 and np.all(df[rise] <= 1e-6)


def test_divergence_raises_with_time_and_chainage(three_spans):
    """Newton limited to one iteration with an unreachable tolerance, and a displacement
    cap of 1 micrometre, both raise ConvergenceError naming the time and the chainage."""
    d, st = three_spans
    p = tune_uplift(faiveley_cx(), 300.0)
    bad_newton = DynamicsSettings(newton=NewtonSettings(1e-14, 1e-20, 1))
    with pytest.raises(ConvergenceError, match=r"t = 0\.0010 s, chainage 60\.083 m"):
        simulate(st, p, 300.0, 60.0, 62.0, bad_newton)
    with pytest.raises(ConvergenceError, match="exceeds"):
        simulate(st, p, 300.0, 60.0, 62.0, DynamicsSettings(max_displacement_m=1e-6, time_step_s=1e-3))


def test_start_up_has_zero_residual(three_spans):
    """The start-up state (pantograph pressing) is an equilibrium: the coupled residual at
    rest is below 1e-4 N and the contact force equals the static force."""
    d, st = three_spans
    p = tune_uplift(faiveley_cx(), 300.0)
    s = CoupledSystem(st, p, 300.0, 75.0, DynamicsSettings())
    q = s.start_up()
    z = np.zeros_like(q)
    R, _ = s.residual_and_jacobian(0.0, q, z, z, 0.0, 0.0)
    assert np.max(np.abs(R)) < 1e-4
    assert s.cache["fc"] == pytest.approx(p.static_contact_force_N(300.0), rel=1e-9)
