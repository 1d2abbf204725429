"""The lock of a run directory: one ``pantosweep run`` writes a directory at a time.

``DIR/.pantosweep.lock`` is locked with ``fcntl.flock`` for the whole run and holds the
pid of its owner. The operating system releases the lock when the process dies, however
it dies, so a lock left by a killed run never blocks the next one. Readers (``pantosweep
report``) do not take it.
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path

from sweep.errors import InputError

LOCK_FILE = ".pantosweep.lock"


class RunLock:
    def __init__(self, run_dir: str | Path):
        self.path = Path(run_dir) / LOCK_FILE
        self._fd: int | None = None

    def acquire(self) -> None:
        """Take the lock, or raise `InputError` naming the directory and the holder's pid."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = _read_pid(fd)
            os.close(fd)
            who = f"pid {holder}" if holder is not None else "another process"
            raise InputError(f"{self.path.parent}: another pantosweep run ({who}) is writing this directory "
                             f"(lock {self.path.name}): wait for it to finish or stop it, or choose another "
                             "--out") from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._fd = fd

    def release(self) -> None:
        if self._fd is not None:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> RunLock:
        self.acquire()
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def _read_pid(fd: int) -> int | None:
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        text = os.read(fd, 64).decode(errors="replace").strip()
        return int(text) if text.isdigit() else None
    except OSError:
        return None
