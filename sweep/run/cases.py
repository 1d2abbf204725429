"""The cases of a sweep, their stable ids, and the batches they are computed in.

Cases are the cartesian product speeds x realisations x trains x defect sets x methods,
ordered by speed, then realisation, then train, then defect set, then method (the
scenario's orders); a train is its pantographs' positions (`RunPlan.trains`). A case id
is the first 16 hex digits of the sha256 of a canonical JSON of everything that sets the
case's result (catenary, mesh, statics, pantograph and mean-force target, dynamics
settings and backend, analysis window and filter, method, speed, realisation and, for tcud
and rigid, the irregularity and the content of its input files;
``irregularity.rigid_profile`` for rigid only; a defect set other than "none", its name and
the defects that change something; a train of more than one pantograph, its positions;
with ``irregularity.dropper_position_std_m`` > 0, for every method, the realisation's
as-built dropper positions, ``as_built_droppers_m``). Output options and the arch are not
part of it, and the cases of "none" with one pantograph (and the droppers as designed) keep
the ids they had before defect sets, trains and as-built droppers existed.

Shared computations
    The ideal method does not see the irregularity, so the ideal cases of realisations
    1..n-1 share the computation of realisation 0 (``compute_id``, per defect set); each
    still has its own row, id and outputs. A static state (TCUD, then the installation
    defects) is solved once per distinct geometry (``geometry_id``): the nominal one for
    ideal and rigid at every speed and realisation, one per realisation for tcud, each with
    the defects it builds in (height faults: ideal and tcud; installation defects: all);
    batches group cases of one geometry so a worker solves it once and reuses it
    (`sweep.run.worker`).

As-built droppers
    With ``dropper_position_std_m`` > 0 every method of realisation k runs on k's as-built
    design (`RunPlan.realisation_design`): the positions enter every case's id and geometry
    id, so each realisation has its own static states (ideal and rigid share one per
    realisation, tcud has its own) and ideal computes every realisation (its ``compute_id``
    is its own). A batch holds one geometry, hence one realisation, and its `RunContext`
    carries that realisation's design.
"""

from __future__ import annotations

import dataclasses
import math
from collections import OrderedDict
from dataclasses import dataclass
from typing import TYPE_CHECKING

from sweep.catenary.design import CatenaryDesign
from sweep.defects.model import NO_DEFECTS, DefectSet
from sweep.dynamics.methods import LinearProfile, StaticsOptions, method_inputs
from sweep.dynamics.types import CaseSpec
from sweep.io.hashing import sha256_hex, sha256_hex_sharing
from sweep.scopes import SHARED, Scope, sections_of

if TYPE_CHECKING:  # the plan (and the scenario machinery) only where batches are made
    from sweep.study.plan import RunPlan
    from sweep.run.profiles import RealisationProfiles

CASE_ID_HEX = 16
SINGLE = (0.0,)  # one pantograph
# The settings dict's sections that make a static state.
GEOMETRY_SECTIONS = sections_of(Scope.GEOMETRY)


def train_label(positions_m: tuple[float, ...]) -> str:
    """``(0.0, 200.0) -> "0,200"``: a train in tables (column ``pantograph_positions_m``) and
    titles; distinct positions give distinct labels (the shortest repr of each float)."""
    return ",".join(r[:-2] if (r := repr(float(p))).endswith(".0") else r for p in positions_m)


@dataclass(frozen=True)
class Case:
    case_id: str
    speed_kmh: float
    method: str
    realisation: int
    seed: int
    compute_id: str  # the case whose computation this one shares (itself, or ideal of realisation 0)
    geometry_id: str  # the static state it runs on
    defect_set: str = NO_DEFECTS
    positions_m: tuple[float, ...] = SINGLE  # the train's pantographs, behind the leading one
    point: int = 0  # the parameter study's point (`sweep.study.points`; 0 without a study)

    @property
    def train(self) -> str:
        return train_label(self.positions_m)

    @property
    def computed(self) -> bool:
        return self.compute_id == self.case_id

    @property
    def needs_offsets(self) -> bool:
        """tcud (its geometry) and rigid (its z_r) need the realisation's key-point offsets."""
        return self.method != "ideal"


