"""A run's cases over the points of its parameter study (`sweep.study.points`).

`StudyRun.of(scenario, study)` expands every point's cases (`sweep.run.cases.expand_cases`
with the point's plan): ``entries`` has a case per point, so a case that several points
share (its id is the same: the study's key does not change it) appears once per point;
``cases`` has each id once (its first point's), which is what is computed and stored.
`StudyRun.point_runs` gives the batches what they need of each point (`PointRun`).
"""

from __future__ import annotations

from dataclasses import dataclass

from sweep.pantograph.tuning import target_mean_force_N
from sweep.run.cases import Case, PointRun, expand_cases, run_context, share_key
from sweep.study.plan import RunPlan, scenario_fingerprint
from sweep.run.profiles import realisation_profiles
from sweep.study.points import Study


@dataclass
class StudyRun:
    """A run's cases over the points of its study (`sweep.study.points`): ``entries`` a case
    per point (a case several points share appears once per point, with the same id),
    ``cases`` each case id once (its first point's), which is what is computed and stored."""

    study: Study
    plan: RunPlan  # the first point's: what all points share (backend, output, batch size)
    fingerprint: str
    entries: list[Case]
    cases: list[Case]
    by_id: dict[str, Case]
    warnings: list[str]

    @classmethod
    def of(cls, scn, study: Study) -> StudyRun:
        entries = [c for p in study.points for c in expand_cases(p.plan, p.realisations, p.index)]
        by_id: dict[str, Case] = {}
        for c in entries:
            by_id.setdefault(c.case_id, c)
        plan = study.points[0].plan
        fingerprint = scenario_fingerprint(scn, plan.input_files_sha256) if study.is_study else plan.fingerprint
        return cls(study, plan, fingerprint, entries, list(by_id.values()), by_id,
                   _point_warnings(study) + list(study.warnings))

    def target_mean_N(self, case: Case) -> float:
        return target_mean_force_N(case.speed_kmh, self.study.points[case.point].plan.mean_force_target)

    def point_runs(self, todo: list[Case], arch: str) -> dict[int, PointRun]:
        """The `PointRun` of every point with cases in ``todo``; points with the same
        irregularity and catenary share their profiles (fitted and filtered once)."""
        profiles: dict[tuple, dict] = {}
        needs: dict[int, set[int]] = {}
        for c in todo:
            needs.setdefault(c.point, set())
            if c.needs_offsets:
                needs[c.point].add(c.realisation)
        out = {}
        for i, realisations in needs.items():
            plan = self.study.points[i].plan
            raw = plan.scenario.raw
            key = (raw.irregularity.model_dump_json(), raw.catenary.model_dump_json())
            have = profiles.setdefault(key, {})
            missing = realisations - set(have)
            if missing:
                have.update(realisation_profiles(plan, missing))
            out[i] = PointRun(plan, run_context(plan, arch), have, share_key(plan) if self.study.is_study else "")
        return out


def _point_warnings(study: Study) -> list[str]:
    """Each distinct warning of the points once; the warnings of a study's points (a speed
    close to a lowered wave speed) with the number of points that have them."""
    first: dict[str, int] = {}
    for p in study.points:
        for w in p.plan.warnings:
            first[w] = first.get(w, 0) + 1
    if not study.is_study:
        return list(first)
    if len(first) > 3:
        n = sum(1 for p in study.points if p.plan.warnings)
        return [next(iter(first)) + f" (at {n} of the study's {len(study.points)} points; the first shown)"]
    return [w + (f" (at {n} of the study's {len(study.points)} points)" if n < len(study.points) else "")
            for w, n in first.items()]
