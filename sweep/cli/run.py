"""``pantosweep run SCENARIO.toml --out DIR``: the method-comparison sweep of a scenario."""

from __future__ import annotations

from pathlib import Path

import typer

from sweep.cli.base import app
from sweep.run.executor import DEFAULT_SCHEDULER_TIMEOUT_S


class _RichProgress:
    """Cases done out of all, failures, elapsed time and ETA, on stderr."""

    def __init__(self) -> None:
        from rich.console import Console
        from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn,
                                   TimeRemainingColumn)

        self.bar = Progress(TextColumn("cases"), BarColumn(), MofNCompleteColumn(),
                            TextColumn("{task.fields[failed]} failed"), TimeElapsedColumn(),
                            TextColumn("ETA"), TimeRemainingColumn(), console=Console(stderr=True))
        self.task = None
        self.failed = 0
        self.started = False

    def start(self, total: int, completed: int) -> None:
        self.bar.start()
        self.started = True
        self.task = self.bar.add_task("cases", total=total, completed=completed, failed=0)

    def advance(self, n: int, n_failed: int) -> None:
        self.failed += n_failed
        self.bar.update(self.task, advance=n, failed=self.failed)

    def warn(self, message: str) -> None:
        """One line on stderr, above the bar when it runs."""
        if self.started:
            self.bar.console.print(f"warning: {message}", markup=False, highlight=False)
        else:
            typer.echo(f"warning: {message}", err=True)

    def stop(self) -> None:
        if self.started:
            self.bar.stop()
            self.started = False


@app.command()
def run(
    scenario: Path = typer.Argument(..., help="Scenario TOML file."),
    out: Path = typer.Option(..., "--out", help="Output directory."),
    arch: str = typer.Option("cpu", "--arch", help="Taichi arch of the taichi backend: cpu or cuda."),
    workers: int | None = typer.Option(
        None, "--workers", help="Worker processes: of the local pool (default 1: this process) or of the "
        "Dask LocalCluster (default: the CPU count); not with --scheduler."),
    resume: bool = typer.Option(False, "--resume", help="Continue a run in DIR: compute only missing cases."),
    executor: str = typer.Option("local", "--executor", help="Where batches run: local (process pool) or dask "
                                 "(dask.distributed)."),
    scheduler: str | None = typer.Option(
        None, "--scheduler", help="Address of a running Dask scheduler (tcp://HOST:8786) for --executor dask; "
        "without it a LocalCluster is started."),
    scheduler_timeout: float = typer.Option(DEFAULT_SCHEDULER_TIMEOUT_S, "--scheduler-timeout",
                                            help="Seconds to wait for the Dask scheduler."),
) -> None:
    """Run the cases speeds x realisations x methods of a scenario.

    Writes DIR/cases.parquet, DIR/psd.parquet, DIR/comparison.parquet, DIR/timeseries/ (unless
    the scenario's output.timeseries is false) and the per-case parts (DIR/parts/) that --resume continues from. Exit code 1 when some case
    failed (its error is in cases.parquet), 2 on bad input (also: --executor dask without
    dask.distributed, or a scheduler that does not answer).
    """
    from concurrent.futures.process import BrokenProcessPool

    from sweep.run.driver import run_sweep
    from sweep.run.executor import WorkerLostError
    from sweep.run.interrupt import RunInterrupted, exit_on_further_signals

    bar = _RichProgress()
    try:
        s = run_sweep(scenario, out, arch=arch, workers=workers, resume=resume, progress=bar,
                      executor_kind=executor, scheduler=scheduler, scheduler_timeout_s=scheduler_timeout)
    except (BrokenProcessPool, WorkerLostError) as err:
        bar.stop()  # before the message, so that it is not drawn over
        typer.echo(f"error: a worker process died ({err}); the finished cases are kept in {out}/parts: "
                   "rerun with --resume", err=True)
        raise typer.Exit(1) from None
    except RunInterrupted as stop:
        exit_on_further_signals()
        bar.stop()
        typer.echo(f"interrupted ({stop.signal_name}): {stop.kept_cases} of {stop.total_cases} cases are done and "
                   f"kept in {out}/parts (temporary files removed); continue with:\n"
                   f"  pantosweep run {scenario} --out {out} --resume", err=True)
        raise typer.Exit(stop.exit_code) from None
    finally:
        bar.stop()
    typer.echo(f"{s.n_cases} cases: {s.n_ok} ok, {s.n_failed} failed ({s.n_computed} computed now, "
               f"{s.n_reused} from earlier parts) in {s.wall_s:.1f} s")
    typer.echo(f"  written to {s.out_dir}")
    for cid, err in s.errors[:5]:
        typer.echo(f"  failed {cid}: {err}", err=True)
    if s.n_failed:
        raise typer.Exit(1)
