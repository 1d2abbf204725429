"""Pantograph-catenary dynamics.

`reference`: the full nonlinear numpy/scipy reference solver (`simulate`), one case at a time;
`linear_model` and `linearised`: the linearised model, its preparation and the numpy twin of
the Taichi kernels (`kernels.newmark_batch`); `batch.run_cases`: many cases on any of these
backends; `cases`: static states of the ideal and irregular geometries.
"""

from sweep.dynamics.cases import METHODS, LinearProfile, prepare_case
from sweep.dynamics.newmark import LinearSystem, NewmarkScheme, NewtonSettings, integrate, newmark_step
from sweep.dynamics.reference import CoupledSystem, simulate
from sweep.dynamics.types import DynamicsSettings, LinearisedSettings

__all__ = [
    "METHODS", "CoupledSystem", "DynamicsSettings", "LinearisedSettings", "LinearProfile",
    "LinearSystem", "NewmarkScheme", "NewtonSettings", "integrate", "newmark_step", "prepare_case", "simulate",
]
