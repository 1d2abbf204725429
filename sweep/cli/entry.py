"""The ``pantosweep`` console script: a Ctrl-C (or SIGTERM) at any moment, even while the
libraries are still being imported, ends the command with one line and the signal's exit
code (130, 143), never a traceback.

Nothing is imported before the signal handlers are in place (only the interpreter's own
start-up, some tens of milliseconds, comes before them): SIGINT and SIGTERM raise
`StartupInterrupted` (a BaseException, which click does not turn into "Aborted!") until a
command installs its own (`pantosweep run` does, to keep its finished cases and running
batches). A SIGINT that the parent process ignores (a background job) stays ignored.
"""

from __future__ import annotations

import signal
import sys

_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StartupInterrupted(BaseException):
    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)


_received: list[int] = []  # signals seen by `_raise`: a library may swallow the exception (a bare except)


def _raise(signum, frame):  # noqa: ANN001 - signal handler signature
    _received.append(signum)
    raise StartupInterrupted(signum)


def raise_if_interrupted() -> None:
    """Raise the `StartupInterrupted` of a signal whose exception something swallowed (an
    import's bare ``except``): a command calls it before it starts its real work."""
    if _received:
        raise StartupInterrupted(_received[0])


def main() -> None:
    for s in _SIGNALS:
        if signal.getsignal(s) is not signal.SIG_IGN:
            signal.signal(s, _raise)
    try:
        from sweep.cli.app import run

        raise_if_interrupted()
        code = run(sys.argv[1:])
    except BaseException as stop:  # noqa: BLE001 - only the two kinds of interruption are handled
        signum = getattr(stop, "signum", None)
        if signum is None or type(stop).__name__ not in ("StartupInterrupted", "RunInterrupted"):
            raise
        for s in _SIGNALS:  # a further signal while we say so ends the process at once
            signal.signal(s, signal.SIG_DFL)
        sys.stderr.write(f"interrupted ({signal.Signals(signum).name}): stopped before the command finished (every "
                         "file is written whole or not at all)\n")
        code = 128 + signum
    sys.exit(code)
