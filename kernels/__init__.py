"""Taichi kernels of pantosweep (f64). `runtime` owns the one Taichi runtime per process;
`newmark_batch` integrates many linearised pantograph-catenary cases per launch. Their
numpy twin is `sweep.dynamics.twin.run_prepared_numpy`, in stages of the same names."""

from kernels import runtime as _runtime  # noqa: E402,F401  (sets Taichi's verbosity before any import of it)
