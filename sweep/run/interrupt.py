"""Stopping a run with Ctrl-C (SIGINT) or SIGTERM.

`stop_on_signals` turns the first SIGINT or SIGTERM into a `RunInterrupted` raised in the
main thread at the next Python instruction: the Taichi kernels run their time loop in
launches of about 1 s (`kernels.newmark_batch.run_packed`), the numpy and reference
backends are Python loops, so a run stops within about a second. Every file of a
run is written atomically, so wherever the exception lands no table or part is left
half-written; the driver then stops the workers, removes temporary files and says what was
kept. A second signal while that cleanup runs exits at once (``os._exit``): atomic writes
still leave at most a temporary file, which the next run removes.

Within `deferred` (a batch of the taichi backend running in this process, the parent's
loop over a process pool) the first signal is only recorded: the kernels stop at the end
of their chunk and hand back their state (`sweep.run.monitor`), and the caller raises
`RunInterrupted` once that state is written (`raise_if_pending`).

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
# The signal recorded while deferred (None: none), and how deeply deferred we are.
_pending: list[int] = []
_depth = [0]


class RunInterrupted(BaseException):
    def __init__(self, signum: int, message: str = ""):
        super().__init__(message or f"interrupted by {signal.Signals(signum).name}")
        self.signum = int(signum)
        self.kept_cases = 0
        self.total_cases = 0
        self.saved_batches = 0  # running batches whose state was written (`sweep.run.monitor`)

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
    _pending.clear()

    def handler(signum, frame):  # noqa: ANN001 - signal handler signature
        seen.append(signum)
        if len(seen) > 1:
            os._exit(128 + signum)
        if _depth[0] > 0:
            _pending.append(signum)
            return
        raise RunInterrupted(signum)

    old = {s: signal.signal(s, handler) for s in SIGNALS}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        _pending.clear()


@contextmanager
def deferred() -> Iterator[None]:
    """Within the block a first SIGINT/SIGTERM is recorded, not raised (`stop_pending`)."""
    _depth[0] += 1
    try:
        yield
    finally:
        _depth[0] -= 1


def stop_pending() -> bool:
    """A signal was recorded within `deferred` and not yet raised."""
    return bool(_pending)


def raise_if_pending() -> None:
    """Raise the `RunInterrupted` of a signal recorded within `deferred`."""
    if _pending and _depth[0] == 0:
        raise RunInterrupted(_pending.pop())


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
