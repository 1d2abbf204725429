"""The reference models the dynamics are validated against (docs/model.md#reference-models).

    MODELS["en50318"]        EN 50318:2002 reference: en50318 catenary + pantograph, 250/300 km/h,
                             acceptance ranges (`sweep.validation.ranges`)
    MODELS["benchmark2015"]  2015 benchmark-like: benchmark2015 catenary + dsa380_like
                             pantograph, 250/320 km/h, statistics only (no ranges)

Every physical value comes from a preset: the catenary (`sweep.catenary.presets`), its
dynamic choices (`sweep.catenary.presets.REFERENCE_DYNAMICS`, with their reasons) and the
pantograph with its static force (`sweep.pantograph.presets`). Only the numerical settings
(`Numerics`) are set here; they were chosen by the convergence study in
docs/sensitivity.md.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from sweep.catenary.design import CatenaryDesign
from sweep.catenary.presets import PRESETS as CATENARY_PRESETS
from sweep.catenary.presets import REFERENCE_DYNAMICS, ReferenceDynamics
from sweep.pantograph.model import Pantograph
from sweep.pantograph.presets import (
    BENCHMARK2015_MEAN_FORCE_TARGET,
    EN50318_STATIC_FORCE_N,
    dsa380_like,
    en50318_reference,
)
from sweep.pantograph.tuning import target_mean_force_N
from sweep.statics.tcud import StaticState
from sweep.validation.ranges import EN50318_2002_RANGES


@dataclass(frozen=True)
class Numerics:
    """Discretisation of a validation run.

    contact_element_m, messenger_element_m : longest element of each wire (the messenger
        ``None`` = nodes at droppers and supports only, the mesh default)
    time_step_s : Newmark step

    The defaults are the converged settings of docs/sensitivity.md: against 0.0625 m /
    0.0625 m / 0.25 ms they move sigma by < 1 % and the extremes by < 1 N at 300 km/h,
    whereas the general defaults (0.25 m contact wire, messenger nodes at droppers only,
    1 ms) are 8 % low in sigma there: at 300 km/h (68 % of the 438 km/h wave speed) the
    EN 50318 model needs a finer mesh than the paper's catenary (docs/convergence_reference.md),
    and the messenger's own string modes between droppers (about 9 Hz for 6.5 m at 16 kN)
    need messenger nodes between the droppers.
    """

    contact_element_m: float = 0.125
    messenger_element_m: float | None = 0.25
    time_step_s: float = 5.0e-4

    def label(self) -> str:
        mw = "droppers only" if self.messenger_element_m is None else f"{self.messenger_element_m:g} m"
        return (f"contact-wire element {self.contact_element_m:g} m, messenger element {mw}, "
                f"time step {self.time_step_s * 1e3:g} ms")


VALIDATION_NUMERICS = Numerics()


@dataclass(frozen=True)
class ValidationModel:
    """A reference model: what to build, how to run it, what to compare with.

    static_force_N : speed (km/h) -> static contact force (N) the pantograph is tuned to
    ranges : speed -> quantity -> (low, high); ``None`` = statistics only
    """

    name: str
    title: str
    catenary_preset: str
    pantograph: Callable[[], Pantograph]
    speeds_kmh: tuple[float, ...]
    static_force_N: Callable[[float], float]
    ranges: dict[float, dict[str, tuple[float, float]]] | None
    reference: str

    @property
    def dynamics(self) -> ReferenceDynamics:
        return REFERENCE_DYNAMICS[self.catenary_preset]

    def design(self) -> CatenaryDesign:
        return CATENARY_PRESETS[self.catenary_preset]()

    def analysis_window_m(self, design: CatenaryDesign) -> tuple[float, float]:
        """Chainage of the analysis section (closed interval)."""
        first, last = self.dynamics.analysis_spans
        x = design.support_x_m
        return float(x[first]), float(x[last + 1])

    def run_m(self, design: CatenaryDesign) -> tuple[float, float]:
        """Start and end chainage of the pantograph's run."""
        margin = self.dynamics.run_margin_m
        return margin, float(design.length_m) - margin


def _benchmark_force(speed_kmh: float) -> float:
    return target_mean_force_N(speed_kmh, BENCHMARK2015_MEAN_FORCE_TARGET)


MODELS: dict[str, ValidationModel] = {
    "en50318": ValidationModel(
        name="en50318",
        title="EN 50318:2002 reference model",
        catenary_preset="en50318",
        pantograph=en50318_reference,
        speeds_kmh=(250.0, 300.0),
        static_force_N=lambda v: EN50318_STATIC_FORCE_N,
        ranges=EN50318_2002_RANGES,
        reference="EN 50318:2002 acceptance ranges, docs/model.md#en-50318-reference-model",
    ),
    "benchmark2015": ValidationModel(
        name="benchmark2015",
        title="2015 benchmark-like model",
        catenary_preset="benchmark2015",
        pantograph=dsa380_like,
        speeds_kmh=(250.0, 320.0),
        static_force_N=_benchmark_force,
        ranges=None,
        reference="statistics only: no acceptance ranges",
    ),
}


def steady_arm_stiffness_N_m(model: ValidationModel, state: StaticState) -> float:
    """Vertical spring of the registration points for ``model`` on ``state``.

    ``"geometric"``: the median over the steady arms of ``|F_y| / L``, ``F_y`` the lateral
    reaction of the arm on the wire in the static state (the stagger pull) and ``L`` the arm
    length (`sweep.catenary.presets.ReferenceDynamics`). A number is used as it is.
    """
    rule = model.dynamics.steady_arm_stiffness
    if not isinstance(rule, str):
        return float(rule)
    if rule != "geometric":
        raise ValueError(f"unknown steady-arm stiffness rule {rule!r}")
    mesh = state.mesh
    fy = np.abs(state.reaction_N[mesh.steady_arm_nodes, 1])
    if len(fy) == 0:
        return 0.0
    return float(np.median(fy) / mesh.design.steady_arm.length_m)
