"""TCUD shape-finding and the forward static solve on small catenaries."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import small_design

from sweep.catenary.mesh import CONTACT, DROPPER_CW, build_mesh
from sweep.errors import InfeasibleTargetError
from sweep.statics.assembly import element_forces, internal_force
from sweep.statics.forward import solve_static
from sweep.statics.tcud import solve_tcud


@pytest.fixture(scope="module")
def irregular():
    """Three spans (45, 55, 50 m) with a few-mm irregularity at every key point."""
    d = small_design(spans=(45.0, 55.0, 50.0))
    kp = d.keypoints()
    x = kp["x_m"]
    off = 0.004 * np.sin(2 * np.pi * x / 37.0) + 0.002 * np.sin(2 * np.pi * x / 11.0 + 1.0)
    mesh = build_mesh(d, 0.25, offset_x_m=kp["x_m"], offset_m=off)
    return d, kp, off, mesh, solve_tcud(mesh)


def test_targets_met_and_counts_square(irregular):
    """Key points sit on nominal - pre-sag + irregularity (1e-9 m), and the TCUD system
    is square (unknowns = equations)."""
    d, kp, off, mesh, st = irregular
    n_unk = mesh.tcud_unknown.sum() + mesh.n_cables + mesh.n_droppers
    n_eq = mesh.tcud_equation.sum() + 2
    assert n_unk == n_eq
    cw = mesh.wire == CONTACT
    for x, o in zip(kp["x_m"], off):
        node = np.flatnonzero(cw & np.isclose(mesh.x0_m[:, 0], x, atol=1e-9))[0]
        assert st.X_m[node, 2] == pytest.approx(d.design_height_m(x) + o, abs=1e-9)


def test_equilibrium_residual_and_tension(irregular):
    """Residual below 1e-6 N at every DOF with an equation; |f| = T0 at the tensioned
    end of both wires (1e-6 N); Newton converges in few iterations."""
    d, kp, off, mesh, st = irregular
    ef = element_forces(mesh, st.X_m, st.l0_cable_m, st.l0_dropper_m, None, tension_only=False)
    R = internal_force(mesh, st.X_m, ef) - mesh.point_load_N
    assert np.max(np.abs(R[mesh.tcud_equation])) < 1e-6
    assert st.iterations <= 8
    T = st.cable_tension_N
    assert T[mesh.tension_element[0], 0] == pytest.approx(d.contact.tension_N, abs=1e-6)
    assert T[mesh.tension_element[1], 0] == pytest.approx(d.messenger.tension_N, abs=1e-6)


def test_global_vertical_equilibrium(irregular):
    """The vertical reactions (anchors, supports, steady arms) carry the whole weight:
    sum of rho g l0 over cables plus the point masses (relative 1e-12)."""
    d, kp, off, mesh, st = irregular
    weight = np.sum(mesh.cable_weight_N_m * st.l0_cable_m) + d.gravity_m_s2 * mesh.point_mass_kg.sum()
    assert st.reaction_N[:, 2].sum() == pytest.approx(weight, rel=1e-12)


def test_forward_solve_returns_target_geometry(irregular):
    """A forward static solve with the found lengths, started from the initial guess
    (messenger parabola), returns the TCUD geometry to 1e-9 m, with all droppers taut."""
    d, kp, off, mesh, st = irregular
    fw = solve_static(mesh, st.l0_cable_m, st.l0_dropper_m, X_start_m=mesh.x0_m)
    assert np.max(np.abs(fw.X_m - st.X_m)) < 1e-9
    assert np.all(fw.forces.dropper_active)
    np.testing.assert_allclose(fw.dropper_tension_N, st.dropper_tension_N, rtol=1e-7)


def test_dropper_lengths_independent_of_mesh():
    """The analytic cable is exact between nodes: dropper unstretched lengths agree to
    1e-9 m for 0.25, 1 and 5 m contact-wire elements."""
    d = small_design(spans=(50.0, 42.0))
    ref = solve_tcud(build_mesh(d, 0.25)).l0_dropper_m
    for h in (1.0, 5.0):
        np.testing.assert_allclose(solve_tcud(build_mesh(d, h)).l0_dropper_m, ref, rtol=0, atol=1e-9)


def test_symmetric_span_gives_symmetric_droppers():
    """One symmetric span without stagger: dropper lengths and tensions mirror (1e-9)."""
    d = small_design(spans=(55.0,), stagger_m=0.0)
    st = solve_tcud(build_mesh(d, 0.25))
    np.testing.assert_allclose(st.l0_dropper_m, st.l0_dropper_m[::-1], rtol=0, atol=1e-9)
    np.testing.assert_allclose(st.dropper_tension_N, st.dropper_tension_N[::-1], rtol=1e-9)


def test_stagger_and_tensioned_end_are_consistent():
    """The same section tensioned at its start or at its end gives the same dropper
    lengths to 1e-4 m (only the wire's small tension gradient moves)."""
    a = solve_tcud(build_mesh(small_design(spans=(50.0, 50.0)), 0.5))
    b = solve_tcud(build_mesh(small_design(spans=(50.0, 50.0), tensioned_end="end"), 0.5))
    np.testing.assert_allclose(a.l0_dropper_m, b.l0_dropper_m, atol=1e-4)


def test_infeasible_target_names_the_dropper():
    """A dropper point 0.3 m below its neighbours cannot be held by a dropper (the wire
    tension lifts it: the dropper would have to push): the error names the dropper id,
    its chainage and the computed (negative) tension."""
    d = small_design(spans=(50.0, 50.0))
    kp = d.keypoints()
    off = np.zeros(len(kp["x_m"]))
    drop = np.flatnonzero(kp["kind"] == "dropper")
    off[drop[1]] = -0.3  # the second dropper of span 0, at 15 m
    mesh = build_mesh(d, 0.5, offset_x_m=kp["x_m"], offset_m=off)
    with pytest.raises(InfeasibleTargetError) as err:
        solve_tcud(mesh)
    msg = str(err.value)
    assert msg.startswith("dropper 1 ") and "chainage 15.000 m" in msg and "tension -" in msg
    assert "dropper 2 of span 1 counted from 1" in msg  # as a defect names it


def test_released_dropper_gives_a_slack_dropper():
    """The same 0.3 m dip with the dropper listed as releasable converges: that dropper
    carries nothing, the others stay in tension, and its contact-wire point is free: the
    wire tension lifts it well above its target; a forward solve with that dropper
    released returns the same shape."""
    d = small_design(spans=(50.0, 50.0))
    kp = d.keypoints()
    off = np.zeros(len(kp["x_m"]))
    drop = np.flatnonzero(kp["kind"] == "dropper")
    off[drop[1]] = -0.3
    mesh = build_mesh(d, 0.5, offset_x_m=kp["x_m"], offset_m=off)
    st = solve_tcud(mesh, release_droppers=[1])
    assert st.dropper_released[1] and st.dropper_tension_N[1] == 0.0
    assert np.all(st.dropper_tension_N[~st.dropper_released] > 0)
    node = mesh.dropper_nodes[1, 1]
    assert mesh.kind[node] == DROPPER_CW
    assert st.X_m[node, 2] > mesh.x0_m[node, 2] + 0.1
    # the forward solve with the same dropper released returns this shape (1e-9 m)
    fw = solve_static(mesh, st.l0_cable_m, st.l0_dropper_m, X_start_m=mesh.x0_m, dropper_released=st.dropper_released)
    assert np.max(np.abs(fw.X_m - st.X_m)) < 1e-9 and fw.dropper_tension_N[1] == 0.0


def test_dropper_spring_stiffness_mode():
    """Droppers given by stiffness k (EN 50318 style) converge and carry the same total
    load as EA droppers (the CW weight split does not depend on the dropper law)."""
    d = small_design(spans=(60.0, 60.0), presag_ratio=0.0)
    from dataclasses import replace

    dk = replace(d, dropper=replace(d.dropper, axial_stiffness_N=None, stiffness_N_m=1e5))
    a = solve_tcud(build_mesh(d, 0.5))
    b = solve_tcud(build_mesh(dk, 0.5))
    np.testing.assert_allclose(a.dropper_tension_N, b.dropper_tension_N, rtol=1e-6)


def test_wave_speed_of_contact_wire():
    """sqrt(T/rho) of the paper's contact wire: 27 kN, 1.08 kg/m -> 158.11 m/s."""
    d = small_design()
    assert d.contact.wave_speed_m_s == pytest.approx(158.1139, rel=1e-6)
