"""Analytic elastic catenary cable element, vectorised over elements.

Conventions (docs/model.md#cable-element): z up; ``w`` weight per unstretched length (N/m); ``l0``
unstretched length (m); ``EA`` axial stiffness (N); ``f_i = (f1, f2, f3)`` the force applied
*to the cable* at node i, ``f_j = (f4, f5, f6) = (-f1, -f2, w*l0 - f3)`` at node j;
``l = x_j - x_i`` the chord. ``H = sqrt(f1^2 + f2^2)``, ``Ti = |f_i|``, ``Tj = |f_j|``.

Compatibility, with the corrected sign of the paper's Eq. (1b) (the log term of ``ly`` has
the same sign as in ``lx``) and the cancellation-free forms::

    Lam = asinh(f6/H) + asinh(f3/H)             # = ln(Tj + f6) - ln(Ti - f3), see log_term
    lx  = -f1*l0/EA - (f1/w)*Lam
    ly  = -f2*l0/EA - (f2/w)*Lam
    lz  = -f3*l0/EA + w*l0^2/(2*EA) + l0*(w*l0 - 2*f3)/(Ti + Tj)   # (Tj - Ti)/w

Self-weight is inside the element: never add it again as nodal loads. The element is
singular for a vertical chord (H -> 0): droppers use the truss element.

Shapes: ``n`` elements; ``f_i`` and ``chord`` are ``(n, 3)``; ``l0``, ``w``, ``EA`` are
``(n,)``. Every function is a plain numpy function.
"""

from __future__ import annotations

import numpy as np

from sweep.errors import ConvergenceError


def log_term(f3, f6, H, Ti, Tj, wl0):
    """``Lam = asinh(f6/H) + asinh(f3/H)`` without cancellation.

    ``asinh(a) + asinh(b) = asinh(a sqrt(1+b^2) + b sqrt(1+a^2))``; the argument is
    ``(f6 Ti + f3 Tj)/H^2``, which cancels when f3 and f6 differ in sign (the element's
    low point lies inside it, e.g. next to a dropper); there it equals
    ``w l0 (w l0 - 2 f3) / (f6 Ti - f3 Tj)``, which does not. ``wl0 = w l0`` is passed
    in, not formed as ``f3 + f6``: that sum loses the digits of the large end forces.
    """
    same = f3 * f6 >= 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        z_same = (f6 * Ti + f3 * Tj) / (H * H)
        z_opp = wl0 * (wl0 - 2.0 * f3) / (f6 * Ti - f3 * Tj)
    return np.arcsinh(np.where(same, z_same, z_opp))


def _scalars(f_i: np.ndarray, l0: np.ndarray, w: np.ndarray):
    f1, f2, f3 = f_i[:, 0], f_i[:, 1], f_i[:, 2]
    f6 = w * l0 - f3
    H = np.hypot(f1, f2)
    Ti = np.sqrt(H * H + f3 * f3)
    Tj = np.sqrt(H * H + f6 * f6)
    lam = log_term(f3, f6, H, Ti, Tj, w * l0)
    return f1, f2, f3, f6, H, Ti, Tj, lam


def end_forces(f_i: np.ndarray, l0: np.ndarray, w: np.ndarray) -> np.ndarray:
    """(n, 3) force on the cable at node j from the force at node i (equilibrium)."""
    f_j = -f_i.copy()
    f_j[:, 2] += w * l0
    return f_j


def chord(f_i: np.ndarray, l0: np.ndarray, w: np.ndarray, EA: np.ndarray) -> np.ndarray:
    """(n, 3) chord ``x_j - x_i`` of cables carrying ``f_i`` at node i (compatibility)."""
    f1, f2, f3, f6, H, Ti, Tj, lam = _scalars(f_i, l0, w)
    c = l0 / EA
    out = np.empty_like(f_i)
    out[:, 0] = -f1 * c - f1 / w * lam
    out[:, 1] = -f2 * c - f2 / w * lam
    out[:, 2] = -f3 * c + w * l0 * l0 / (2.0 * EA) + l0 * (w * l0 - 2.0 * f3) / (Ti + Tj)
    return out


