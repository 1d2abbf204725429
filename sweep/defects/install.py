"""Installation defects applied to a shape-found catenary (`sweep.defects.model`).

TCUD has found the unstretched lengths of the intact design; `install` changes the
structure (a dropper removed or its length changed, a point mass added, a worn stretch of
contact wire) and solves the forward static problem from the TCUD coordinates
(`sweep.statics.forward.solve_static`: anchors fixed, droppers tension-only). The result
is the state the train meets; every dynamics backend takes it as it takes any static
state, so the defect reaches the reference solver, the linearised model and the kernels
through the same mesh and lengths. The anchors hold the wires' ends in the forward solve,
so a defect changes the wire tension a little (a balance weight would keep it).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd

from sweep.catenary.mesh import CONTACT
from sweep.defects.model import DefectSet, dropper_index
from sweep.statics.forward import solve_static
from sweep.statics.tcud import StaticState


def install(state: StaticState, defects: DefectSet, max_iterations: int = 50,
            tolerance_N: float = 1e-7) -> StaticState:
    """``state`` (TCUD of the design) with the installation defects of ``defects`` built in;
    ``state`` itself when the set has none that changes anything. Raises ConvergenceError
    when the defective catenary has no static equilibrium the solve finds."""
    items = defects.installation
    if not items:
        return state
    mesh, design = state.mesh, state.mesh.design
    g = design.gravity_m_s2
    l0_d = state.l0_dropper_m.copy()
    released = state.dropper_released.copy()
    pm, load = mesh.point_mass_kg.copy(), mesh.point_load_N.copy()
    rho, weight, EA = mesh.cable_mass_kg_m.copy(), mesh.cable_weight_N_m.copy(), mesh.cable_EA_N.copy()
    cw, cw_x = state.contact_wire_nodes()
    for d in items:
        if d.kind in ("dropper_broken", "dropper_length_error_m"):
            i = dropper_index(design, d.span, d.dropper)
            if d.kind == "dropper_broken":
                released[i] = True
            else:
                l0_d[i] += d.delta_m
        elif d.kind == "point_mass":  # shared by the element's two nodes as the contact law shares a load
            e = int(np.clip(np.searchsorted(cw_x, d.x_m, side="right") - 1, 0, len(cw) - 2))
            Nj = (d.x_m - cw_x[e]) / (cw_x[e + 1] - cw_x[e])
            for node, share in ((cw[e], 1.0 - Nj), (cw[e + 1], Nj)):
                pm[node] += share * d.mass_kg
                load[node, 2] -= share * d.mass_kg * g
        elif d.kind == "wire_wear":
            mid = 0.5 * (state.X_m[mesh.cable_nodes[:, 0], 0] + state.X_m[mesh.cable_nodes[:, 1], 0])
            worn = (mesh.cable_wire == CONTACT) & (np.abs(mid - d.x_m) <= 0.5 * d.length_m)
            keep = 1.0 - d.wear_fraction
            rho[worn] *= keep
            weight[worn] *= keep
            EA[worn] *= keep
        else:  # pragma: no cover - model.DefectSet.installation holds installation kinds only
            raise AssertionError(d.kind)
    defective = replace(mesh, point_mass_kg=pm, point_load_N=load, cable_mass_kg_m=rho, cable_weight_N_m=weight,
                        cable_EA_N=EA)
    return solve_static(defective, state.l0_cable_m, l0_d, X_start_m=state.X_m, dropper_released=released,
                        max_iterations=max_iterations, tolerance_N=tolerance_N)


def height_change(intact: StaticState, defective: StaticState) -> pd.DataFrame:
    """Contact-wire height change along the section (``x_m``, ``dz_m``; up positive)."""
    cw, x = intact.contact_wire_nodes()
    return pd.DataFrame({"x_m": x, "dz_m": defective.X_m[cw, 2] - intact.X_m[cw, 2]})
