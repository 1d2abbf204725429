"""Truss (bar) element for droppers and steady arms, vectorised over elements.

``L = |x_j - x_i|``, ``e = (x_j - x_i)/L``. The axial force is
``T = EA (L - l0)/l0 + k (L - l0)``: give either ``EA`` (N) or a spring stiffness ``k``
(N/m, then the bar behaves as ``EA = k l0``) per element, the other zero. A tension-only
element (a dropper) carries ``T = 0`` when ``L <= l0`` (slack). Forces follow the cable
element's convention: ``f_i = -T e`` is the force applied *to the bar* at node i,
``f_j = T e`` at node j. Tangent (docs/model.md#truss-element)::

    k3 = (dT/dL) e e^T + (T/L)(I - e e^T),   K6 = [[k3, -k3], [-k3, k3]]

and ``d(f_i, f_j)/d(l0) = (-e, e) dT/dl0`` with ``dT/dl0 = -EA L/l0^2 - k``.
Shapes: ``x_i, x_j`` are ``(n, 3)``; ``l0, EA, k`` are ``(n,)``.
"""

from __future__ import annotations

import numpy as np


def axial_force(
    x_i: np.ndarray,
    x_j: np.ndarray,
    l0: np.ndarray,
    EA: np.ndarray,
    k: np.ndarray,
    tension_only: np.ndarray | bool = False,
):
    """Axial force ``T`` (n,), length ``L`` (n,), unit vector ``e`` (n, 3), and the mask of
    elements that carry load (not slack)."""
    d = x_j - x_i
    L = np.linalg.norm(d, axis=1)
    e = d / L[:, None]
    T = (EA / l0 + k) * (L - l0)
    active = ~(np.asarray(tension_only) & (L <= l0))
    T = np.where(active, T, 0.0)
    return T, L, e, active


def forces(x_i, x_j, l0, EA, k, tension_only=False) -> tuple[np.ndarray, np.ndarray]:
    """(f_i, f_j), each (n, 3): forces applied to the bars at their nodes."""
    T, _, e, _ = axial_force(x_i, x_j, l0, EA, k, tension_only)
    f_j = T[:, None] * e
    return -f_j, f_j


def tangent(x_i, x_j, l0, EA, k, tension_only=False):
    """(K6 (n, 6, 6), dfdl0 (n, 6)); slack elements give zeros."""
    T, L, e, active = axial_force(x_i, x_j, l0, EA, k, tension_only)
    dT_dL = np.where(active, EA / l0 + k, 0.0)
    ee = np.einsum("ni,nj->nij", e, e)
    k3 = dT_dL[:, None, None] * ee + (T / L)[:, None, None] * (np.eye(3)[None] - ee)
    K6 = np.empty((len(l0), 6, 6))
    K6[:, :3, :3] = k3
    K6[:, 3:, 3:] = k3
    K6[:, :3, 3:] = -k3
    K6[:, 3:, :3] = -k3
    dT_dl0 = np.where(active, -EA * L / (l0 * l0) - k, 0.0)
    dfdl0 = np.concatenate([-e * dT_dl0[:, None], e * dT_dl0[:, None]], axis=1)
    return K6, dfdl0
