"""What ``pantosweep run`` would compute, before it runs (``pantosweep plan``).

    p = preview("scenarios/quick.toml", workers=2)   # counts, batches, and a calibration
    p.estimate_s, p.batch_bytes

The counts come from the run's own planning (`sweep.study.points.build_study`,
`sweep.run.study_run.StudyRun` and `make_study_batches` for a fresh run with ``workers``), so
they are the run's. The calibration is short and real: the first batch's static state is solved
(TCUD, timed), one of its cases is prepared for a passage of `CALIBRATION_STEPS` steps and
run on the scenario's backend (taichi: twice, the second timed, as the first compiles the
kernels), and, on the taichi backend, the case is packed at two passage lengths, which gives
a case's kernel memory as a fixed part plus a part per step. The time estimate scales the
measured step time by every case's steps; it is an estimate: lanes run several cases side
by side (shorter), a batch's start-up and its statistics add time (longer).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from pathlib import Path

from sweep.io.code_digest import code_digest
from sweep.pantograph.model import KMH_PER_M_S
from sweep.run.cases import Batch, make_study_batches
from sweep.study.plan import RunPlan
from sweep.run.store import RunStore, check_reuse_sources
from sweep.run.study_run import StudyRun
from sweep.scenario import load_scenario
from sweep.study.points import build_study

CALIBRATION_STEPS = 200


@dataclass
class Calibration:
    backend: str
    arch: str
    steps: int  # steps of the calibration passage
    step_s: float  # wall time per step of one case alone (taichi: its second run)
    tcud_s: float  # one static state (TCUD and defects installed)
    case_bytes_fixed: int = 0  # taichi: a case's packed arrays, apart from ...
    case_bytes_per_step: int = 0  # ... its per-step histories and tables


@dataclass
class Preview:
    scenario: Path
    name: str
    backend: str
    workers: int
    dimensions: list[tuple[str, int, str]]  # (dimension, size, its values)
    n_cases: int
    n_rows: int  # rows of cases.parquet: a case per pantograph of its train and per study point
    n_computations: int  # cases computed (the others share one: ideal over realisations)
    n_states: int  # distinct static states (TCUD solves)
    n_factors: int  # system matrices factorised: per static state and settings that change them
    n_points: int  # parameter-study points (1 without a study)
    batches: list[tuple[int, int]]  # per batch: its cases and their steps in all
    calibration: Calibration | None = None
    warnings: list[str] = field(default_factory=list)
    reused: dict[str, int] = field(default_factory=dict)  # ``--reuse`` directory -> cases it would give


    @property
    def steps_total(self) -> int:
        return sum(b[1] for b in self.batches)

    @property
    def estimate_s(self) -> float | None:
        """Wall time estimated: the steps over the workers at the measured step time, plus the
        static states (each worker solves those of its batches)."""
        c = self.calibration
        if c is None:
            return None
        per_batch = [steps * c.step_s for _, steps in self.batches]
        compute = max(sum(per_batch) / self.workers, max(per_batch, default=0.0))
        return compute + c.tcud_s * max(1.0, self.n_states / self.workers)

    def batch_bytes(self) -> list[int] | None:
        """Kernel memory of every batch (taichi): the cases' fixed parts and their steps."""
        c = self.calibration
        if c is None or not c.case_bytes_fixed:
            return None
        return [n * c.case_bytes_fixed + steps * c.case_bytes_per_step for n, steps in self.batches]


def _values(xs) -> str:
    xs = list(xs)
    text = ", ".join(str(x) for x in xs[:6])
    return text + (f", ... ({len(xs)})" if len(xs) > 6 else "")


