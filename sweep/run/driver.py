"""``pantosweep run``: plan the cases, compute the missing ones, rebuild the tables.

    summary = run_sweep("scenarios/quick.toml", "results/demo/quick", workers=2, resume=True)
    summary = run_sweep("scenarios/quick.toml", "out", executor_kind="dask", scheduler="tcp://h:8786")

1. load and plan the scenario (`sweep.run.plan`), expand the cases (`sweep.run.cases`);
2. open and lock the run directory (`sweep.run.store`): a run of the same scenario is
   resumed (``resume``, its parts read back, damaged ones moved aside) or started over,
   anything else is an error;
3. the irregularity profiles (key points, filtered series) of the realisations that still
   have cases to compute (`sweep.run.profiles`, this process: a stochastic model is
   fitted once);
4. batches to the executor (`sweep.run.executor`: local process pool or Dask, started
   before the directory is touched); each result is written as parts as soon as it
   arrives (the parent alone writes, once per case), the progress sink is told;
5. cases.parquet, psd.parquet and comparison.parquet rebuilt from all the parts.

SIGINT and SIGTERM stop a run (`sweep.run.interrupt`): the workers are stopped, the
finished cases stay, temporary files are removed and `RunInterrupted` reaches the caller
with the count of the cases kept (the CLI exits with 130 or 143).
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

from sweep.io.parquet import provenance, write_parquet_atomic
from sweep.pantograph.tuning import target_mean_force_N
from sweep.run.cases import Case, expand_cases, make_batches, run_context
from sweep.run.comparison import comparison_table
from sweep.run.interrupt import RunInterrupted, stop_on_signals
from sweep.run.executor import (DEFAULT_SCHEDULER_TIMEOUT_S, DaskExecutor, LocalExecutor, check_executor_options,
                                make_executor)
from sweep.run.plan import RunPlan, build_plan
from sweep.run.profiles import realisation_profiles
from sweep.run.store import SCHEMA_VERSION, RunStore, now_utc
from sweep.run.worker import run_batch
from sweep.scenario import load_scenario


class Progress(Protocol):
    def start(self, total: int, completed: int) -> None: ...
    def advance(self, n: int, n_failed: int) -> None: ...
    def warn(self, message: str) -> None: ...


@dataclass
class RunSummary:
    out_dir: Path
    n_cases: int
    n_ok: int
    n_failed: int
    n_computed: int  # computations run by this invocation
    n_reused: int  # cases already done before it
    wall_s: float
    errors: list[tuple[str, str]] = field(default_factory=list)  # (case_id, error) of failed cases


def _write_results(results, sharing: dict[str, list[Case]], store: RunStore, plan: RunPlan,
                   progress: Progress | None, written: set[str]) -> None:
    """Each computed case's parts as soon as its batch arrives (every case sharing it too)."""
    for outcomes in results:
        for o in outcomes:
            if o.case_id in written:  # an executor that delivered a result twice: keep the first
                continue
            written.add(o.case_id)
            group = sharing[o.case_id]
            for c in group:
                store.write_case(c, o, target_mean_force_N(c.speed_kmh, plan.mean_force_target))
            if progress is not None:
                progress.advance(len(group), len(group) if o.status != "ok" else 0)


def run_sweep(scenario_path: str | Path, out_dir: str | Path, arch: str = "cpu", workers: int | None = None,
              resume: bool = False, progress: Progress | None = None,
              executor: LocalExecutor | DaskExecutor | None = None, executor_kind: str = "local",
              scheduler: str | None = None,
              scheduler_timeout_s: float = DEFAULT_SCHEDULER_TIMEOUT_S) -> RunSummary:
    """``workers``: local pool size (default 1) or LocalCluster size (default: CPU count);
    ``executor`` (already open, left open) overrides ``executor_kind``/``scheduler``."""
    t0 = time.perf_counter()
    if executor is None:  # bad options fail before the scenario is read
        check_executor_options(executor_kind, workers, scheduler, arch, scheduler_timeout_s)
    scn = load_scenario(scenario_path)
    plan = build_plan(scn)
    cases = expand_cases(plan)
    by_id = {c.case_id: c for c in cases}
    for message in plan.warnings:
        _warn(progress, message)
    with stop_on_signals():
        own = executor is None
        ex = executor or make_executor(executor_kind, workers, scheduler, arch, plan.backend, scheduler_timeout_s)
        try:
            return _run(scn, plan, cases, by_id, out_dir, arch, resume, progress, ex, t0)
        finally:
            if own:
                ex.close()