def built_in_defects(defects: DefectSet, method: str) -> list[dict]:
    """The defects a method's static state builds in: all but the height faults under rigid
    (they go to its z_r)."""
    return [d.describe() for d in defects.active if method != "rigid" or d.installation]


def _as_built_key(positions) -> list[list[float]]:
    return [[float(x) for x in span] for span in positions]


def geometry_id(settings: dict, irregularity: dict, method: str, realisation: int,
                defects: DefectSet = DefectSet(NO_DEFECTS), as_built=None) -> str:
    """``settings`` = `RunPlan.settings_dict`, ``irregularity`` = `RunPlan.irregularity_dict(method)`,
    ``as_built`` = `RunPlan.as_built_positions(realisation)` (None: the droppers as designed)."""
    base = {k: settings[k] for k in GEOMETRY_SECTIONS}  # the sections of geometry scope
    if method == "tcud":
        base |= {"irregularity": irregularity, "realisation": int(realisation)}
    if as_built is not None:
        base["as_built_droppers_m"] = _as_built_key(as_built)
    built_in = built_in_defects(defects, method)
    if built_in:
        base["defects"] = built_in
    return sha256_hex_sharing(base, "catenary")


def case_params(settings: dict, irregularity: dict, method: str, speed_kmh: float, realisation: int,
                defects: DefectSet = DefectSet(NO_DEFECTS), positions_m: tuple[float, ...] = SINGLE,
                as_built=None) -> dict:
    """What sets a case's result (see the module docstring); ``as_built`` as for `geometry_id`."""
    p = settings | {"method": method, "speed_kmh": float(speed_kmh), "realisation": int(realisation)}
    if method != "ideal":
        p["irregularity"] = irregularity
    if as_built is not None:
        p["as_built_droppers_m"] = _as_built_key(as_built)
    if defects.name != NO_DEFECTS:
        p["defect_set"] = {"name": defects.name, "defects": defects.describe()}
    if tuple(positions_m) != SINGLE:
        p["pantograph_positions_m"] = [float(x) for x in positions_m]
    return p


def expand_cases(plan: RunPlan, realisations: tuple[int, ...] | None = None, point: int = 0) -> list[Case]:
    """The cases of ``plan`` (of its ``realisations`` only where given: a sample paired
    with its realisation), as cases of the study's ``point``."""
    settings = plan.settings_dict()
    irr = {m: plan.irregularity_dict(m) for m in plan.methods}
    out = []
    geometry: dict[tuple, str] = {}  # the same for every speed
    for v in plan.speeds_kmh:
        ideal_rep: dict[tuple, str] = {}
        for k in (range(plan.n_realisations) if realisations is None else realisations):
            as_built = plan.as_built_positions(k)  # None: as designed (ideal shared over realisations)
            own = () if as_built is None else (k,)
            for train in plan.trains:
                for ds in plan.defect_sets:
                    for m in plan.methods:
                        cid = sha256_hex_sharing(case_params(settings, irr[m], m, v, k, ds, train, as_built),
                                                 "catenary")[:CASE_ID_HEX]
                        if m == "ideal":
                            compute = ideal_rep.setdefault((ds.name, train, *own), cid)
                        else:
                            compute = cid
                        geo = geometry.get((m, k, ds.name))
                        if geo is None:
                            geo = geometry[(m, k, ds.name)] = geometry_id(settings, irr[m], m, k, ds, as_built)
                        out.append(Case(cid, float(v), m, k, plan.seed, compute, geo, ds.name, train, point))
    ids = [c.case_id for c in out]
    if len(set(ids)) != len(ids):  # 64 bits: a collision means a bug in case_params
        raise RuntimeError("duplicate case ids")
    return out


# --- batches --------------------------------------------------------------------------------


