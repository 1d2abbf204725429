"""Stopping a batch between two chunks of its time loop and continuing it later, bitwise.

The kernel's whole loop state lives in its mutable arrays (`MUTABLE`), and a chunk continues
exactly where the last one stopped, so a launch part (one `pack` of a batch) is captured by
those arrays and the next step to run. A `Monitor` (duck-typed; `sweep.run.monitor` has the
sweep's) is told after every chunk how far a part got and may ask the batch to stop: the
kernels then raise `Suspended` with a snapshot of every part launched so far, and a later
run of the same batch restores them (`restore`) and runs only what was left.

A snapshot records a hash of the part's read-only arrays (pattern, factor values, tables),
so that it is never restored into a batch that packs differently (other cases, another
lane width, another pantosweep version), and the digest of the code that made it (the
monitor's ``code_digest()``, `sweep.io.code_digest` in the sweep), so that it is never
restored by other code even where the packing is the same: `restore` refuses either and the
batch runs from the start.
"""

from __future__ import annotations

import hashlib
from contextlib import AbstractContextManager
from typing import Any, Protocol

import numpy as np

from kernels.layout import STATE, PackedBatch

# The arrays the kernel writes (its state pack, `kernels.layout.PACKS`): everything else is input.
MUTABLE = tuple(PackedBatch.field_names(STATE))


class Monitor(Protocol):
    """May also have ``code_digest() -> str``: the code running the batch, recorded in its
    snapshots and required of a snapshot to restore (`snapshot`, `restore`); called only
    when a snapshot is made or restored."""

    def next_part(self) -> int: ...
    def saved(self, part: int) -> dict | None: ...
    def restore_failed(self, part: int, reason: str) -> None: ...
    def chunk(self, part: int, steps_done: int) -> None: ...
    def stop_requested(self) -> bool: ...
    def hold(self) -> AbstractContextManager: ...  # around the launches: a stop waits for the chunk's end


class Suspended(BaseException):
    """A batch stopped at its monitor's request between chunks. ``parts``: part index ->
    snapshot (`snapshot`) of every part launched so far. A BaseException, so that the
    ``except Exception`` that isolates a failing batch does not take it for an error."""

    def __init__(self, parts: dict[int, dict]):
        super().__init__(f"batch suspended after {len(parts)} launch part(s)")
        self.parts = parts


class StopBetweenChunks(BaseException):
    """Raised by `kernels.newmark_batch.run_packed` when asked to stop; ``k_next``: the
    first step not run."""

    def __init__(self, k_next: int):
        super().__init__(f"stopped before step {k_next}")
        self.k_next = int(k_next)


def _input_digest(arrays: Any) -> str:
    h = hashlib.sha256()
    for name in arrays.field_names():
        if name in MUTABLE:
            continue
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}:{a.dtype.str}:{a.shape}".encode())
        h.update(a.tobytes())
    h.update(f"lanes={arrays.lanes},heads={arrays.heads},lane={tuple(arrays.lane)}".encode())
    return h.hexdigest()


def snapshot(arrays: Any, k_next: int, code_digest: str | None = None) -> dict:
    """The part's mutable arrays (copies), the next step to run, its inputs' digest and
    ``code_digest``, the code that ran it."""
    return {"k_next": int(k_next), "inputs_sha256": _input_digest(arrays), "code_digest": code_digest,
            "arrays": {n: np.array(arrays[n], copy=True) for n in MUTABLE}}


def restore(arrays: Any, saved: dict, code_digest: str | None = None) -> int:
    """Write a snapshot into freshly packed ``arrays``; returns the step to continue at.
    Raises ValueError when the snapshot is not of this part or was made by other code
    (its ``code_digest`` is not ``code_digest``; none recorded counts as other code unless
    ``code_digest`` is None too): nothing is written then."""
    if saved.get("code_digest") != code_digest:
        raise ValueError(f"the snapshot was made by other code (code digest {saved.get('code_digest') or 'unknown'}, "
                         f"this code {code_digest or 'unknown'})")
    if saved.get("inputs_sha256") != _input_digest(arrays):
        raise ValueError("the snapshot's inputs differ from this batch's (other cases or another version)")
    for n in MUTABLE:
        a, b = arrays[n], saved["arrays"].get(n)
        if b is None or a.shape != b.shape or a.dtype != b.dtype:
            raise ValueError(f"the snapshot's array {n} does not fit this batch")
    for n in MUTABLE:
        arrays[n][...] = saved["arrays"][n]
    return int(saved["k_next"])
