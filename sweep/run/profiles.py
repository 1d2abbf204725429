"""The irregularity a realisation gives its cases: key points for TCUD, a profile for rigid.

The pipeline runs once per realisation, in the parent (a stochastic model is fitted once),
and the workers get two compact profiles per realisation:

- ``keypoints``: the filtered irregularity at every dropper and steady arm (the TCUD
  targets' offsets), joined by straight lines;
- ``filtered``: the whole filtered irregularity on the pipeline's uniform grid over the
  section (start and step, no x array), what the previous method puts in the contact law
  by default (docs/model.md#rigid-method).

``irregularity.rigid_profile`` chooses which one a rigid case's ``z_r`` is.

With ``irregularity.dropper_position_std_m`` > 0 the key points are realisation k's
as-built ones (`RunPlan.realisation_design`): the irregularity is drawn and filtered as
without the key and sampled at the moved droppers; ``filtered`` does not change.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sweep.dynamics.methods import ZERO_PROFILE, LinearProfile, Profile, UniformProfile, keypoint_profile
from sweep.irregularity.keypoints import keypoint_frame
from sweep.irregularity.pipeline import IrregularityResult, StochasticIrregularity, analyse_record
from sweep.study.plan import RunPlan

RIGID_PROFILES = ("filtered", "keypoints")


@dataclass(frozen=True)
class RealisationProfiles:
    keypoints: LinearProfile
    filtered: UniformProfile

    def rigid(self, kind: str) -> Profile:
        if kind not in RIGID_PROFILES:
            raise ValueError(f"rigid_profile {kind!r}: expected one of {RIGID_PROFILES}")
        return self.filtered if kind == "filtered" else self.keypoints


def result_profiles(result: IrregularityResult, grid_step_m: float) -> RealisationProfiles:
    """Both profiles of one processed irregularity (its section grid is uniform)."""
    x = np.asarray(result.x_m, dtype=float)
    if x.size > 1 and not np.allclose(np.diff(x), grid_step_m, rtol=0.0, atol=1e-9):
        raise ValueError("the irregularity's section grid is not uniform")
    return RealisationProfiles(keypoint_profile(result.keypoints),
                               UniformProfile(float(x[0]), float(grid_step_m), np.asarray(result.filtered_m, float)))


def realisation_profiles(plan: RunPlan, realisations: set[int]) -> dict[int, RealisationProfiles]:
    """The profiles of the given realisations (record / none: realisation 0 only)."""
    scn = plan.scenario
    irr = scn.irregularity
    if not realisations:
        return {}
    if irr.source == "none":
        zero = keypoint_profile(keypoint_frame(plan.realisation_design(0), 0.0))
        return {0: RealisationProfiles(zero, UniformProfile(0.0, 1.0, ZERO_PROFILE.z_m))}
    if irr.source == "stochastic":
        model = StochasticIrregularity.from_config(scn.catenary, irr, scn.base_dir)
        return {k: result_profiles(model.realisation(k, plan.realisation_design(k)), irr.grid_step_m)
                for k in sorted(realisations)}
    return {0: result_profiles(analyse_record(scn.catenary, irr, irr.record_path(scn.base_dir),
                                              plan.realisation_design(0)), irr.grid_step_m)}
