"""``pantosweep run SCENARIO.toml --out DIR``: the method-comparison sweep of a scenario."""

from __future__ import annotations

from pathlib import Path

import typer

from sweep.cli.base import VERBOSE_HELP, app
from sweep.run.executor import DEFAULT_SCHEDULER_TIMEOUT_S


class _RichProgress:
    """Cases done out of all, failures, elapsed time and an ETA on stderr. The bar moves by
    time steps at every chunk of a running batch; a case counts as done when its batch ends.
    Until the first chunk it says what is being prepared (static states, the kernels'
    compile on a first run). The ETA is the steps left at the run's own pace since its
    first chunk (`eta_s`: wall time over steps, so the static states and statistics between
    the kernels' chunks count, which a rate measured within chunks leaves out)."""

    def __init__(self, clock=None) -> None:
        import time

        from rich.console import Console
        from rich.progress import BarColumn, Progress, TaskProgressColumn, TextColumn, TimeElapsedColumn

        self.clock = clock or time.monotonic
        self.bar = Progress(TextColumn("cases {task.fields[cases]}/{task.fields[total_cases]}"),
                            TextColumn("{task.fields[states]}"), BarColumn(),
                            TaskProgressColumn(), TextColumn("{task.fields[failed]} failed"), TimeElapsedColumn(),
                            TextColumn("ETA {task.fields[eta]}"), console=Console(stderr=True))
        self.task = None
        self.failed = 0
        self.cases = 0
        self.started = False
        self.total_steps = self.done_steps = 0
        self.first: tuple[float, int] | None = None  # (time, steps done) at the first chunk
        self.states = ""

    def start(self, total: int, completed: int, steps_total: int = 0, steps_done: int = 0) -> None:
        if self.task is not None:  # a precision-targeted run's next round: a bar of its own
            self.bar.remove_task(self.task)
        self.bar.start()
        self.started = True
        self.cases = completed
        self.first = None
        # Nothing left to compute (a resume of a finished run): a full bar, not an empty one.
        self.total_steps = steps_total if steps_total > 0 else 1
        self.done_steps = steps_done if steps_total > 0 else 1
        left = steps_total > 0 and steps_done < steps_total
        self.states = ""
        self.task = self.bar.add_task("steps", total=self.total_steps, completed=self.done_steps, failed=0,
                                      cases=completed, total_cases=total, states=self._states(left),
                                      eta="-:--:--" if left else "0:00:00")

    def _states(self, preparing: bool) -> str:
        prep = "preparing: static states, kernels" if preparing and self.first is None else ""
        return " ".join(x for x in (self.states, prep) if x)

    def static_states(self, n: int) -> None:
        """The static states (TCUD solves) the computations need, shown with the cases."""
        self.states = f"({n} static state{'s' if n != 1 else ''})"
        self.bar.update(self.task, states=self._states(self.done_steps < self.total_steps))

    def eta_s(self) -> float | None:
        """Seconds left at the pace since the first chunk (None before a second report)."""
        if self.first is None:
            return None
        t0, s0 = self.first
        done, dt = self.done_steps - s0, self.clock() - t0
        if done <= 0 or dt <= 0:
            return None
        return max(self.total_steps - self.done_steps, 0) * dt / done

    def steps(self, n: int) -> None:
        self.done_steps += n
        if self.first is None:  # the first chunk: what came before it (compile, TCUD) is not the pace
            self.first = (self.clock(), self.done_steps)
        eta = self.eta_s()
        self.bar.update(self.task, advance=n, states=self._states(False),
                        eta="-:--:--" if eta is None else _clock(eta))

    def advance(self, n: int, n_failed: int) -> None:
        self.failed += n_failed
        self.cases += n
        self.bar.update(self.task, failed=self.failed, cases=self.cases)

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


