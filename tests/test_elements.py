"""Cable and truss elements against exact oracles and finite differences."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

from sweep.elements import cable, truss

W = 1.08 * 9.81  # N/m, contact wire RiM 120
EA = 1.44e7  # N


def one(x):
    return np.atleast_1d(np.asarray(x, dtype=float))


def irvine_level_l0(span_m: float, H_N: float, w=W, ea=EA) -> float:
    """Irvine's level elastic catenary: ``L = H l0/EA + (2H/w) asinh(w l0 / 2H)``."""
    return brentq(lambda l0: H_N * l0 / ea + 2 * H_N / w * np.arcsinh(w * l0 / (2 * H_N)) - span_m, 0.9 * span_m, span_m, xtol=1e-15)


def irvine_mid_sag(l0: float, H_N: float, w=W, ea=EA) -> float:
    """Mid-span sag of the level elastic catenary: ``(H/w)(cosh(asinh(w l0/2H)) - 1) + w l0^2/(8 EA)``."""
    return H_N / w * (np.sqrt(1 + (w * l0 / (2 * H_N)) ** 2) - 1) + w * l0**2 / (8 * ea)


def test_level_span_matches_irvine_oracle():
    """Level 50 m span, 1.08 kg/m, EA 1.44e7 N, H 27 kN: the oracle of docs/model.md#cable-element,
    l0 = 49.907221437 m and mid-span sag 0.1223965 m; the element solve returns H to 1e-9."""
    l0 = irvine_level_l0(50.0, 27000.0)
    assert l0 == pytest.approx(49.907221437, abs=1e-9)
    assert irvine_mid_sag(l0, 27000.0) == pytest.approx(0.1223965, abs=1e-7)
    f, _ = cable.solve_forces(np.array([[50.0, 0.0, 0.0]]), one(l0), one(W), one(EA))
    assert -f[0, 0] == pytest.approx(27000.0, rel=1e-12)
    assert f[0, 2] == pytest.approx(W * l0 / 2, rel=1e-12)  # symmetric: half the weight


def test_element_sag_profile_matches_irvine():
    """The sag of the level span found by splitting it at mid-span into two elements
    (both solved by the element, the mid node placed at the oracle's sag) is in equilibrium:
    the vertical forces of the two halves at the mid node cancel to 1e-8 N."""
    l0 = irvine_level_l0(50.0, 27000.0)
    sag = irvine_mid_sag(l0, 27000.0)
    ch = np.array([[25.0, 0.0, -sag], [25.0, 0.0, sag]])
    f_i, _ = cable.solve_forces(ch, np.full(2, l0 / 2), np.full(2, W), np.full(2, EA))
    f_j = cable.end_forces(f_i, np.full(2, l0 / 2), np.full(2, W))
    assert f_j[0, 2] + f_i[1, 2] == pytest.approx(0.0, abs=1e-8)
    assert f_j[0, 0] + f_i[1, 0] == pytest.approx(0.0, abs=1e-8)


def test_inclined_span_matches_irvine_closed_form():
    """Inclined span: for given (H, V, l0) Irvine's closed form gives the chord
    ``lh = H l0/EA + (H/w)[asinh(V/H) - asinh((V - w l0)/H)]``,
    ``lz = (V l0 - w l0^2/2)(-1/EA) ... `` written in its textbook form; the element's
    compatibility (cancellation-free form) agrees to 1e-12 m and its solve recovers H, V."""
    H, V, l0 = 21000.0, -150.0, 60.0  # low point outside the element: V < 0
    w = 1.07 * 9.81
    ea = 1.2e7
    lh = H * l0 / ea + H / w * (np.arcsinh((w * l0 - V) / H) - np.arcsinh(-V / H))
    # Textbook (Irvine 1981) vertical projection, measured upward from i to j, with the
    # force on the cable at i being (-H, 0, V):
    lz = -V * l0 / ea + w * l0**2 / (2 * ea) + H / w * (np.sqrt(1 + ((w * l0 - V) / H) ** 2) - np.sqrt(1 + (V / H) ** 2))
    f = np.array([[-H, 0.0, V]])
    got = cable.chord(f, one(l0), one(w), one(ea))[0]
    assert got[0] == pytest.approx(lh, abs=1e-12)
    assert got[2] == pytest.approx(lz, abs=1e-12)
    f2, _ = cable.solve_forces(got[None, :], one(l0), one(w), one(ea))
    np.testing.assert_allclose(f2[0], [-H, 0.0, V], rtol=0, atol=1e-7)


