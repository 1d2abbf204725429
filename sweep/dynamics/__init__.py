"""Pantograph-catenary dynamics.

`reference`: the full nonlinear numpy/scipy reference solver (`simulate`), one case at a time;
`linear_model`, `prepare`, `twin` and `taichi_dispatch` (their facade: `linearised`): the
linearised model, its preparation, the numpy twin of the Taichi kernels
(`kernels.newmark_batch`) and the dispatch to them; `batch.run_cases`: many cases on any of these
backends; `methods`: the three methods of a case, their inputs (static state, ``z_r``
profile) and the static state solve.
"""

from sweep.dynamics.methods import METHODS, LinearProfile, prepare_case
from sweep.dynamics.newmark import LinearSystem, NewmarkScheme, NewtonSettings, integrate, newmark_step
from sweep.dynamics.reference import CoupledSystem, simulate
from sweep.dynamics.types import DynamicsSettings, LinearisedSettings

__all__ = [
    "METHODS", "CoupledSystem", "DynamicsSettings", "LinearisedSettings", "LinearProfile",
    "LinearSystem", "NewmarkScheme", "NewtonSettings", "integrate", "newmark_step", "prepare_case", "simulate",
]
