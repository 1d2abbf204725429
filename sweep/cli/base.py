"""The typer app every sub-command module registers on (`sweep.cli.app` imports them all)."""

from __future__ import annotations

import typer

app = typer.Typer(
    name="pantosweep",
    help="Pantograph-catenary interaction sweeps: TCUD shape-finding, irregularities, dynamics.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


@app.callback()
def _root() -> None:
    """Pantograph-catenary interaction sweeps: TCUD shape-finding, irregularities, dynamics."""
    # An explicit callback keeps sub-command names even when only one is registered.
