"""The ``pantosweep`` console script: a Ctrl-C (or SIGTERM) at any moment, even while the
libraries are still being imported, ends the command with one line and the signal's exit
code (130, 143), never a traceback.

Nothing heavy is imported before the signal handlers are in place (only the interpreter's
own start-up, some tens of milliseconds, comes before them; `sweep.cli.startup`) until a
command installs its own (`pantosweep run` does, to keep its finished cases and running
batches, and raises `sweep.run.interrupt.RunInterrupted`). A SIGINT that the parent process
ignores (a background job of a shell script) stops the command too, at any moment, as it
does once the run is under way (`sweep.cli.startup.install`).
"""

from __future__ import annotations

import signal
import sys

from sweep.cli import startup


def main() -> None:
    startup.install()
    try:
        from sweep.cli.app import run

        startup.raise_if_interrupted()
        code = run(sys.argv[1:])
    except BaseException as stop:  # noqa: BLE001 - only the two kinds of interruption are handled
        from sweep.run.interrupt import RunInterrupted  # light; already imported where it was raised

        if not isinstance(stop, (startup.StartupInterrupted, RunInterrupted)):
            raise
        signum = stop.signum
        for s in startup.SIGNALS:  # a further signal while we say so ends the process at once
            signal.signal(s, signal.SIG_DFL)
        sys.stderr.write(f"interrupted ({signal.Signals(signum).name}): stopped before the command finished (every "
                         "file is written whole or not at all)\n")
        code = 128 + signum
    sys.exit(code)
