"""One interface for running many dynamic cases, whatever the backend.

    specs = [CaseSpec(case_id, state, pantograph, speed_kmh, start_x_m, end_x_m, z_r, settings), ...]
    results = run_cases(specs, backend="taichi", arch="cpu")   # list[CaseResult], same order

Backends
    ``"taichi"``    the batched kernels (`kernels.newmark_batch`) of the linearised model
                    (`sweep.dynamics.linear_model`): many cases per launch, ``arch`` cpu/cuda
    ``"numpy"``     the numpy/scipy twin of that same algorithm, one case at a time
                    (`sweep.dynamics.twin`); the kernels are tested against it
    ``"reference"`` the full nonlinear reference solver (`sweep.dynamics.reference`), one case
                    at a time; the linearised model is tested against it

A case that fails (divergence, bad input) comes back with ``status == "failed"`` and its
error; the other cases are unaffected. Every backend returns the same `CaseOutput` fields.
"""

from __future__ import annotations

from sweep.dynamics.common import one_at_a_time
from sweep.dynamics.types import (BACKENDS, CASE_ERRORS, CaseOutput, CaseResult, CaseSpec, DynamicsSettings,
                                  error_text)

# The interface: the types live in `sweep.dynamics.types`, imported here for the callers.
__all__ = ["BACKENDS", "CASE_ERRORS", "CaseOutput", "CaseResult", "CaseSpec", "DynamicsSettings", "error_text",
           "one_at_a_time", "run_cases"]


def _reference_one(spec: CaseSpec) -> CaseOutput:
    from sweep.dynamics.reference import simulate

    return simulate(spec.state, spec.pantograph, spec.speed_kmh, spec.start_x_m, spec.end_x_m, spec.settings,
                    z_r=spec.z_r, pantograph_offsets_m=spec.pantograph_offsets_m)


def run_cases(specs: list[CaseSpec], backend: str = "taichi", arch: str = "cpu",
              max_batch: int = 64, monitor=None) -> list[CaseResult]:
    """Run ``specs`` with ``backend`` (see the module docstring); results in input order.
    ``monitor`` (`kernels.suspend.Monitor`): taichi: told of every chunk of the time loop,
    may stop the batch between chunks (`kernels.suspend.Suspended`) and continue one stopped
    earlier; numpy and reference: told of every case done."""
    if backend not in BACKENDS:
        raise ValueError(f"unknown dynamics backend {backend!r}: one of {BACKENDS}")
    if backend == "reference":
        return one_at_a_time(specs, _reference_one, backend, monitor=monitor)
    if backend == "numpy":
        from sweep.dynamics.twin import run_numpy

        return run_numpy(specs, monitor=monitor)
    from sweep.dynamics.taichi_dispatch import run_taichi

    return run_taichi(specs, arch=arch, max_batch=max_batch, monitor=monitor)
