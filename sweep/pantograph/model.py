"""Lumped-mass chain pantograph (paper §4, Fig. 11; docs/model.md#pantograph-models).

Masses are numbered from the head (k = 0) down to the lowest frame mass (k = n-1).
Spring ``k_k`` and damper ``c_k`` join mass k to mass k+1; the last pair joins the lowest
mass to the car body (ground, at rest). Forces, all vertical, z up:

* static uplift ``f_up`` on the lowest mass,
* aerodynamic force ``k_p,k * v^2`` on mass k (v in m/s),
* the contact force ``-f_c`` on the head.

Gravity is not applied: ``f_up`` is the net static uplift of the mechanism (its weight is
balanced inside it), as in the paper's Table 2 model. At a constant speed the static
contact force is therefore ``f_static = f_up + sum_k k_p,k v^2``.

The dynamic unknowns are the displacements ``w`` (n,) from the static position under
``f_static``; the equations are ``M w'' + C w' + K w = e_0 (f_static - f_c)``
(`matrices`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

KMH_PER_M_S = 3.6


@dataclass(frozen=True)
class Pantograph:
    """A lumped-mass chain pantograph (head first).

    mass_kg : (n,) masses m_k, head first
    stiffness_N_m : (n,) k_k between mass k and k+1 (the last one to the car body)
    damping_Ns_m : (n,) c_k, placed as the springs
    uplift_N : static uplift f_up on the lowest mass
    aero_Ns2_m2 : (n,) aerodynamic coefficients k_p,k (force k_p,k v^2 upward, v in m/s)
    """

    name: str
    mass_kg: tuple[float, ...]
    stiffness_N_m: tuple[float, ...]
    damping_Ns_m: tuple[float, ...]
    uplift_N: float
    aero_Ns2_m2: tuple[float, ...] = ()
    source: str = ""

    def __post_init__(self):
        n = len(self.mass_kg)
        aero = self.aero_Ns2_m2 or (0.0,) * n
        object.__setattr__(self, "aero_Ns2_m2", tuple(float(a) for a in aero))
        for name in ("stiffness_N_m", "damping_Ns_m", "aero_Ns2_m2"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"pantograph {self.name}: {name} needs {n} values (one per mass)")
        if n < 1 or min(self.mass_kg) <= 0:
            raise ValueError(f"pantograph {self.name}: masses must be positive")

    @property
    def n_masses(self) -> int:
        return len(self.mass_kg)

    def _chain(self, values: tuple[float, ...]) -> np.ndarray:
        """(n, n) matrix of a chain of two-node links, the last one to ground."""
        n = self.n_masses
        A = np.zeros((n, n))
        for k, c in enumerate(values):
            A[k, k] += c
            if k + 1 < n:
                A[k + 1, k + 1] += c
                A[k, k + 1] -= c
                A[k + 1, k] -= c
        return A

    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(M (n,) diagonal, C (n, n), K (n, n))``."""
        return (
            np.asarray(self.mass_kg, float),
            self._chain(self.damping_Ns_m),
            self._chain(self.stiffness_N_m),
        )

    def aero_force_N(self, speed_m_s: float) -> np.ndarray:
        """(n,) aerodynamic forces ``k_p,k v^2``."""
        return np.asarray(self.aero_Ns2_m2, float) * speed_m_s**2

    def static_contact_force_N(self, speed_kmh: float) -> float:
        """``f_up + sum_k k_p,k v^2`` at ``speed_kmh``."""
        return float(self.uplift_N + self.aero_force_N(speed_kmh / KMH_PER_M_S).sum())

    def with_uplift(self, uplift_N: float) -> "Pantograph":
        return replace(self, uplift_N=float(uplift_N))