def flexibility(f_i: np.ndarray, l0: np.ndarray, w: np.ndarray, EA: np.ndarray) -> np.ndarray:
    """(n, 3, 3) flexibility ``F = d(chord)/d(f_i)``: symmetric negative definite."""
    f1, f2, f3, f6, H, Ti, Tj, lam = _scalars(f_i, l0, w)
    c = l0 / EA
    a = -(f6 / Tj + f3 / Ti) / (H * H)
    b = 1.0 / Tj - 1.0 / Ti
    F = np.empty((len(l0), 3, 3))
    F[:, 0, 0] = -c - lam / w - f1 * f1 * a / w
    F[:, 1, 1] = -c - lam / w - f2 * f2 * a / w
    F[:, 0, 1] = F[:, 1, 0] = -f1 * f2 * a / w
    F[:, 0, 2] = F[:, 2, 0] = f1 * b / w
    F[:, 1, 2] = F[:, 2, 1] = f2 * b / w
    F[:, 2, 2] = -c - (f6 / Tj + f3 / Ti) / w
    return F


def chord_dl0(f_i: np.ndarray, l0: np.ndarray, w: np.ndarray, EA: np.ndarray) -> np.ndarray:
    """(n, 3) ``d(chord)/d(l0)`` at fixed ``f_i``: ``f_j * (1/EA + 1/Tj)``."""
    f_j = end_forces(f_i, l0, w)
    Tj = np.linalg.norm(f_j, axis=1)
    return f_j * (1.0 / EA + 1.0 / Tj)[:, None]


def tangent(f_i: np.ndarray, l0: np.ndarray, w: np.ndarray, EA: np.ndarray):
    """Element tangents at equilibrium forces ``f_i``.

    Returns
    -------
    K6 : (n, 6, 6) ``d(f_i, f_j)/d(x_i, x_j)`` = ``[[-K, K], [K, -K]]`` with ``K = F^-1``
        (positive semi-definite: ``-K`` is positive definite)
    dfdl0 : (n, 6) ``d(f_i, f_j)/d(l0)`` at fixed nodes: ``(-K g, K g + (0, 0, w))``
    """
    F = flexibility(f_i, l0, w, EA)
    K = np.linalg.inv(F)
    g = chord_dl0(f_i, l0, w, EA)
    Kg = np.einsum("nij,nj->ni", K, g)
    K6 = np.empty((len(l0), 6, 6))
    K6[:, :3, :3] = -K
    K6[:, :3, 3:] = K
    K6[:, 3:, :3] = K
    K6[:, 3:, 3:] = -K
    dfdl0 = np.empty((len(l0), 6))
    dfdl0[:, :3] = -Kg
    dfdl0[:, 3:] = Kg
    dfdl0[:, 5] += w
    return K6, dfdl0


def initial_forces(chord_m: np.ndarray, l0: np.ndarray, w: np.ndarray, EA: np.ndarray) -> np.ndarray:
    """(n, 3) starting forces for `solve_forces`.

    Taut elements (chord longer than l0) start from the truss force
    ``T = EA (L/l0 - 1)``, ``f_i = -T l/L + (0, 0, w l0 / 2)``. Slack ones use the
    parabolic-cable estimate of Jayaraman & Knudson (1981), ``lambda`` from the length
    excess, which keeps H positive.
    """
    L = np.linalg.norm(chord_m, axis=1)
    lh = np.hypot(chord_m[:, 0], chord_m[:, 1])
    T = EA * (L / l0 - 1.0)
    f = -T[:, None] * chord_m / L[:, None]
    f[:, 2] += 0.5 * w * l0
    slack = ~(T > 1e-3 * w * l0)
    if np.any(slack):
        lam2 = 3.0 * (l0[slack] ** 2 - chord_m[slack, 2] ** 2) / lh[slack] ** 2 - 1.0
        lam = np.sqrt(np.where(lam2 > 0.04, lam2, 0.04))
        ws = w[slack]
        f[slack, 0] = -ws * chord_m[slack, 0] / (2.0 * lam)
        f[slack, 1] = -ws * chord_m[slack, 1] / (2.0 * lam)
        f[slack, 2] = 0.5 * ws * (-chord_m[slack, 2] / np.tanh(lam) + l0[slack])
    return f


def _planar_residual(H, f3, l0, w, EA, lh_t, lz_t):
    """Residual and 2x2 Jacobian of the in-plane compatibility in (H, f3)."""
    f6 = w * l0 - f3
    Ti = np.sqrt(H * H + f3 * f3)
    Tj = np.sqrt(H * H + f6 * f6)
    lam = log_term(f3, f6, H, Ti, Tj, w * l0)
    c = l0 / EA
    r_h = H * c + H / w * lam - lh_t
    r_z = -f3 * c + w * l0 * l0 / (2.0 * EA) + l0 * (w * l0 - 2.0 * f3) / (Ti + Tj) - lz_t
    s = f6 / Tj + f3 / Ti
    j_hH = c + lam / w - s / w
    j_hV = H / w * (1.0 / Ti - 1.0 / Tj)
    j_zH = H / w * (1.0 / Tj - 1.0 / Ti)
    j_zV = -c - s / w
    return r_h, r_z, j_hH, j_hV, j_zH, j_zV