def test_chord_matches_numerical_integration_in_3d():
    """The compatibility equations equal the integral of the elastic cable along its
    unstretched length, ``dx/ds = N/|N| + N/EA`` with ``N(s) = -f_i + (0,0,w s)``, for an
    arbitrary 3D force (quad to 1e-13): this checks the corrected sign of Eq. (1b)."""
    f_i = np.array([[-15000.0, 9000.0, 40.0]])
    l0, w, ea = 20.0, 10.0, 1.0e7

    def comp(k):
        def integrand(s):
            N = -f_i[0] + np.array([0.0, 0.0, w * s])
            return N[k] / np.linalg.norm(N) + N[k] / ea

        return quad(integrand, 0.0, l0, epsabs=1e-13, epsrel=1e-13, limit=200)[0]

    expected = np.array([comp(0), comp(1), comp(2)])
    got = cable.chord(f_i, one(l0), one(w), one(ea))[0]
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize("angle_deg", [0.0, 35.0, 90.0, 200.0])
def test_span_rotated_in_plan_gives_same_forces(angle_deg):
    """The level oracle span rotated by an angle in plan keeps H = 27 kN and the
    vertical force (a '+' in the log term of ly, the paper's typo, breaks this)."""
    l0 = irvine_level_l0(50.0, 27000.0)
    a = np.radians(angle_deg)
    ch = np.array([[50.0 * np.cos(a), 50.0 * np.sin(a), 0.0]])
    f, _ = cable.solve_forces(ch, one(l0), one(W), one(EA))
    assert np.hypot(f[0, 0], f[0, 1]) == pytest.approx(27000.0, rel=1e-11)
    assert f[0, 2] == pytest.approx(W * l0 / 2, rel=1e-11)
    # and the force points against the chord
    assert np.dot(f[0, :2], ch[0, :2]) < 0


def test_typo_sign_would_break_rotation():
    """Guard that the rotation test can fail: with the paper's '+' in ly the chord of a
    rotated span differs from the rotated chord of the level span by metres."""
    l0 = irvine_level_l0(50.0, 27000.0)
    a = np.radians(35.0)
    f = np.array([[-27000.0 * np.cos(a), -27000.0 * np.sin(a), W * l0 / 2]])
    f1, f2, f3 = f[0]
    H = 27000.0
    lam = np.arcsinh((W * l0 - f3) / H) + np.arcsinh(f3 / H)
    ly_typo = -f2 * l0 / EA + (f2 / W) * lam
    ly_ok = cable.chord(f, one(l0), one(W), one(EA))[0, 1]
    assert ly_ok == pytest.approx(50.0 * np.sin(a), abs=1e-9)
    assert abs(ly_typo - ly_ok) > 1.0


FORCES = np.array(
    [
        [-27000.0, 0.0, 264.0],  # level span
        [-20000.0, 8000.0, -120.0],  # rotated, low point outside
        [-300.0, -50.0, 900.0],  # slack-ish, steep
        [-27000.0, 300.0, -107.0],  # opposite-sign end forces (log-term cancellation)
    ]
)
L0 = np.array([49.9, 10.0, 30.0, 0.25])
WS = np.array([W, 10.5, 5.0, W])
EAS = np.array([EA, 1.2e7, 1e6, EA])