def _warn(progress: Progress | None, message: str) -> None:
    if progress is not None and hasattr(progress, "warn"):
        progress.warn(message)
    else:
        warnings.warn(message, stacklevel=3)


def _run(scn, plan: RunPlan, cases: list[Case], by_id: dict[str, Case], out_dir, arch: str, resume: bool,
         progress: Progress | None, ex, t0: float) -> RunSummary:
    where = ex.describe()
    store = RunStore(out_dir)
    done = store.open(plan.fingerprint, str(scn.path), scn.name, resume,
                      {"started_utc": now_utc(), "arch": arch, "resume": resume, **where}, timeseries=plan.timeseries)
    try:
        return _run_locked(scn, plan, cases, by_id, store, done, arch, progress, ex, t0, where)
    except RunInterrupted as stop:
        store.remove_temporaries()
        stop.kept_cases, stop.total_cases = len(store.done_ids() & set(by_id)), len(cases)
        store.record_invocation(interrupted=stop.signal_name, finished_utc=now_utc())
        raise
    finally:
        store.close()


def _run_locked(scn, plan: RunPlan, cases: list[Case], by_id: dict[str, Case], store: RunStore, done: set[str],
                arch: str, progress: Progress | None, ex, t0: float, where: dict) -> RunSummary:
    workers = where["workers"]
    for message in store.warnings:
        _warn(progress, message)
    n_reused = sum(c.case_id in done for c in cases)

    # Cases sharing a computation that is already done are copied, not recomputed.
    for c in cases:
        if c.case_id not in done and not c.computed and c.compute_id in done:
            store.copy_case(by_id[c.compute_id], c)
            done.add(c.case_id)
    sharing: dict[str, list[Case]] = {}
    for c in cases:
        if c.case_id not in done:
            sharing.setdefault(c.compute_id, []).append(c)
    todo = [by_id[cid] for cid in sharing]
    profiles = realisation_profiles(plan, {c.realisation for c in todo if c.needs_offsets})
    batches = make_batches(plan, run_context(plan, arch), todo, profiles, workers)
    store.record_invocation(pending_cases=sum(len(v) for v in sharing.values()), computations=len(todo))

    if progress is not None:
        progress.start(len(cases), len(done))
    written: set[str] = set()
    results = ex.map_batches(run_batch, batches)
    try:
        _write_results(results, sharing, store, plan, progress, written)
    finally:
        close = getattr(results, "close", None)
        if close is not None:
            close()  # after an interrupt: the executor stops its workers now

    table = store.read_cases(cases)
    meta = provenance(
        command="run", scenario_file=str(scn.path), scenario_text=scn.text, scenario_name=scn.name, arch=arch,
        workers=workers, executor=where["executor"], scheduler=where.get("scheduler"), fingerprint=plan.fingerprint,
        settings=plan.settings_dict(), irregularity=plan.irregularity_dict(), speeds_kmh=list(plan.speeds_kmh),
        methods=list(plan.methods), defect_sets=plan.defects_dict(), n_realisations=plan.n_realisations,
        pantograph_positions_m=[list(t) for t in plan.trains], schema_version=SCHEMA_VERSION,
        invocations=store.info["invocations"],
    )
    write_parquet_atomic(table, store.dir / "cases.parquet", meta)
    write_parquet_atomic(store.read_psd(cases), store.dir / "psd.parquet", meta)
    write_parquet_atomic(comparison_table(table), store.dir / "comparison.parquet", meta)
    wall = time.perf_counter() - t0
    store.record_invocation(finished_utc=now_utc(), wall_s=round(wall, 3))
    per_case = table[table["pantograph"] == 0]  # a row per case and pantograph; the status is the case's
    bad = per_case[per_case["status"] != "ok"]
    return RunSummary(store.dir, len(per_case), int((per_case["status"] == "ok").sum()), len(bad), len(todo),
                      n_reused, wall, list(zip(bad["case_id"], bad["error"])))
