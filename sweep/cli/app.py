"""The ``pantosweep`` command: a typer app with one module per sub-command.

Input errors (`sweep.errors.InputError`) are printed as one clear message and exit with
code 2, without a traceback.
"""

from __future__ import annotations

import sys

import typer

from sweep.errors import InputError

# Sub-commands register themselves on `sweep.cli.base.app` when imported.
from sweep.cli import irregularity as _irregularity  # noqa: E402,F401
from sweep.cli import keys as _keys  # noqa: E402,F401
from sweep.cli import plan as _plan  # noqa: E402,F401
from sweep.cli import report as _report  # noqa: E402,F401
from sweep.cli import run as _run  # noqa: E402,F401
from sweep.cli import sensitivity as _sensitivity  # noqa: E402,F401
from sweep.cli import shape as _shape  # noqa: E402,F401
from sweep.cli import validate as _validate  # noqa: E402,F401
from sweep.cli.base import app  # noqa: E402


def run(argv: list[str] | None = None) -> int:
    """Run the CLI on ``argv`` and return its exit code (used by tests in-process)."""
    try:
        app(args=argv, prog_name="pantosweep")
    except SystemExit as exc:  # typer/click exit normally through SystemExit
        code = exc.code
        return code if isinstance(code, int) else (0 if code is None else 1)
    except InputError as err:
        typer.echo(f"error: {err}", err=True)
        return 2
    return 0


def main() -> None:
    """Console-script entry point."""
    sys.exit(run(sys.argv[1:]))