@dataclass(frozen=True)
class CaseTask:
    """A computed case as its batch carries it: its `CaseSpec` without the static state
    (``state`` None: the worker solves or reuses it, `CaseSpec.with_state`), with the
    pantograph's uplift tuned to the speed, the rigid method's z_r
    (`RealisationProfiles.rigid`), the train and its own dynamics settings (a study's
    contact stiffness); its method; its planned time steps (`RunPlan.passage_steps`: the
    progress bar's unit)."""

    spec: CaseSpec
    method: str
    n_steps: int = 0

    @property
    def case_id(self) -> str:
        return self.spec.case_id

    @property
    def speed_kmh(self) -> float:
        return self.spec.speed_kmh

    @property
    def positions_m(self) -> tuple[float, ...]:
        return self.spec.pantograph_offsets_m


@dataclass(frozen=True)
class RunContext:
    """What every batch of a run shares (small, picklable: sent with each batch); ``design``
    the catenary its static state is solved for: the plan's, or a batch's realisation's
    as-built design (`make_study_batches`)."""

    design: CatenaryDesign
    contact_element_m: float
    messenger_element_m: float | None
    statics: StaticsOptions
    backend: str
    arch: str
    start_x_m: float
    end_x_m: float
    window_m: tuple[float, float]
    cutoff_hz: float
    filter_order: int
    filter_mode: str
    psd_segment_m: float
    timeseries: bool
    timeseries_decimation: int


@dataclass(frozen=True)
class Batch:
    context: RunContext
    geometry_id: str
    geometry_offsets: LinearProfile | None  # key-point offsets (x_m, z_m); None: the nominal geometry
    tasks: tuple[CaseTask, ...]
    defects: DefectSet = DefectSet(NO_DEFECTS)  # installed after TCUD (`sweep.defects.install`)
    key: str = ""  # `batch_key`: names the batch's saved state when a run stops in its middle
    checkpoint: dict | None = None  # that state (`sweep.run.monitor`), to continue from

    @property
    def case_ids(self) -> tuple[str, ...]:
        return tuple(t.case_id for t in self.tasks)


def batch_key(context: RunContext, case_ids) -> str:
    """The same cases in the same order on the same backend and arch: the same batch."""
    return sha256_hex({"backend": context.backend, "arch": context.arch, "cases": list(case_ids)})[:CASE_ID_HEX]


def run_context(plan: RunPlan, arch: str) -> RunContext:
    scn = plan.scenario
    return RunContext(
        design=plan.design, contact_element_m=scn.mesh.contact_element_m,
        messenger_element_m=scn.mesh.messenger_element_m,
        statics=StaticsOptions(scn.statics.max_iterations, scn.statics.tolerance_N,
                               tuple(scn.statics.release_droppers)),
        backend=plan.backend, arch=arch, start_x_m=plan.start_x_m, end_x_m=plan.end_x_m,
        window_m=plan.window_m, cutoff_hz=plan.cutoff_hz, filter_order=plan.filter_order,
        filter_mode=plan.filter_mode, psd_segment_m=plan.psd_segment_m,
        timeseries=plan.timeseries, timeseries_decimation=plan.timeseries_decimation,
    )


@dataclass(frozen=True)
class PointRun:
    """What the batches need of a study point (`sweep.study.points.Point`): its plan, its
    batch context and the irregularity profiles of its realisations; ``share`` names what
    its batches may share with other points' (`share_key`)."""

    plan: RunPlan
    context: RunContext
    profiles: dict[int, RealisationProfiles]
    share: str = ""


def share_key(plan: RunPlan) -> str:
    """Points whose cases may run in one batch on one static state and one factorised
    system: their settings of geometry, factor and batch scope (`sweep.scopes.SHARED`) must
    be equal (the geometry id says the static state is); those of case and step scope (the
    pantograph, the mean-force target, the contact stiffness, the iteration controls, ...)
    each case carries."""
    return sha256_hex_sharing(plan.settings_of(SHARED), "catenary")


