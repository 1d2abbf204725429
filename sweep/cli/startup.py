"""Signals during a command's start-up: before a command installs its own handlers,
SIGINT and SIGTERM raise `StartupInterrupted` (`sweep.cli.entry` installs `handler`), and
the signal is recorded, so that one whose exception a library swallowed while it was
imported (a bare ``except``) still stops the command (`raise_if_interrupted`). Imports
nothing but the standard library."""

from __future__ import annotations

import signal

SIGNALS = (signal.SIGINT, signal.SIGTERM)
_received: list[int] = []


class StartupInterrupted(BaseException):
    """A BaseException, which click does not turn into "Aborted!"."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)


def handler(signum, frame):  # noqa: ANN001 - signal handler signature
    _received.append(signum)
    raise StartupInterrupted(signum)


def install() -> None:
    """The handler for SIGINT and SIGTERM, also where the parent ignores the signal (a
    background job of a shell script inherits an ignored SIGINT): `pantosweep run` stops on
    either once it runs (`sweep.run.interrupt.stop_on_signals`), so that a signal in its
    start-up that stayed ignored made the command's answer depend on when the signal came
    (one in the first seconds was lost, the run finished with exit 0)."""
    for s in SIGNALS:
        signal.signal(s, handler)


def raise_if_interrupted() -> None:
    """Raise the `StartupInterrupted` of a signal recorded by `handler` (whatever caught its
    exception): a command calls it before it starts its real work."""
    if _received:
        raise StartupInterrupted(_received[0])
