"""Run a reference model at its speeds and compare its statistics with the acceptance ranges.

    result = run_validation("en50318", backend="taichi")
    result.table      # model, speed_kmh, quantity, value, low, high, passed (one row each)
    result.passed     # True only when every quantity of every speed passes

Steps: the catenary preset is meshed (`Numerics`) and shaped (TCUD, no irregularity); the
pantograph is tuned to the model's static force at each speed; all speeds run in one
`sweep.dynamics.batch.run_cases` call over the whole tension section; the contact force is
low-passed 0-20 Hz and evaluated over the analysis section (`sweep.stats.force_statistics`);
``max_uplift_mm`` is the largest uplift over the run of the steady arms inside the analysis
section (closed interval: both end supports count).

A case that fails (divergence) gives NaN values, which never pass.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import pandas as pd

from sweep.catenary.design import CatenaryDesign
from sweep.dynamics.batch import CaseResult, CaseSpec, run_cases
from sweep.dynamics.methods import solve_static_state
from sweep.dynamics.types import DynamicsSettings
from sweep.pantograph.tuning import tune_uplift
from sweep.statics.tcud import StaticState
from sweep.stats.case import case_statistics
from sweep.stats.contact import force_filter
from sweep.validation.models import MODELS, VALIDATION_NUMERICS, Numerics, ValidationModel, steady_arm_stiffness_N_m
from sweep.validation.ranges import QUANTITIES, in_range

TABLE_COLUMNS = ("model", "speed_kmh", "quantity", "value", "low", "high", "passed")


@dataclass
class SpeedRun:
    """One speed of a validation run."""

    speed_kmh: float
    static_force_N: float
    result: CaseResult
    window_m: tuple[float, float]
    run_m: tuple[float, float]
    values: dict[str, float]

    @property
    def ok(self) -> bool:
        return self.result.ok


@dataclass
class ValidationResult:
    model: ValidationModel
    numerics: Numerics
    settings: DynamicsSettings
    backend: str
    runs: list[SpeedRun]
    table: pd.DataFrame
    tcud_wall_s: float
    wall_s: float
    info: dict = field(default_factory=dict)

    @property
    def has_ranges(self) -> bool:
        return self.model.ranges is not None

    @property
    def passed(self) -> bool:
        """Every quantity of every speed inside its range (False without ranges)."""
        return self.has_ranges and bool(self.table["passed"].fillna(False).astype(bool).all())

    @property
    def failures(self) -> pd.DataFrame:
        t = self.table
        return t[~t["passed"].fillna(False).astype(bool)] if self.has_ranges else t.iloc[:0]


def dynamics_settings(model: ValidationModel, state: StaticState, numerics: Numerics,
                      **overrides) -> DynamicsSettings:
    """`DynamicsSettings` of ``model`` (its preset's dynamic choices) with ``overrides``."""
    d = model.dynamics
    s = DynamicsSettings(
        time_step_s=numerics.time_step_s,
        contact_stiffness_N_m=d.contact_stiffness_N_m,
        rayleigh_alpha_1_s=d.rayleigh_alpha_1_s,
        rayleigh_beta_s=d.rayleigh_beta_s,
        steady_arm_stiffness_N_m=steady_arm_stiffness_N_m(model, state),
    )
    return replace(s, **overrides) if overrides else s


def quantities(result: CaseResult, dt_s: float, window_m: tuple[float, float],
               cutoff_hz: float = 20.0) -> dict[str, float]:
    """The `QUANTITIES` of one case (NaN for every one when the case failed), by the sweep's
    own evaluation (`sweep.stats.case.case_statistics`); ``cutoff_hz`` of the low-pass
    (other values for sensitivity only). ``dt_s`` must be the case's time step."""
    if not result.ok:
        return {q: float("nan") for q in QUANTITIES}
    if dt_s != result.output.time_step_s:
        raise ValueError(f"time step {dt_s} s is not the case's {result.output.time_step_s} s")
    s, _ = case_statistics(result.output, window_m, force_filter(cutoff_hz))
    return {q: float(s[q]) for q in QUANTITIES}


def run_validation(model: str | ValidationModel = "en50318", backend: str = "taichi", arch: str = "cpu",
                   numerics: Numerics = VALIDATION_NUMERICS, speeds_kmh: tuple[float, ...] | None = None,
                   run_m: tuple[float, float] | None = None, static_force_N: float | None = None,
                   design: CatenaryDesign | None = None, **setting_overrides) -> ValidationResult:
    """Run ``model`` (a name of `MODELS` or a `ValidationModel`) and tabulate it.

    backend, arch : as `sweep.dynamics.batch.run_cases`
    numerics : mesh and time step (default: the converged `VALIDATION_NUMERICS`)
    speeds_kmh, run_m, static_force_N, design : override the model's speeds, run extent,
        static force and catenary design (sensitivity studies only; the validation uses the
        model's)
    setting_overrides : fields of `DynamicsSettings` to override (sensitivity studies only)
    """
    t_all = time.perf_counter()
    m = MODELS[model] if isinstance(model, str) else model
    design = design if design is not None else m.design()
    t0 = time.perf_counter()
    state = solve_static_state(design, numerics.contact_element_m, numerics.messenger_element_m)
    tcud_wall = time.perf_counter() - t0
    settings = dynamics_settings(m, state, numerics, **setting_overrides)
    window = m.analysis_window_m(design)
    run = run_m if run_m is not None else m.run_m(design)
    speeds = tuple(float(v) for v in (speeds_kmh or m.speeds_kmh))
    specs, forces = [], []
    for v in speeds:
        f = float(static_force_N) if static_force_N is not None else float(m.static_force_N(v))
        p = tune_uplift(m.pantograph(), v, f)
        forces.append(f)
        specs.append(CaseSpec(f"{m.name}-{v:g}", state, p, v, run[0], run[1], settings=settings))
    results = run_cases(specs, backend=backend, arch=arch)
    runs, rows = [], []
    for v, f, r in zip(speeds, forces, results):
        vals = quantities(r, settings.time_step_s, window)
        runs.append(SpeedRun(v, f, r, window, run, vals))
        rng = m.ranges.get(v) if m.ranges is not None else None
        for q in QUANTITIES:
            if rng is not None and q in rng:
                lo, hi = rng[q]
                ok = in_range(vals[q], lo, hi)
            else:
                lo, hi, ok = float("nan"), float("nan"), None
            rows.append((m.name, v, q, vals[q], lo, hi, ok))
    table = pd.DataFrame(rows, columns=list(TABLE_COLUMNS))
    table["passed"] = table["passed"].astype("boolean")
    backend_used = results[0].backend if results else backend
    info = {
        "steady_arm_stiffness_N_m": settings.steady_arm_stiffness_N_m,
        "analysis_window_m": list(window),
        "run_m": list(run),
        "static_force_N": dict(zip([f"{v:g}" for v in speeds], forces)),
        "case_wall_s": {f"{v:g}": r.wall_s for v, r in zip(speeds, results)},
        "errors": {f"{v:g}": r.error for v, r in zip(speeds, results) if not r.ok},
        "n_nodes": int(state.mesh.n_nodes),
    }
    return ValidationResult(m, numerics, settings, backend_used, runs, table, tcud_wall,
                            time.perf_counter() - t_all, info)
