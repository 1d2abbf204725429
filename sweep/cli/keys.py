"""``pantosweep keys [PREFIX] [--markdown]``: the scenario keys, generated from the schema
(`sweep.scenario.keys`; docs/scenarios.md holds the same tables)."""

from __future__ import annotations

import sys

import typer

from sweep.cli.base import app


@app.command("keys", short_help="The scenario keys: type, constraint, default, unit, description.")
def keys_command(
    prefix: str | None = typer.Argument(None, metavar="PREFIX", show_default=False,
                                        help="Only the keys at or under this dotted key, e.g. catenary.contact_wire "
                                             "or defects.NAME.items."),
    markdown: bool = typer.Option(False, "--markdown",
                                  help="Markdown tables, one per top-level section (as in docs/scenarios.md)."),
) -> None:
    """Every scenario key with its type, constraint, default, unit and description.

    Keys are dotted paths as written in TOML: catenary.contact_wire.tension_N is tension_N in
    the [catenary.contact_wire] table; defects.NAME stands for any [defects.NAME] table and
    defects.NAME.items[].kind for the kind of each of its items. Default "preset": the
    catenary preset's value; "—": not set (the description says what that means).

    On a terminal: a table per section; otherwise tab-separated lines (key, type, constraint,
    default, unit, description) with a header, for grep and cut. An unknown PREFIX exits
    with code 2, naming the closest key.
    """
    from sweep.scenario import keys as scenario_keys

    chosen = scenario_keys.select(prefix)
    if markdown:
        typer.echo(scenario_keys.markdown(chosen), nl=False)
    elif sys.stdout.isatty():
        from rich.console import Console

        console = Console()
        for i, renderable in enumerate(scenario_keys.rich_tables(chosen, console.width)):
            if i:
                console.print()
            console.print(renderable)
    else:
        typer.echo(scenario_keys.tsv(chosen), nl=False)
