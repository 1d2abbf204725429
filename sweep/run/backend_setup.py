"""What a dynamics backend asks of the processes that run its batches.

The executors (`sweep.run.executor`) know no backend: they ask `worker_setup` for the
set-up a worker process runs once, on the thread that will then run its batches, and
`check_arch` for the check to make before any case runs.

- ``taichi``: Taichi is initialised once per process for the run's arch
  (`kernels.runtime.init`), and Taichi compiles kernels only on the thread that
  initialised it; ``--arch cuda`` is probed first in a child process (one Taichi runtime per
  process, and the calling process may run batches itself).
- ``numpy`` and ``reference``: nothing.
"""

from __future__ import annotations

import functools
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass

from sweep.errors import InputError


@dataclass(frozen=True)
class WorkerSetup:
    """A set-up a worker process runs once (picklable: sent to Dask workers).

    name : unique per set-up (a Dask worker plugin's name); fn : the set-up itself, which
    raises where the worker cannot serve the backend."""

    name: str
    fn: Callable[[], object]


def worker_setup(backend: str, arch: str) -> WorkerSetup | None:
    if backend != "taichi":
        return None
    from kernels import runtime  # (imports no Taichi until init)

    return WorkerSetup(f"pantosweep-taichi-{arch}", functools.partial(runtime.init, arch))


def check_arch(backend: str, arch: str) -> None:
    """Raise `InputError` naming ``--arch`` when the backend cannot run on ``arch`` here."""
    if backend == "taichi" and arch == "cuda":
        probe_cuda()


def probe_cuda() -> None:
    """Fail before any case runs when ``--arch cuda`` cannot work here (checked in a child
    process: one Taichi runtime per process, and this one may run batches itself)."""
    code = ("from kernels import runtime\n"
            "try:\n    runtime.init('cuda')\nexcept runtime.ArchUnavailableError as e:\n"
            "    print(e)\n    raise SystemExit(3)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    if out.returncode != 0:
        lines = (out.stdout.strip().splitlines() or out.stderr.strip().splitlines() or ["unknown error"])
        raise InputError(f"--arch = 'cuda': {lines[-1]}")
