"""The typer app every sub-command module registers on (`sweep.cli.app` imports them all).

Help is click's plain formatting (``rich_markup_mode=None``, also for sub-apps such as
``validate``): with rich markup, bracketed text in help strings (``[irregularity]``,
``[defects.NAME]``) is taken as markup and dropped, and flags get a ``<bool>`` type column.
"""

from __future__ import annotations

import typer

# For every Typer of the CLI: plain help (see the module docstring), lines up to 100 columns.
TYPER_SETTINGS = dict(
    no_args_is_help=True,
    add_completion=False,
    rich_markup_mode=None,
    context_settings={"max_content_width": 100},
)

app = typer.Typer(
    name="pantosweep",
    help="Pantograph-catenary interaction sweeps: TCUD shape-finding, irregularities, dynamics.",
    pretty_exceptions_enable=False,
    **TYPER_SETTINGS,
)

VERBOSE_HELP = "Show Taichi's start-up messages (its banner and log lines); also PANTOSWEEP_VERBOSE=1."


def package_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("pantosweep")
    except PackageNotFoundError:  # pragma: no cover - a source tree that is not installed
        return "unknown"


def _print_version(value: bool) -> None:
    if value:
        typer.echo(f"pantosweep {package_version()}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", callback=_print_version, is_eager=True,
                                 help="Print the version and exit."),
) -> None:
    """Pantograph-catenary interaction sweeps: TCUD shape-finding, irregularities, dynamics."""
    # An explicit callback keeps sub-command names even when only one is registered.
