"""Newmark time integration with Newton iterations (docs/model.md#time-integration).

The scheme relates the displacement ``u`` at ``t_{n+1}`` to its velocity and acceleration::

    a = (u - u_n) / (beta dt^2) - v_n / (beta dt) - (1/(2 beta) - 1) a_n
    v = v_n + dt ((1 - gamma) a_n + gamma a)

so ``da/du = 1/(beta dt^2)`` and ``dv/du = gamma/(beta dt)``. Average acceleration
(beta = 1/4, gamma = 1/2, the default) is unconditionally stable, second-order accurate and
has no numerical dissipation. Each step solves ``R(u) = M a + C v + F_int(u) - F_ext = 0``
by Newton, starting from the constant-acceleration predictor
``u = u_n + dt v_n + dt^2/2 a_n``.

The system is any object with ``residual_and_jacobian(t, u, v, a, c_mass, c_damping)``
returning ``R`` (n,) and ``J = c_mass M + c_damping C + dF_int/du`` (dense (n, n),
scipy sparse, or a zero-argument callable returning one: assembled only when needed), so that the same core integrates one degree of freedom (the tests) and the
catenary with its pantograph (`sweep.dynamics.reference`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from sweep.errors import ConvergenceError


class NewmarkSystem(Protocol):
    def residual_and_jacobian(self, t: float, u: np.ndarray, v: np.ndarray, a: np.ndarray,
                              c_mass: float, c_damping: float): ...


@dataclass(frozen=True)
class NewmarkScheme:
    """Newmark parameters; the default is average acceleration (trapezoidal rule)."""

    beta: float = 0.25
    gamma: float = 0.5

    def coefficients(self, dt: float) -> tuple[float, float]:
        """``(da/du, dv/du)`` = ``(1/(beta dt^2), gamma/(beta dt))``."""
        return 1.0 / (self.beta * dt * dt), self.gamma / (self.beta * dt)

    def kinematics(self, u, u_n, v_n, a_n, dt):
        """``(v, a)`` at ``t_{n+1}`` for the displacement ``u``."""
        a = (u - u_n) / (self.beta * dt * dt) - v_n / (self.beta * dt) - (0.5 / self.beta - 1.0) * a_n
        v = v_n + dt * ((1.0 - self.gamma) * a_n + self.gamma * a)
        return v, a

    def predict(self, u_n, v_n, a_n, dt):
        return u_n + dt * v_n + 0.5 * dt * dt * a_n


@dataclass(frozen=True)
class NewtonSettings:
    """Newton convergence of one step.

    Converged when ``max|R| <= force_tolerance``, or when the last increment
    ``max|du| <= displacement_tolerance`` and ``max|R| <= round_off_factor *
    force_tolerance`` (the round-off floor of stiff elements: a 1e-15 m chord error of a
    0.25 m contact-wire element is already 6e-8 N). At most ``max_iterations`` linear
    solves per step. The defaults are the reference solver's (`DynamicsSettings.newton`):
    1e-4 N is 1e-6 of a contact force (1e-6 N changes no output digit and costs a third more
    iterations)."""

    force_tolerance: float = 1e-4
    displacement_tolerance: float = 1e-9
    max_iterations: int = 20
    round_off_factor: float = 1e3


def _solve(J, rhs: np.ndarray) -> np.ndarray:
    if callable(J):  # a lazily assembled matrix
        J = J()
    if sp.issparse(J):
        return spla.spsolve(J.tocsc() if not sp.isspmatrix_csc(J) else J, rhs)
    return np.linalg.solve(np.atleast_2d(J), rhs)


def newmark_step(system: NewmarkSystem, t_next: float, dt: float, u_n: np.ndarray, v_n: np.ndarray,
                 a_n: np.ndarray, scheme: NewmarkScheme = NewmarkScheme(),
                 newton: NewtonSettings = NewtonSettings()):
    """One Newmark step to ``t_next = t_n + dt``.

    Returns ``(u, v, a, iterations)`` (iterations = linear solves). Raises
    `ConvergenceError` when Newton does not converge or produces a non-finite value.
    """
    c_m, c_c = scheme.coefficients(dt)
    u = scheme.predict(u_n, v_n, a_n, dt)
    du_max = np.inf
    for it in range(newton.max_iterations + 1):
        v, a = scheme.kinematics(u, u_n, v_n, a_n, dt)
        R, J = system.residual_and_jacobian(t_next, u, v, a, c_m, c_c)
        r_max = float(np.max(np.abs(R))) if R.size else 0.0
        if not np.isfinite(r_max):
            raise ConvergenceError(f"non-finite residual at t = {t_next:.6g} s (Newton iteration {it})")
        if r_max <= newton.force_tolerance or (
            du_max <= newton.displacement_tolerance and r_max <= newton.round_off_factor * newton.force_tolerance
        ):
            return u, v, a, it
        if it == newton.max_iterations:
            break
        du = _solve(J, -R)
        if not np.all(np.isfinite(du)):
            raise ConvergenceError(f"singular or non-finite Newton system at t = {t_next:.6g} s")
        u = u + du
        du_max = float(np.max(np.abs(du))) if du.size else 0.0
    raise ConvergenceError(
        f"Newmark-Newton did not converge at t = {t_next:.6g} s in {newton.max_iterations} iterations: "
        f"max residual {r_max:.3e}, last max increment {du_max:.3e}"
    )


@dataclass
class LinearSystem:
    """``M u'' + C u' + K u = f(t)`` with constant dense matrices (tests, the pantograph
    alone). ``force`` is a callable ``t -> (n,)``."""

    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    force: object

    def residual_and_jacobian(self, t, u, v, a, c_mass, c_damping):
        M, C, K = (np.atleast_2d(np.asarray(A, float)) for A in (self.M, self.C, self.K))
        R = M @ a + C @ v + K @ u - np.atleast_1d(self.force(t))
        return R, c_mass * M + c_damping * C + K


def integrate(system: NewmarkSystem, u0, v0, dt: float, n_steps: int, scheme: NewmarkScheme = NewmarkScheme(),
              newton: NewtonSettings = NewtonSettings(), a0=None, t0: float = 0.0):
    """Integrate ``n_steps`` steps; ``a0`` defaults to the acceleration that satisfies the
    equation at ``t0`` (requires a `LinearSystem`-like ``M``). Returns ``(t, U, V, A)``
    with a leading time axis of length ``n_steps + 1``."""
    u, v = np.atleast_1d(np.asarray(u0, float)).copy(), np.atleast_1d(np.asarray(v0, float)).copy()
    if a0 is None:
        R, _ = system.residual_and_jacobian(t0, u, v, np.zeros_like(u), 0.0, 0.0)
        a = np.linalg.solve(np.atleast_2d(system.M), -R)
    else:
        a = np.atleast_1d(np.asarray(a0, float)).copy()
    out_u, out_v, out_a = [u], [v], [a]
    for k in range(n_steps):
        u, v, a, _ = newmark_step(system, t0 + (k + 1) * dt, dt, u, v, a, scheme, newton)
        out_u.append(u)
        out_v.append(v)
        out_a.append(a)
    t = t0 + dt * np.arange(n_steps + 1)
    return t, np.array(out_u), np.array(out_v), np.array(out_a)