def test_flexibility_matches_finite_differences():
    """Analytic flexibility d(chord)/d(f_i) against central differences (rel. 1e-6),
    symmetric and negative definite."""
    F = cable.flexibility(FORCES, L0, WS, EAS)
    for k in range(3):
        h = 1e-4 * np.abs(FORCES).max(axis=1)
        fp, fm = FORCES.copy(), FORCES.copy()
        fp[:, k] += h
        fm[:, k] -= h
        fd = (cable.chord(fp, L0, WS, EAS) - cable.chord(fm, L0, WS, EAS)) / (2 * h[:, None])
        np.testing.assert_allclose(F[:, :, k], fd, rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(F, np.transpose(F, (0, 2, 1)), rtol=1e-13, atol=0)
    assert np.all(np.linalg.eigvalsh(F) < 0)


def test_chord_dl0_matches_finite_differences():
    """d(chord)/d(l0) at fixed f_i = f_j (1/EA + 1/Tj), against central differences."""
    g = cable.chord_dl0(FORCES, L0, WS, EAS)
    h = 1e-6 * L0
    fd = (cable.chord(FORCES, L0 + h, WS, EAS) - cable.chord(FORCES, L0 - h, WS, EAS)) / (2 * h[:, None])
    np.testing.assert_allclose(g, fd, rtol=1e-7, atol=1e-12)


def test_tangent_matches_finite_differences_of_element_solve():
    """The 6x6 tangent and d f/d l0 against central differences of the element solve
    (forces from geometry): node j moved by +-h in each direction, and l0 by +-h."""
    ch = cable.chord(FORCES, L0, WS, EAS)
    K6, dfdl0 = cable.tangent(FORCES, L0, WS, EAS)

    def both_forces(c, l0):
        f_i, _ = cable.solve_forces(c, l0, WS, EAS, FORCES)
        return np.concatenate([f_i, cable.end_forces(f_i, l0, WS)], axis=1)

    for k in range(3):
        h = 1e-7 * np.linalg.norm(ch, axis=1)
        cp, cm = ch.copy(), ch.copy()
        cp[:, k] += h
        cm[:, k] -= h
        fd = (both_forces(cp, L0) - both_forces(cm, L0)) / (2 * h[:, None])
        np.testing.assert_allclose(K6[:, :, 3 + k], fd, rtol=2e-5, atol=1e-6 * np.abs(K6).max())
        np.testing.assert_allclose(K6[:, :, k], -fd, rtol=2e-5, atol=1e-6 * np.abs(K6).max())
    h = 1e-7 * L0
    fd = (both_forces(ch, L0 + h) - both_forces(ch, L0 - h)) / (2 * h[:, None])
    np.testing.assert_allclose(dfdl0, fd, rtol=2e-5, atol=1e-6 * np.abs(dfdl0).max())


def test_element_solve_from_cold_start_and_roundoff():
    """From the default starting forces (taut and slack elements), the solve returns
    forces whose chord matches the target to 1e-14 relative."""
    ch = cable.chord(FORCES, L0, WS, EAS)
    f, it = cable.solve_forces(ch, L0, WS, EAS)
    np.testing.assert_allclose(f, FORCES, rtol=1e-9, atol=1e-8)
    err = cable.chord(f, L0, WS, EAS) - ch
    assert np.all(np.abs(err) <= 1e-14 * (np.linalg.norm(ch, axis=1) + L0)[:, None])


def test_cable_tends_to_truss_for_light_taut_element():
    """As the weight goes to zero, a taut cable is a bar: H -> EA (L/l0 - 1) (rel. 1e-6)."""
    L, l0 = 10.0, 9.99
    f, _ = cable.solve_forces(np.array([[L, 0.0, 0.0]]), one(l0), one(1e-6), one(EA))
    assert -f[0, 0] == pytest.approx(EA * (L / l0 - 1.0), rel=1e-6)


def test_truss_force_tangent_and_slack():
    """Truss: T = EA (L - l0)/l0 or k (L - l0); tension-only elements are slack when
    L <= l0; tangent and dT/dl0 against finite differences."""
    xi = np.zeros((3, 3))
    xj = np.array([[0.1, 0.2, 1.2], [0.0, 0.0, 1.0], [0.3, -0.2, 1.0]])
    l0 = np.array([1.2, 1.1, 0.9])
    EA_ = np.array([1e6, 1e6, 0.0])
    k = np.array([0.0, 0.0, 1e5])
    T, L, _, active = truss.axial_force(xi, xj, l0, EA_, k, tension_only=True)
    assert T[0] == pytest.approx(1e6 * (L[0] - 1.2) / 1.2)
    assert T[1] == 0.0 and not active[1]  # L = 1.0 < l0 = 1.1
    assert T[2] == pytest.approx(1e5 * (L[2] - 0.9))
    K6, dfdl0 = truss.tangent(xi, xj, l0, EA_, k, tension_only=True)
    for kk in range(3):
        h = 1e-7
        p, m = xj.copy(), xj.copy()
        p[:, kk] += h
        m[:, kk] -= h
        fp = np.concatenate(truss.forces(xi, p, l0, EA_, k, True), axis=1)
        fm = np.concatenate(truss.forces(xi, m, l0, EA_, k, True), axis=1)
        np.testing.assert_allclose(K6[[0, 2], :, 3 + kk], ((fp - fm) / (2 * h))[[0, 2]], rtol=1e-6, atol=1e-3)
    assert np.all(K6[1] == 0.0) and np.all(dfdl0[1] == 0.0)
    h = 1e-8
    fp = np.concatenate(truss.forces(xi, xj, l0 + h, EA_, k, True), axis=1)
    fm = np.concatenate(truss.forces(xi, xj, l0 - h, EA_, k, True), axis=1)
    np.testing.assert_allclose(dfdl0[[0, 2]], ((fp - fm) / (2 * h))[[0, 2]], rtol=1e-6)
