"""Stopping a run with Ctrl-C (SIGINT) or SIGTERM.

`stop_on_signals` turns the first SIGINT or SIGTERM into a `RunInterrupted` raised in the
main thread at the next Python instruction: the Taichi kernels run their time loop in
launches of about 1 s (`kernels.newmark_batch.run_packed`), the numpy and reference
backends are Python loops, so a run stops within about a second. Every file of a
run is written atomically, so wherever the exception lands no table or part is left
half-written; the driver then stops the workers, removes temporary files and says what was
kept. A second signal while that cleanup runs exits at once (``os._exit``): atomic writes
still leave at most a temporary file, which the next run removes.

`RunInterrupted` derives from BaseException so that the `except Exception` that isolates a
failing case does not swallow it. The exit code is 128 + the signal number (130, 143).
"""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class RunInterrupted(BaseException):
    def __init__(self, signum: int, message: str = ""):
        super().__init__(message or f"interrupted by {signal.Signals(signum).name}")
        self.signum = int(signum)
        self.kept_cases = 0
        self.total_cases = 0

    @property
    def signal_name(self) -> str:
        return signal.Signals(self.signum).name

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


@contextmanager
def stop_on_signals() -> Iterator[None]:
    """Within the block, SIGINT/SIGTERM raise `RunInterrupted` (the second one exits at
    once). Outside the main thread (signals cannot be caught there) it does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    seen: list[int] = []

    def handler(signum, frame):  # noqa: ANN001 - signal handler signature
        seen.append(signum)
        if len(seen) > 1:
            os._exit(128 + signum)
        raise RunInterrupted(signum)

    old = {s: signal.signal(s, handler) for s in SIGNALS}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def exit_on_further_signals() -> None:
    """For a process on its way out after a stop (the CLI, while it reports): a further
    SIGINT/SIGTERM exits at once with its code instead of raising somewhere else. (Not
    done by `stop_on_signals` itself: a library caller, a notebook say, keeps its own
    handlers once the run is over.)"""
    if threading.current_thread() is threading.main_thread():
        for s in SIGNALS:
            signal.signal(s, _exit_at_once)


def _exit_at_once(signum, frame) -> None:  # noqa: ANN001 - signal handler signature
    os._exit(128 + signum)


@contextmanager
def children_ignore_sigint() -> Iterator[None]:
    """Processes started within the block ignore SIGINT: Python keeps an ignored SIGINT of
    its parent (it installs its KeyboardInterrupt handler only where the parent did not
    change it), so Dask's nannies and their workers leave a terminal's Ctrl-C, which reaches
    the whole process group, to this process, which then closes the cluster."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def ignore_interrupts_in_worker() -> None:
    """Pool workers leave SIGINT to their parent (a terminal's Ctrl-C reaches the whole
    process group); the parent stops them when it stops."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