def preview(scenario_path: str | Path, workers: int = 1, arch: str = "cpu", calibrate: bool = True,
            reuse=()) -> Preview:
    """``reuse``: run directories whose finished cases a run with ``--reuse`` would take
    (counted, `RunStore.reuse`; the cases left are planned as computed)."""
    sources = check_reuse_sources(reuse)
    scn = load_scenario(scenario_path)
    study = build_study(scn)
    run = StudyRun.of(scn, study)
    plan, cases = run.plan, run.cases
    taken: dict[str, int] = {}
    if sources:
        probe = RunStore(Path(scenario_path).parent / ".pantosweep-plan-probe")  # nothing is written
        probe.code = code_digest()
        taken, _ = probe.reuse(sources, cases, plan.timeseries, take=False)
        left = [c for c in cases if c.case_id not in probe.taken_ids]
    else:
        left = cases
    computed = [c for c in left if c.computed]
    runs = run.point_runs(computed, arch)
    batches = make_study_batches(lambda c: runs[c.point], computed, plan.batch_cases, workers)
    states = {b.geometry_id for b in batches}
    point_of = {c.case_id: c.point for c in computed}
    factors = {(b.geometry_id, runs[point_of[b.tasks[0].case_id]].share) for b in batches}
    dims = [("speeds_kmh", len(plan.speeds_kmh), _values(f"{v:g}" for v in plan.speeds_kmh)),
            ("realisations", plan.n_realisations, scn.irregularity.source),
            ("trains", len(plan.trains), _values("[" + ", ".join(f"{p:g}" for p in t) + "]" for t in plan.trains)),
            ("defect_sets", len(plan.defect_sets), _values(ds.name for ds in plan.defect_sets)),
            ("methods", len(plan.methods), _values(plan.methods))]
    for key, values in study.grid.items():
        dims.append((f"grid {key}", len(values), _values(values)))
    if study.sample is not None:
        s = study.sample
        pairing = "paired with the realisations" if s.pair_with_realisations else "crossed with the realisations"
        dims.append(("samples", s.n_points, f"{s.design}, n = {s.n}, seed {s.seed}, {len(s.keys)} parameters "
                                            f"({_values(k.text for k in s.keys)}), {pairing}"))
    p = Preview(
        scenario=Path(scenario_path), name=scn.name, backend=plan.backend, workers=workers, dimensions=dims,
        n_cases=len(cases), n_rows=sum(len(c.positions_m) for c in run.entries), n_computations=len(computed),
        n_states=len(states), n_factors=len(factors), n_points=len(study.points),
        batches=[(len(b.tasks), sum(t.n_steps for t in b.tasks)) for b in batches],
        warnings=list(run.warnings), reused=taken)
    if calibrate and batches:
        p.calibration = _calibrate(plan, batches[0])
    return p


def _calibrate(plan: RunPlan, batch: Batch) -> Calibration:
    from sweep.dynamics import batch as dyn_batch
    from sweep.run.worker import static_state

    ctx = batch.context
    t0 = time.perf_counter()
    state = static_state(ctx, batch.geometry_id, batch.geometry_offsets, batch.defects)
    tcud_s = time.perf_counter() - t0
    task = batch.tasks[0]
    dt = plan.settings.time_step_s
    n_cal = max(1, min(CALIBRATION_STEPS, task.n_steps))

    def spec(n_steps: int) -> dyn_batch.CaseSpec:
        end = ctx.start_x_m + task.speed_kmh / KMH_PER_M_S * dt * n_steps
        return replace(task.spec, state=state, end_x_m=end)

    run = [spec(n_cal)]
    if ctx.backend == "taichi":  # the first launch compiles the kernels: not timed
        dyn_batch.run_cases(run, backend=ctx.backend, arch=ctx.arch, max_batch=1)
    t0 = time.perf_counter()
    dyn_batch.run_cases(run, backend=ctx.backend, arch=ctx.arch, max_batch=1)
    step_s = (time.perf_counter() - t0) / n_cal
    cal = Calibration(ctx.backend, ctx.arch, n_cal, step_s, tcud_s)
    if ctx.backend == "taichi":
        from kernels.layout import pack
        from sweep.dynamics.prepare import prepare_all

        sizes = []
        for n in (n_cal, 2 * n_cal):
            (pc,) = prepare_all([spec(n)])
            arrays = pack([pc], lanes=1)
            sizes.append((pc.n_steps, sum(arrays[k].nbytes for k in arrays.field_names())))
        (n1, b1), (n2, b2) = sizes
        cal.case_bytes_per_step = max(0, round((b2 - b1) / max(1, n2 - n1)))
        cal.case_bytes_fixed = max(0, b1 - cal.case_bytes_per_step * n1)
    return cal