def solve_forces(
    chord_m: np.ndarray,
    l0: np.ndarray,
    w: np.ndarray,
    EA: np.ndarray,
    f_guess: np.ndarray | None = None,
    max_iterations: int = 60,
) -> tuple[np.ndarray, int]:
    """Forces ``f_i`` (n, 3) that make the cables span ``chord_m`` (element solve).

    Newton on the in-plane compatibility in the unknowns (H, f3): the horizontal force is
    anti-parallel to the horizontal chord, so solving in the vertical plane of the chord
    cannot flip its direction; H is kept positive (a step may at most divide it by 10) and
    each step is halved until the residual decreases. Iterates to round-off (the static
    residuals are asked to 1e-7 N, and a 0.25 m element of EA = 1.44e7 N turns 1e-15 m
    of chord error into 6e-8 N).

    Returns ``(f_i, iterations)``. Raises `ConvergenceError` naming the worst element.
    """
    n = len(l0)
    lh_t = np.hypot(chord_m[:, 0], chord_m[:, 1])
    if np.any(lh_t <= 0):
        raise ValueError("cable element with a vertical chord: use a truss element")
    lz_t = chord_m[:, 2]
    ex, ey = chord_m[:, 0] / lh_t, chord_m[:, 1] / lh_t
    if f_guess is None:
        f_guess = initial_forces(chord_m, l0, w, EA)
    H = np.abs(f_guess[:, 0] * ex + f_guess[:, 1] * ey)
    H = np.where(H > 0, H, 1e-3 * w * l0 + 1.0)
    V = f_guess[:, 2].copy()
    scale = lh_t + np.abs(lz_t) + l0
    tol = 4e-16 * scale
    r_h, r_z, *_ = _planar_residual(H, V, l0, w, EA, lh_t, lz_t)
    res = np.hypot(r_h, r_z)
    active = np.ones(n, dtype=bool)
    it = 0
    for it in range(1, max_iterations + 1):
        idx = np.nonzero(active)[0]
        if idx.size == 0:
            it -= 1
            break
        h, v = H[idx], V[idx]
        a = (l0[idx], w[idx], EA[idx], lh_t[idx], lz_t[idx])
        rh, rz, jhH, jhV, jzH, jzV = _planar_residual(h, v, *a)
        det = jhH * jzV - jhV * jzH
        dH = -(jzV * rh - jhV * rz) / det
        dV = -(-jzH * rh + jhH * rz) / det
        step = np.ones_like(h)
        # Keep H positive: at most a tenfold reduction per step.
        too_far = h + dH < 0.1 * h
        step[too_far] = (0.9 * h[too_far]) / np.abs(dH[too_far])
        r0 = res[idx]
        new_res = np.full_like(h, np.inf)
        hn, vn = h, v
        for _ in range(30):  # backtracking
            hn = h + step * dH
            vn = v + step * dV
            rh2, rz2, *_ = _planar_residual(hn, vn, *a)
            new_res = np.hypot(rh2, rz2)
            bad = ~(new_res < r0) & (r0 > tol[idx])
            if not np.any(bad):
                break
            step[bad] *= 0.5
        improved = new_res < r0
        H[idx] = np.where(improved, hn, h)
        V[idx] = np.where(improved, vn, v)
        res[idx] = np.where(improved, new_res, r0)
        # Done at round-off, or when no step improves a residual that is near it.
        done = (res[idx] <= tol[idx]) | (~improved & (res[idx] <= 1e3 * tol[idx]))
        active[idx[done]] = False
    if np.any(active) and np.any(res[active] > 1e3 * tol[active]):
        k = int(np.argmax(np.where(active, res / scale, -1.0)))
        raise ConvergenceError(
            f"cable element solve did not converge: element {k}, chord {chord_m[k].tolist()} m, "
            f"l0 {l0[k]:.9g} m, residual {res[k]:.3e} m after {max_iterations} iterations"
        )
    f = np.empty((n, 3))
    f[:, 0] = -H * ex
    f[:, 1] = -H * ey
    f[:, 2] = V
    return f, it
