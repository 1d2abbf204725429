"""The one Taichi runtime of this process: f64, no fast-math, on the CPU or a CUDA GPU.

``ti.init(arch=ti.gpu)`` can crash on a machine without a display, so CUDA is asked for
explicitly and checked: Taichi silently falls back to the CPU when CUDA is missing, which
here is an error (a user who asks for ``cuda`` must not get CPU timings by surprise).
Taichi allows one runtime per process; asking for a second arch is an error too (run a
second process: the sweep's executors give each worker its own runtime).

Taichi's start-up output (the ``[Taichi] version ...`` banner printed on ``import taichi``,
the ``[I ...] [shell.py...] Graphical python shell detected`` log line it adds when
``sys.stdout`` is wrapped, e.g. under a progress bar, and ``[Taichi] Starting on arch=...``
printed by ``ti.init``) is off unless `set_verbose` (the CLI's ``--verbose``) or the
environment variable ``PANTOSWEEP_VERBOSE=1`` turns it on. The setting lives in environment
variables, so worker processes started afterwards (spawn pools, Dask LocalCluster workers)
inherit it.
"""

from __future__ import annotations

import contextlib
import io
import os

ARCHS = ("cpu", "cuda")
_current: str | None = None

VERBOSE_ENV = "PANTOSWEEP_VERBOSE"
# Read by Taichi when it is imported: no banner; no Python print buffer (which is what logs
# the "shell detected" line; it only matters for print() inside kernels, which ours have not).
_QUIET_ENV = {"ENABLE_TAICHI_HEADER_PRINT": "0", "TI_ENABLE_PYBUF": "0"}


def is_verbose() -> bool:
    """Whether Taichi's start-up output is shown (``PANTOSWEEP_VERBOSE=1``)."""
    return os.environ.get(VERBOSE_ENV, "").strip().lower() in ("1", "true", "yes", "on")


def set_verbose(flag: bool) -> None:
    """Show (``True``) or hide (``False``, the default) Taichi's start-up output in this
    process and in the processes it starts afterwards.

    Call it before taichi is imported (the banner is printed on import; `init` reads the
    setting for its own line). It sets ``PANTOSWEEP_VERBOSE`` and Taichi's
    ``ENABLE_TAICHI_HEADER_PRINT`` / ``TI_ENABLE_PYBUF`` in ``os.environ``.
    """
    os.environ[VERBOSE_ENV] = "1" if flag else "0"
    _apply_verbosity()


def _apply_verbosity() -> None:
    verbose = is_verbose()
    for name, quiet in _QUIET_ENV.items():
        if not verbose:
            os.environ[name] = quiet
        elif os.environ.get(name) == quiet:
            del os.environ[name]


_apply_verbosity()  # the default, before any kernel module imports taichi (kernels/__init__ imports us)


class ArchUnavailableError(RuntimeError):
    """The requested Taichi arch cannot be used in this process."""


def init(arch: str = "cpu") -> str:
    """Initialise Taichi once for ``arch`` ("cpu" or "cuda"); returns the arch in use."""
    global _current
    if arch not in ARCHS:
        raise ArchUnavailableError(f"unknown arch {arch!r}: expected one of {ARCHS}")
    if _current is not None:
        if _current != arch:
            raise ArchUnavailableError(
                f"Taichi already runs on {_current} in this process; one runtime per process "
                f"(start another process for {arch})"
            )
        return _current
    import taichi as ti

    threads = os.environ.get("PANTOSWEEP_TI_THREADS")  # CPU threads (benchmarks: 1, a core's throughput)
    opts = dict(default_fp=ti.f64, default_ip=ti.i32, fast_math=False, log_level=ti.WARN,
                offline_cache=True, offline_cache_file_path=os.environ.get("PANTOSWEEP_TI_CACHE") or None,
                cpu_max_num_threads=int(threads) if threads else None)
    opts = {k: v for k, v in opts.items() if v is not None}
    if arch == "cuda":
        if not ti._lib.core.with_cuda():
            raise ArchUnavailableError("arch 'cuda' requested but Taichi finds no CUDA here (no NVIDIA driver / "
                                       "libcuda, or a CPU-only build); use --arch cpu")
        _ti_init(ti, ti.cuda, opts)
        if ti.lang.impl.current_cfg().arch != ti.cuda:
            ti.reset()
            raise ArchUnavailableError("arch 'cuda' requested but no usable CUDA device was found "
                                       "(Taichi fell back to the CPU); use --arch cpu")
    else:
        _ti_init(ti, ti.cpu, opts)
    _current = arch
    return arch


def _ti_init(ti, arch, opts: dict) -> None:
    """``ti.init``, its "[Taichi] Starting on arch=..." line dropped unless verbose."""
    quiet = contextlib.nullcontext() if is_verbose() else contextlib.redirect_stdout(io.StringIO())
    with quiet:
        ti.init(arch=arch, **opts)


def current() -> str | None:
    return _current
