"""A running batch's link to its run: progress within the batch, a stop between chunks of
its time loop, and the snapshot that lets a stopped batch continue bitwise.

Each process has one channel (`configure`): where chunk reports go and how a stop request
is seen. The parent of an in-process run reports to the progress bar directly and sees a
stop when a signal is pending (`sweep.run.interrupt.stop_pending`); a pool worker reports
through a queue that the parent drains and sees the stop as an event the parent sets
(`sweep.run.executor`). A process with no channel (a Dask worker, a library caller)
reports nothing and is never asked to stop.

`BatchMonitor` is the kernels' `kernels.suspend.Monitor` for one batch: it adds up the steps
done over the batch's launch parts, forwards them with the batch's key, and hands the
kernels the snapshots of a batch that was stopped before (`Batch.checkpoint`) and the digest
of the code that runs it (`sweep.io.code_digest`: a snapshot of other code is not restored).
The numpy and reference backends, which run a batch case by case, report each case as it
ends.
A stopped batch comes back from `sweep.run.worker.run_batch` as a `BatchSuspension`,
which the parent writes (`sweep.run.store.RunStore.write_suspension`).
"""

from __future__ import annotations

import contextlib

from collections.abc import Callable
from dataclasses import dataclass, field

from sweep.run.interrupt import deferred


@dataclass
class Channel:
    report: Callable[[str, int], None] | None = None  # (batch key, steps done in the batch)
    stop: Callable[[], bool] | None = None


_channel = Channel()


def configure(report: Callable[[str, int], None] | None = None, stop: Callable[[], bool] | None = None) -> None:
    """This process's channel (both None: no reports, never stopped)."""
    _channel.report, _channel.stop = report, stop


def stop_requested() -> bool:
    return bool(_channel.stop is not None and _channel.stop())


@dataclass
class BatchSuspension:
    """A batch stopped between chunks: ``parts`` (part -> `kernels.suspend.snapshot`), the
    compute time it had taken (``wall_s``) and the steps it had done (``steps_done``), all
    its cases together."""

    key: str
    case_ids: tuple[str, ...]
    parts: dict[int, dict]
    wall_s: float
    steps_done: int = 0  # the batch's steps done, all its cases together (the bar resumes there)


@dataclass
class BatchMonitor:
    key: str
    checkpoint: dict[int, dict] | None = None  # the snapshots of an earlier, stopped run
    steps_of_case: tuple[int, ...] = ()  # planned steps of each case (numpy, reference: a part per case)
    warnings: list[str] = field(default_factory=list)
    _parts: int = 0
    _steps: dict[int, int] = field(default_factory=dict)
    _hold: contextlib.ExitStack | None = None  # `hold`'s deferral, open until `release`

    def next_part(self) -> int:
        self._parts += 1
        return self._parts - 1

    def saved(self, part: int) -> dict | None:
        return (self.checkpoint or {}).get(part)

    def code_digest(self) -> str:
        """The code this process runs (`sweep.io.code_digest`): recorded in the batch's
        snapshots, required of a saved one to restore it."""
        from sweep.io.code_digest import code_digest

        return code_digest()

    def restore_failed(self, part: int, reason: str) -> None:
        self.warnings.append(f"batch {self.key}: its saved state was not used ({reason}); the batch ran from "
                             "its start")

    def chunk(self, part: int, steps_done: int) -> None:
        self._steps[part] = steps_done
        if _channel.report is not None:
            _channel.report(self.key, sum(self._steps.values()))

    def stop_requested(self) -> bool:
        return stop_requested()

    def steps_done(self) -> int:
        return sum(self._steps.values())

    def case_steps(self, i: int) -> int:
        return self.steps_of_case[i] if i < len(self.steps_of_case) else 0

    def hold(self):
        """From the kernels' first launch until `release` (the batch's outcomes made), a
        signal in this process is only recorded: the batch stops at a chunk's end and hands
        back its state, or, after its last chunk, finishes its outcomes, which are written
        before the signal is raised. Before the first launch (preparing the cases) a signal
        stops the batch where it lands."""
        if self._hold is None:
            self._hold = contextlib.ExitStack()
            self._hold.enter_context(deferred())
        return contextlib.nullcontext()

    def release(self) -> None:
        """The end of `hold`'s deferral (idempotent)."""
        if self._hold is not None:
            self._hold.close()
            self._hold = None
