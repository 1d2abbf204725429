"""The stable facade of the linearised backends: cases on the linearised model
(`sweep.dynamics.linear_model`) prepared, run by the numpy twin or by the Taichi kernels.
It re-exports the public names of the modules that do the work, so that imports from here
keep working; new code may import from those directly:

`sweep.dynamics.prepare`
    `PreparedCase`, `Track`, `prepare`, `prepare_all`: contact tables, pantograph matrices
    and the static start-up of each case
`sweep.dynamics.twin`
    the numpy twin of the kernels in their stages (`TwinState`, `Head`, `rhs`, ...,
    `step`), one path for any number of pantographs, `run_prepared_numpy`, `run_numpy`;
    the module docstring writes one step out
`sweep.dynamics.taichi_dispatch`
    `run_prepared_taichi`, `run_taichi`: the kernels (`kernels.newmark_batch`) on prepared
    cases
"""

from sweep.dynamics.prepare import STARTUP_STEPS, PreparedCase, Track, prepare, prepare_all, sa_uplift
from sweep.dynamics.taichi_dispatch import run_prepared_taichi, run_taichi
from sweep.dynamics.twin import (Head, TwinState, columns, compliance, contact_heads, geometric, initial_record,
                                 output_of, pantograph_rhs, remainder, rhs, run_numpy, run_prepared_numpy, slack, solve,
                                 step, update)

__all__ = [
    "STARTUP_STEPS", "Head", "PreparedCase", "Track", "TwinState", "columns", "compliance", "contact_heads",
    "geometric", "initial_record", "output_of", "pantograph_rhs", "prepare", "prepare_all", "remainder", "rhs",
    "run_numpy", "run_prepared_numpy", "run_prepared_taichi", "run_taichi", "sa_uplift", "slack", "solve", "step",
    "update",
]
