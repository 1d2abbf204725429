"""``pantosweep sensitivity DIR [--quantity Q ...] [--method M] [--format png|svg|pdf]``: global
sensitivity of a run with a sampled design: ``DIR/sensitivity.parquet`` and its figures."""

from __future__ import annotations

from pathlib import Path

import typer

from sweep.cli.base import app

TOP = 3  # parameters printed per quantity and group


@app.command(short_help="Global sensitivity (Sobol, PCE, Morris, rank correlations) of a sampled run.")
def sensitivity(
    run_dir: Path = typer.Argument(..., metavar="DIR", help="Output directory of `pantosweep run` with a "
                                                             "[sweep.sample] design."),
    quantity: list[str] = typer.Option(None, "--quantity", metavar="COLUMN",
                                       help="Column of cases.parquet to analyse; repeat for several "
                                            "(default std_N and max_N)."),
    method: str = typer.Option(None, "--method", metavar="saltelli|morris|pce|correlation",
                               help="The analysis (default: the design's: saltelli, morris, else pce); "
                                    "saltelli and morris need their design."),
    fmt: str = typer.Option("png", "--format", metavar="png|svg|pdf", help="File format of the figures."),
    resamples: int = typer.Option(500, "--resamples", metavar="N", min=1,
                                  help="Bootstrap resamples of every interval."),
    seed: int = typer.Option(0, "--seed", help="Seed of the bootstrap resamples."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace the analysis in DIR (its table and figures); "
                                   "without it an analysis already there is refused."),
) -> None:
    """Sensitivity of the run's statistics to its sampled parameters, per speed, method
    (and defect set, train, pantograph and grid point): Sobol S1 and ST (saltelli design),
    Morris mu_star and sigma (morris design), the S1 and ST of a polynomial chaos expansion
    (random, lhs and sobol designs, or --method pce; not printed where its leave-one-out
    Q² < 0.9), and for every design Spearman rank correlations and standardised regression
    coefficients, each with its 95 % interval.
    Writes DIR/sensitivity.parquet, DIR/sensitivity_<quantity> (the indices) and
    DIR/scatter_<quantity> (the quantity against each parameter); an analysis already in
    DIR is replaced only with --overwrite (exit 2 otherwise, saying what it holds)."""
    import pandas as pd

    from sweep.errors import InputError
    from sweep.report.common import FIGURE_FORMATS, figure_format
    from sweep.report.sensitivity_figures import write_sensitivity
    from sweep.stats.sensitivity import DEFAULT_QUANTITIES, RESULT_COLUMNS, group_label, top_parameters

    if fmt not in FIGURE_FORMATS:
        raise InputError(f"--format {fmt!r}: expected one of {', '.join(FIGURE_FORMATS)}")
    with figure_format(fmt):
        out = write_sensitivity(run_dir, quantities=quantity or DEFAULT_QUANTITIES, seed=seed,
                                n_resamples=resamples, option="--quantity", method=method, overwrite=overwrite)
    table = out.result.table
    files = [f.file for f in out.figures if f.file]
    typer.echo(f"sensitivity written to {out.table_path} ({len(table)} rows; figures: {', '.join(files) or 'none'})")
    for f in out.figures:
        if f.file is None:
            typer.echo(f"  not drawn: {f.title}: {f.skipped}")
    top = top_parameters(table, TOP)
    design = out.design
    how = "" if out.result.method == design["design"] else f"; {out.result.method}"
    for q in out.quantities:
        t = top[top["quantity"] == q]
        if t.empty:
            continue
        typer.echo(f"{q} ({design['design']} design, {design.get('n_points', '?')} samples{how}): the top {TOP} "
                   "parameters [95 % interval]")
        group_cols = [c for c in t.columns if c not in ("quantity", *RESULT_COLUMNS, "rank")]
        shown = [c for c in group_cols if c in ("speed_kmh", "method") or t[c].nunique(dropna=False) > 1]
        for key, g in t.groupby(group_cols, dropna=False, sort=False):
            label = group_label(dict(zip(group_cols, key)), shown)
            m = str(g["measure"].iloc[0])
            items = "; ".join(f"{r.parameter} {r.value:.3g} [{r.ci_low:.3g}, {r.ci_high:.3g}]" for r in g.itertuples())
            q2 = g["q2"].iloc[0]
            fit = "" if pd.isna(q2) else f" (PCE of degree {g['degree'].iloc[0]}, Q² {q2:.3g})"
            typer.echo(f"  {label}, by {'|spearman|' if m == 'spearman' else m}{fit}: {items}")
    _print_shares(table)
    for line in out.result.note_lines():
        typer.echo(f"note: {line}")


def _print_shares(table) -> None:
    """The irregularity's share of each quantity's variance per group, where the run has it
    (a sample crossed with realisations: `sweep.stats.variance_share`)."""
    from sweep.stats.sensitivity import RESULT_COLUMNS, group_label
    from sweep.stats.variance_share import IRREGULARITY

    t = table[(table["measure"] == "variance_share") & (table["parameter"] == IRREGULARITY)]
    if t.empty:
        return
    fixed = [c for c in t.columns if c not in ("quantity", *RESULT_COLUMNS)]
    shown = [c for c in fixed if c in ("speed_kmh", "method") or t[c].nunique(dropna=False) > 1]
    for q, tq in t.groupby("quantity", sort=False):
        typer.echo(f"{q}: the irregularity's share of the variance, E[Var(Y|θ)] / Var(Y) [95 % interval]")
        for r in tq.itertuples(index=False):
            key = dict(zip(tq.columns, r))
            typer.echo(f"  {group_label(key, shown)}: {key['value']:.3g} [{key['ci_low']:.3g}, {key['ci_high']:.3g}] "
                       f"over {key['n_samples']} samples")