def make_batches(plan: RunPlan, context: RunContext, cases: list[Case], profiles: dict[int, RealisationProfiles],
                 workers: int = 1, fixed: list[tuple[str, ...]] = ()) -> list[Batch]:
    """Batches of the computed ``cases`` of one plan (`make_study_batches` with one point)."""
    single = PointRun(plan, context, profiles)
    return make_study_batches(lambda c: single, cases, plan.batch_cases, workers, fixed)


def make_study_batches(run_of, cases: list[Case], batch_cases: int, workers: int = 1,
                       fixed: list[tuple[str, ...]] = ()) -> list[Batch]:
    """Batches of the computed ``cases``, grouped by geometry (and, in a study, by
    `share_key`), at most ``batch_cases`` each; with several workers small enough that
    every worker gets work. ``run_of(case)``: its point's `PointRun`. ``fixed``: case-id
    tuples that form batches as they are (batches stopped in their middle, which continue
    from their saved state), first; each must lie in ``cases`` and share a geometry."""
    by_id = {c.case_id: c for c in cases}
    chunks: list[list[Case]] = []
    taken: set[str] = set()
    for ids in fixed:
        chunks.append([by_id[i] for i in ids])
        taken.update(ids)
    groups: OrderedDict[tuple[str, str], list[Case]] = OrderedDict()
    for c in cases:
        if c.case_id not in taken:
            groups.setdefault((c.geometry_id, run_of(c).share), []).append(c)
    size = batch_cases
    if workers > 1:
        size = max(1, min(size, math.ceil(len(cases) / workers)))
    batches = []
    keypoint_x_m: dict[int, object] = {}  # per design (points share theirs): its key points
    defect_sets: dict[int, dict] = {}  # per plan: its defect sets by name

    def inputs(c: Case):
        """``(geometry offsets, z_r)`` of a case (`method_inputs`)."""
        run = run_of(c)
        sets = defect_sets.get(id(run.plan))
        if sets is None:
            sets = defect_sets[id(run.plan)] = {ds.name: ds for ds in run.plan.defect_sets}
        p = run.profiles[c.realisation] if c.needs_offsets else None
        design = run.plan.realisation_design(c.realisation)
        kx = keypoint_x_m.get(id(design))
        if kx is None:
            kx = keypoint_x_m[id(design)] = design.keypoints()["x_m"]
        return method_inputs(c.method, p.keypoints if p else None, p.rigid(run.plan.rigid_profile) if p else None,
                             sets[c.defect_set].height_faults, kx)

    for group in groups.values():
        chunks.extend(group[i: i + size] for i in range(0, len(group), size))
    for chunk in chunks:
        first = run_of(chunk[0])
        context = first.context
        design = first.plan.realisation_design(chunk[0].realisation)
        if design is not context.design:  # as-built droppers: the batch's realisation's (one per geometry id)
            if any(run_of(c).plan.as_built_positions(c.realisation) != design.dropper_positions_m for c in chunk):
                raise RuntimeError("a batch mixes realisations with different as-built droppers")
            context = dataclasses.replace(context, design=design)
        per_case = [inputs(c) for c in chunk]
        geo = per_case[0][0]  # one geometry per batch (its id includes the built-in defects)
        installed = DefectSet(chunk[0].defect_set, defect_sets[id(first.plan)][chunk[0].defect_set].installation)
        tasks = []
        for c, (_, z_r) in zip(chunk, per_case):
            plan = run_of(c).plan
            spec = CaseSpec(c.case_id, None, plan.pantograph_at(c.speed_kmh), c.speed_kmh, context.start_x_m,
                            context.end_x_m, z_r, plan.settings, pantograph_offsets_m=c.positions_m)
            tasks.append(CaseTask(spec, c.method, plan.passage_steps(c.speed_kmh, c.positions_m)))
        batches.append(Batch(context, chunk[0].geometry_id, geo, tuple(tasks), installed,
                             key=batch_key(context, (c.case_id for c in chunk))))
    return batches
