"""``pantosweep plan SCENARIO.toml``: what ``pantosweep run`` would compute, and an estimate
of its time and memory from a short calibration (`sweep.run.preview`)."""

from __future__ import annotations

import math
from pathlib import Path

import typer

from sweep.cli.base import VERBOSE_HELP, app


def _bytes(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} GiB"


def _duration(s: float) -> str:
    if s < 90:
        return f"{s:.0f} s"
    if s < 5400:
        return f"{s / 60:.1f} min"
    return f"{s / 3600:.1f} h"


@app.command(short_help="What a run would compute: cases, static states, batches, time and memory.")
def plan(
    scenario: Path = typer.Argument(..., help="Scenario TOML file."),
    workers: int = typer.Option(1, "--workers", metavar="N", help="Worker processes the run would use (sizes the "
                                "batches as `pantosweep run --workers N` does)."),
    arch: str = typer.Option("cpu", "--arch", help="Taichi arch of the taichi backend: cpu or cuda."),
    calibrate: bool = typer.Option(True, "--calibrate/--no-calibrate", help="Solve one static state and run one "
                                   "case for a few hundred steps to estimate the time and memory (a few seconds)."),
    reuse: list[Path] = typer.Option(None, "--reuse", metavar="OTHER_DIR", help="Count the finished cases a run "
                                     "with --reuse OTHER_DIR would take instead of computing; repeat for several."),
    verbose: bool = typer.Option(False, "--verbose", help=VERBOSE_HELP),
) -> None:
    """Print the dimensions of a scenario's sweep and their sizes, its cases, the distinct
    static states (TCUD solves) and factorised matrices, the batches, and, from a short
    calibration, an estimated run time and the kernel memory per batch. Nothing is written.
    Exit code 2 on bad input."""
    from kernels.runtime import set_verbose
    from sweep.errors import InputError
    from sweep.run.executor import check_executor_options
    from sweep.run.precision import precision_target
    from sweep.run.preview import preview
    from sweep.scenario import load_scenario

    set_verbose(verbose)
    check_executor_options("local", workers, None, arch)
    if workers < 1:
        raise InputError(f"--workers = {workers}: expected an integer >= 1")
    p = preview(scenario, workers=workers, arch=arch, calibrate=calibrate, reuse=reuse or ())
    for w in p.warnings:
        typer.echo(f"warning: {w}", err=True)
    typer.echo(f"plan of {p.scenario} ({p.name!r}, backend {p.backend})")
    size = " x ".join(str(n) for _, n, _ in p.dimensions)
    product = math.prod(n for _, n, _ in p.dimensions)
    distinct = "" if product == p.n_cases else (
        f", {p.n_cases} distinct (design points that repeat, or points that leave a case unchanged, share it)")
    typer.echo(f"  dimensions    {size} = {product} cases{distinct}")
    width = max(13, *(len(name) for name, _, _ in p.dimensions))
    for name, n, values in p.dimensions:
        typer.echo(f"    {name:<{width}} {n:>4}  {values}")
    target = precision_target(load_scenario(scenario))
    if target is not None:
        rounds = target.rounds()
        what = (f"every total index above {target.min_index:g} within ±{target.half_width:g} (the design's "
                "default analysis)" if target.kind == "sample" else
                f"the 95 % interval of {target.quantity} ({target.comparison}) within ±{target.half_width:g} at every "
                "speed")
        typer.echo(f"  precision     rounds of {target.key} = {', '.join(map(str, rounds))} until {what}; this plan "
                   f"is the first round's")
    if p.n_points > 1:
        typer.echo(f"  points        {p.n_points} parameter points (the grid's product times the samples); "
                   "cases.parquet has a row per point")
    n_taken = sum(p.reused.values())
    shared = p.n_cases - p.n_computations - n_taken
    typer.echo(f"  cases         {p.n_cases} ({p.n_rows} rows of cases.parquet), {p.n_computations} computed"
               + (f", {n_taken} taken from other runs" if n_taken else "")
               + (f", {shared} sharing a computation (ideal over realisations)" if shared else ""))
    for d, n in p.reused.items():
        typer.echo(f"  reused        {n} finished case{'s' if n != 1 else ''} taken from {d} (same id, schema and "
                   "code), not computed")
    typer.echo(f"  static states {p.n_states} TCUD solve{'s' if p.n_states != 1 else ''}, "
               f"{p.n_factors} factorised system{'s' if p.n_factors != 1 else ''}")
    sizes = sorted({n for n, _ in p.batches})
    typer.echo(f"  batches       {len(p.batches)} for {workers} worker{'s' if workers != 1 else ''} "
               f"({', '.join(map(str, sizes))} case{'s' if sizes != [1] else ''} each), {p.steps_total} time steps "
               "in all")
    c = p.calibration
    if c is None:
        typer.echo("  time, memory  not estimated (--no-calibrate)")
        return
    typer.echo(f"  calibration   one static state {c.tcud_s:.2f} s; one case alone {1e3 * c.step_s:.3f} ms per step "
               f"(backend {c.backend}, {c.arch}, {c.steps} steps, measured now)")
    typer.echo(f"  estimate      about {_duration(p.estimate_s)} (an estimate: the steps at the measured rate over "
               f"the workers; lanes may make it shorter, start-ups and statistics longer)")
    mem = p.batch_bytes()
    if mem:
        typer.echo(f"  memory        {_bytes(max(mem))} of kernel arrays in the largest batch "
                   f"({_bytes(c.case_bytes_fixed)} a case plus {_bytes(c.case_bytes_per_step)} per step), "
                   "per worker")
