"""Mean contact-force targets and the static-uplift tuning (docs/model.md#mean-contact-force-targets).

Targets, v in km/h [source, secondary]:

* ``"en50367_ac"`` (default): ``0.00097 v^2 + 70`` N (EN 50367, AC),
* ``"tsi_ac"``: ``0.00047 v^2 + 90`` N (also quoted as the TSI / EN 50367 AC target),
* a number: a constant mean force in N.

`tune_uplift` sets ``f_up`` so that the *static* contact force
``f_up + sum_k k_p,k v^2`` equals the target. The dynamic mean equals the static force
only approximately: while contact is never lost the penalty force is linear in the
displacements, and over a long run the pantograph's spring and damper forces (and its
inertia) average out, so the mean contact force tends to the static pre-load; what is left
is the mean head displacement times the ground spring (k2 (w_1 mean), small for soft
frames) and the finite-run averages of the damper and inertia forces. The tests measure
the difference.
"""

from __future__ import annotations

from sweep.pantograph.model import KMH_PER_M_S, Pantograph

TARGET_CURVES = ("en50367_ac", "tsi_ac")


def target_mean_force_N(speed_kmh: float, target: str | float = "en50367_ac") -> float:
    """Target mean contact force (N) at ``speed_kmh``."""
    if isinstance(target, (int, float)):
        return float(target)
    v = float(speed_kmh)
    if target == "en50367_ac":
        return 0.00097 * v * v + 70.0
    if target == "tsi_ac":
        return 0.00047 * v * v + 90.0
    raise ValueError(f"unknown mean-force target {target!r}: one of {TARGET_CURVES} or a number (N)")


def tune_uplift(pantograph: Pantograph, speed_kmh: float, target: str | float = "en50367_ac") -> Pantograph:
    """The pantograph with ``f_up = target - sum_k k_p,k v^2`` (v = speed in m/s).

    Raises ValueError when the aerodynamic force alone exceeds the target (f_up < 0)."""
    f = target_mean_force_N(speed_kmh, target)
    aero = float(pantograph.aero_force_N(speed_kmh / KMH_PER_M_S).sum())
    f_up = f - aero
    if f_up < 0:
        raise ValueError(
            f"pantograph {pantograph.name}: aerodynamic force {aero:.1f} N at {speed_kmh} km/h "
            f"exceeds the target mean force {f:.1f} N"
        )
    return pantograph.with_uplift(f_up)
