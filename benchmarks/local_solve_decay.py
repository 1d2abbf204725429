"""How local the step's small solves are: S^-1 e_i of a contact-wire node, and the same
solved on a sub-domain around the node (the DOFs outside held at 0), on the throughput case.

    .venv/bin/python benchmarks/local_solve_decay.py [--at 300,512.3,700] [--json]

Case: benchmarks/throughput.py's 1 km catenary (0.25 m, Delta t = 1 ms, S = K + a0 M + a1 C).
For each chainage: the largest |S^-1 e_i| beyond a distance from the node, relative to its
largest entry; and the sub-domain solve's largest error against the full solve, relative to
the same, for half-widths W (the sub-domain: every free DOF whose node lies within W of the
node), with the sub-domain's share of the DOFs; and the local solve the kernels run
(`LinearCatenary.local_solve`: the sweeps of the line-ordered factors on the rows within W),
with its share of the rows. This is the evidence for the local solves of the contact-wire
columns and the slack droppers' S^-1 g_d (`sweep.dynamics.linear_model.local_windows`
checks each system's half-width when it is built); it runs numpy, SuperLU and LAPACK only.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import scipy.sparse.linalg as spla

from throughput import paper_1km
from sweep.dynamics import DynamicsSettings, prepare_case
from sweep.dynamics.linear_model import build_linear_catenary, row_chainage_m

DISTANCES_M = (5, 10, 20, 30, 50, 80)
HALF_WIDTHS_M = (20, 30, 50, 80)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--at", default="300,512.3,700", help="chainages (m) of the contact-wire nodes")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    state = prepare_case(paper_1km(), None, "ideal", 0.25)[0]
    cat = build_linear_catenary(state, DynamicsSettings())
    S = cat.K + cat.coefficients.a0 * _diag(cat.mass_kg) + cat.coefficients.a1 * (
        cat.alpha_1_s * _diag(cat.mass_kg) + cat.beta_s * cat.K_damp)
    free = np.flatnonzero(cat.dof_of >= 0)
    x_row = row_chainage_m(cat)
    x_of = np.empty(cat.n)
    x_of[cat.dof_of[free]] = state.X_m[free // 3, 0]
    rows = []
    for xi in (float(a) for a in args.at.split(",")):
        d = int(cat.cw_dof[int(np.argmin(np.abs(cat.cw_x_m - xi)))])
        e = np.zeros(cat.n)
        e[d] = 1.0
        z = cat.solve(e)
        scale = np.abs(z).max()
        dist = np.abs(x_of - x_of[d])
        tail = {r: float(np.abs(z[dist > r]).max() / scale) for r in DISTANCES_M}
        sub = {}
        for w in HALF_WIDTHS_M:
            inside = np.flatnonzero(dist <= w)
            zs = np.zeros(cat.n)
            Ss = S.tocsr()[inside][:, inside].tocsc()
            zs[inside] = spla.splu(Ss).solve(e[inside])
            sub[w] = {"error_rel": float(np.abs(zs - z).max() / scale), "dof_share": len(inside) / cat.n}
        band = {}  # what the kernels solve: the DOFs (in line order) of the window
        p = d  # the DOFs are numbered along the line
        for w in HALF_WIDTHS_M + (60,):
            lo = int(np.searchsorted(x_row, x_row[p] - w, "left"))
            hi = int(np.searchsorted(x_row, x_row[p] + w, "right"))
            zl = cat.local_solve(e, (lo, p, hi))
            band[w] = {"error_rel": float(np.abs(zl - z).max() / scale), "row_share": (hi - lo) / cat.n}
        rows.append({"x_m": float(x_of[d]), "tail_rel": tail, "subdomain": sub, "factor_window": band})
        print(f"node at {x_of[d]:.2f} m: |S^-1 e| beyond " + ", ".join(f"{r} m {t:.1e}" for r, t in tail.items()))
        print("   sub-domain solve, half-width: " + ", ".join(
            f"{w} m error {s['error_rel']:.1e} ({100 * s['dof_share']:.0f} % of the DOFs)" for w, s in sub.items()))
        print("   local solve on the factor rows (the kernels'), half-width: " + ", ".join(
            f"{w} m error {s['error_rel']:.1e} ({100 * s['row_share']:.0f} % of the rows)" for w, s in band.items()))
    e = np.zeros(cat.n)
    e[int(cat.cw_dof[10])] = 1.0
    resid = float(np.abs(S @ cat.solve(e) - e).max())  # S as assembled here is the factor's
    print(f"S assembled here against the factor's: residual {resid:.1e}")
    if args.json:
        print(json.dumps({"dofs": cat.n, "nodes": rows, "S_residual": resid}))


def _diag(v):
    import scipy.sparse as sp
    return sp.diags(v)


if __name__ == "__main__":
    main()
