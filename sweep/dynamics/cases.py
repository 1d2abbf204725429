"""The three methods of a case (paper §4.3): which static state and which ``z_r``.

=========  ==========================================  ==================================
method     static state                                ``z_r`` in Eq. 14
=========  ==========================================  ==================================
ideal      TCUD of the nominal geometry                0
tcud       TCUD with the irregular key-point targets   0
rigid      TCUD of the nominal geometry                the filtered irregularity profile
=========  ==========================================  ==================================

For ``rigid`` (the "previous method") ``z_r(x)`` is, by default, the whole filtered
irregularity series at the contact point (a `UniformProfile` on the pipeline's grid, NOTES
§5), as the studies the paper cites apply measured irregularity. The variant
``rigid_profile = "keypoints"`` interpolates linearly between the key-point offsets, exactly
as `sweep.catenary.mesh.target_heights_m` builds the TCUD targets (a `LinearProfile`,
constant beyond the first and last key point): nearly the geometry TCUD builds in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from sweep.catenary.design import CatenaryDesign
from sweep.catenary.mesh import build_mesh
from sweep.statics.tcud import StaticState, solve_tcud

METHODS = ("ideal", "tcud", "rigid")


@dataclass(frozen=True)
class LinearProfile:
    """``z(x)`` interpolated linearly in (x_m, z_m), constant beyond the ends."""

    x_m: np.ndarray
    z_m: np.ndarray

    def __call__(self, x_m):
        return np.interp(x_m, self.x_m, self.z_m)


@dataclass(frozen=True)
class UniformProfile:
    """``z(x)`` on the uniform grid ``x0_m + step_m * k`` (k = 0..n-1), interpolated
    linearly, constant beyond the ends: a long series carried compactly (no x array)."""

    x0_m: float
    step_m: float
    z_m: np.ndarray

    def __post_init__(self) -> None:
        if not self.step_m > 0 or np.size(self.z_m) < 1:
            raise ValueError("a uniform profile needs step_m > 0 and at least one value")

    @property
    def x_m(self) -> np.ndarray:
        return self.x0_m + self.step_m * np.arange(np.size(self.z_m))

    def __call__(self, x_m):
        z = np.asarray(self.z_m, dtype=float)
        if z.size == 1:
            return np.full(np.shape(x_m), z[0]) if np.ndim(x_m) else z[0]
        s = np.clip((np.asarray(x_m, dtype=float) - self.x0_m) / self.step_m, 0.0, z.size - 1)
        i = np.minimum(np.floor(s).astype(np.int64), z.size - 2)
        w = s - i
        return z[i] * (1.0 - w) + z[i + 1] * w


# What a rigid case's z_r is: the key points joined, or the filtered series.
Profile = LinearProfile | UniformProfile


@dataclass(frozen=True)
class CaseInput:
    """What `sweep.dynamics.reference.simulate` needs from a method."""

    method: str
    state: StaticState
    z_r: Profile | None


def prepare_case(design: CatenaryDesign, offsets: pd.DataFrame | None, method: str,
                 contact_element_m: float = 0.25, messenger_element_m: float | None = None,
                 ideal_state: StaticState | None = None) -> CaseInput:
    """Static state and ``z_r`` of ``method`` for the key-point ``offsets``
    (columns kind, x_m, offset_m; None = no irregularity).

    ``ideal_state`` may pass an already solved nominal TCUD state (shared by ideal and
    rigid); it must come from the same design and mesh sizes.
    """
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}: one of {METHODS}")
    has = offsets is not None and len(offsets) > 0
    ox = offsets["x_m"].to_numpy(float) if has else np.zeros(0)
    oz = offsets["offset_m"].to_numpy(float) if has else np.zeros(0)
    if method == "tcud":
        mesh = build_mesh(design, contact_element_m, messenger_element_m, ox if has else None, oz if has else None)
        return CaseInput(method, solve_tcud(mesh), None)
    if ideal_state is None:
        ideal_state = solve_tcud(build_mesh(design, contact_element_m, messenger_element_m))
    if method == "ideal":
        return CaseInput(method, ideal_state, None)
    order = np.argsort(ox, kind="stable")
    z_r = LinearProfile(ox[order], oz[order]) if has else LinearProfile(np.zeros(1), np.zeros(1))
    return CaseInput(method, ideal_state, z_r)
