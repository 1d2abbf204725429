"""The one Taichi runtime of this process: f64, no fast-math, on the CPU or a CUDA GPU.

``ti.init(arch=ti.gpu)`` can crash on a machine without a display, so CUDA is asked for
explicitly and checked: Taichi silently falls back to the CPU when CUDA is missing, which
here is an error (a user who asks for ``cuda`` must not get CPU timings by surprise).
Taichi allows one runtime per process; asking for a second arch is an error too (run a
second process: the sweep's executors give each worker its own runtime).
"""

from __future__ import annotations

import os

ARCHS = ("cpu", "cuda")
_current: str | None = None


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
        ti.init(arch=ti.cuda, **opts)
        if ti.lang.impl.current_cfg().arch != ti.cuda:
            ti.reset()
            raise ArchUnavailableError("arch 'cuda' requested but no usable CUDA device was found "
                                       "(Taichi fell back to the CPU); use --arch cpu")
    else:
        ti.init(arch=ti.cpu, **opts)
    _current = arch
    return arch


def current() -> str | None:
    return _current