def _clock(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


def _print_summary(out_dir: Path) -> None:
    """The run's summary per method and speed with the EN 50367 acceptance (stdout)."""
    from rich.console import Console
    from rich.measure import Measurement

    from sweep.run.summary import rich_table, summary_from_dir

    table = rich_table(summary_from_dir(out_dir))
    probe = Console(width=100_000)
    # As wide as the table wants (a study's grid keys are long headers), at least 120 columns.
    need = Measurement.get(probe, probe.options, table).maximum
    Console(width=max(Console().width, 120, need)).print(table)


@app.command(short_help="Run a scenario's sweep: every case, the tables and a summary.")
def run(
    scenario: Path = typer.Argument(..., help="Scenario TOML file."),
    out: Path = typer.Option(..., "--out", metavar="DIR", help="Output directory."),
    arch: str = typer.Option("cpu", "--arch", metavar="cpu|cuda", help="Taichi arch of the taichi backend: cpu or cuda."),
    workers: int | None = typer.Option(
        None, "--workers", metavar="N", help="Worker processes: of the local pool (default 1: this process) or of the "
        "Dask LocalCluster (default: the CPU count); not with --scheduler."),
    resume: bool = typer.Option(False, "--resume", help="Continue the run in DIR: compute only the missing cases "
                                "(a batch stopped in its middle continues where it stopped)."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Start the run in DIR over: remove its finished cases "
                                   "(how many is said). Without it or --resume, a DIR with finished cases is "
                                   "refused."),
    accept_code_change: bool = typer.Option(
        False, "--accept-code-change", help="With --resume: keep the finished cases of a run made by other code "
        "(another pantosweep version or source; refused without it), recorded in run.json; its stopped batches "
        "run from their start."),
    reuse: list[Path] = typer.Option(
        None, "--reuse", metavar="OTHER_DIR", help="Take the finished cases of another run directory instead of "
        "computing them, where their case id, schema version and code are this run's; repeat for several."),
    executor: str = typer.Option("local", "--executor", metavar="local|dask", help="Where batches run: local (process pool) or dask "
                                 "(dask.distributed)."),
    scheduler: str | None = typer.Option(
        None, "--scheduler", metavar="ADDRESS", help="Address of a running Dask scheduler (tcp://HOST:8786) for --executor dask; "
        "without it a LocalCluster is started."),
    scheduler_timeout: float = typer.Option(DEFAULT_SCHEDULER_TIMEOUT_S, "--scheduler-timeout",
                                            help="Seconds to wait for the Dask scheduler."),
    verbose: bool = typer.Option(False, "--verbose", help=VERBOSE_HELP),
) -> None:
    """Run the cases speeds x realisations x trains x defect sets x methods of a scenario.

    Writes DIR/cases.parquet, DIR/psd.parquet, DIR/comparison.parquet, DIR/timeseries/
    (unless the scenario's output.timeseries is false) and the per-case parts (DIR/parts/)
    that --resume continues from, then prints a summary per method and speed with the
    EN 50367 acceptance. Ctrl-C stops within about a second and keeps the finished cases
    and the state of the running batches (taichi backend); --resume continues them.
    `pantosweep plan` shows what a run would compute.

    Exit codes: 0 every case ok; 1 some case failed (its error is in cases.parquet) or a
    worker died; 2 bad input (scenario, options, a DIR that holds something else or
    finished cases without --resume/--overwrite, --resume of a run made by other code
    without --accept-code-change, --executor dask without dask.distributed, a scheduler
    that does not answer); 130 interrupted by Ctrl-C (SIGINT); 143 stopped by SIGTERM.
    """
    from concurrent.futures.process import BrokenProcessPool

    from kernels.runtime import set_verbose

    set_verbose(verbose)  # before taichi is imported, here and in the workers

    from sweep.run.driver import run_sweep
    from sweep.run.executor import WorkerLostError
    from sweep.run.interrupt import RunInterrupted, exit_on_further_signals
    from sweep.cli.startup import raise_if_interrupted

    raise_if_interrupted()  # a Ctrl-C during those imports, whatever caught its exception

    from sweep.run.precision import precision_target, round_line, run_precise
    from sweep.scenario import load_scenario

    target = precision_target(load_scenario(scenario))
    bar = _RichProgress()
    try:
        kw = dict(arch=arch, workers=workers, resume=resume, overwrite=overwrite, progress=bar, executor_kind=executor,
                  scheduler=scheduler, scheduler_timeout_s=scheduler_timeout, accept_code_change=accept_code_change,
                  reuse=reuse or None)
        if target is None:
            s = run_sweep(scenario, out, **kw)
        else:
            def on_round(r: dict) -> None:
                bar.stop()  # the round's line below its bar; the next round starts a new one
                typer.echo(round_line(target, r))

            s, _ = run_precise(scenario, out, target, on_round=on_round, **kw)
    except (BrokenProcessPool, WorkerLostError) as err:
        bar.stop()  # before the message, so that it is not drawn over
        typer.echo(f"error: a worker process died ({err}); the finished cases are kept in {out}/parts: "
                   "rerun with --resume", err=True)
        raise typer.Exit(1) from None
    except RunInterrupted as stop:
        exit_on_further_signals()
        bar.stop()
        if not stop.total_cases:  # before the run directory was opened: nothing kept to speak of
            raise
        saved = (f", and the state of {stop.saved_batches} running batch{'es' if stop.saved_batches != 1 else ''}"
                 if stop.saved_batches else "")
        typer.echo(f"interrupted ({stop.signal_name}): {stop.kept_cases} of {stop.total_cases} cases are done and "
                   f"kept in {out}/parts{saved} (temporary files removed); continue with:\n"
                   f"  pantosweep run {scenario} --out {out} --resume", err=True)
        raise typer.Exit(stop.exit_code) from None
    finally:
        bar.stop()
    continued = (f"; {s.n_continued} batch{'es' if s.n_continued != 1 else ''} with a saved state to continue "
                 "from" if s.n_continued else "")
    points = f" of {s.n_points} parameter points" if s.n_points > 1 else ""
    states = (f"; {s.n_static_states} static state{'s' if s.n_static_states != 1 else ''} (TCUD) solved for them"
              if s.n_computed else "")
    taken = "".join(f", {n} taken from {d}" for d, n in s.taken_from.items())
    typer.echo(f"{s.n_cases} cases{points}: {s.n_ok} ok, {s.n_failed} failed ({s.n_computed} computed now, "
               f"{s.n_reused} from earlier parts{taken}{continued}{states}) in {s.wall_s:.1f} s")
    typer.echo(f"  written to {s.out_dir}")
    _print_summary(s.out_dir)
    for cid, err in s.errors[:5]:
        typer.echo(f"  failed {cid}: {err}", err=True)
    if s.n_failed:
        raise typer.Exit(1)
