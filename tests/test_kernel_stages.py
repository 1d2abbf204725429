"""The kernel against its numpy twin stage by stage: the kernel runs one step per launch,
and every stage of the twin (`sweep.dynamics.twin`: `rhs`, `pantograph_rhs`,
`columns`, `remainder`, `contact`, `slack`, `geometric`, `update`, `step`) is evaluated at the
kernel's own state before the step and compared with what the kernel's stage of the same
name left in its rows (`kernels.layout.PackedBatch.row`). A stage that goes wrong shows
here by name, not only as a drift of the contact force."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import spec

from kernels import newmark_batch, runtime
from kernels.layout import A, G_D, H, PS_W, PS_WB, PS_WD, PS_WDD, RN, RN2, U, UB, UP, ZA, ZB, V, pack
from sweep.dynamics import twin as tw
from sweep.dynamics.prepare import prepare_all
from sweep.dynamics.twin import Head, TwinState
from sweep.pantograph import dsa380_like

# Observed on these cases (2026-12-15, this machine); each bound about 10x that, relative to
# the largest entry where it says rel.
RHS_REL_BOUND = 1e-14  # h, predictor: observed 0 (the same operations in the same order); wb 2.2e-16
COLUMNS_REL_BOUND = 1e-14  # S^-1 e: observed 4.1e-16 (SuperLU against the kernel's triangular solves)
CONTACT_BOUND_N = 1e-12  # the force at the kernel's ub: observed 5.7e-14 N
REMAINDER_REL_BOUND = 1e-9  # observed 1.3e-10 (other summation order; the terms cancel to second order)
UPDATE_REL_BOUND = 1e-14  # v, a, w from the kernel's u: observed 0
STEP_BOUND_M = 1e-14  # a whole twin step from the kernel's state: observed 1.7e-16 m
STEP_FORCE_BOUND_N = 1e-9  # observed 4.4e-11 N


def _rel(a, b) -> float:
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


@pytest.fixture(scope="module")
def stepped(states):
    """Two lanes of one group (the ideal state's factor: at 300 km/h with the Faiveley CX,
    at 340 with the DSA pantograph and the rigid method's reference heights), the kernel
    launched one step at a time; per case and step the state before and the rows after."""
    _, ideal, _, z_r = states
    prepared = prepare_all([spec(ideal, 300.0, "ideal"), spec(ideal, 340.0, "rigid", pantograph=dsa380_like(),
                                                              z_r=z_r)])
    arrays = pack(prepared, lanes=2)
    runtime.init("cpu")
    run, packs = newmark_batch.kernel(arrays.lanes), newmark_batch.kernel_packs(arrays)
    n_max = max(pc.n_steps for pc in prepared)
    records = {c: [] for c in range(len(prepared))}

    def state(c, pc):
        lane = arrays.lane[c]
        m = len(pc.Mp)
        ps = arrays.pstate[lane]
        return TwinState(arrays.row(U, c).copy(), arrays.row(V, c).copy(), arrays.row(A, c).copy(),
                         [[ps[PS_W:PS_W + m].copy(), ps[PS_WD:PS_WD + m].copy(), ps[PS_WDD:PS_WDD + m].copy()]],
                         arrays.per_lane("sigma", c, G_D, len(pc.sigma0)).copy())

    for k in range(1, n_max + 1):
        before = {c: state(c, pc) for c, pc in enumerate(prepared) if k <= pc.n_steps}
        run(k, k, *packs)
        for c, st in before.items():
            pc = prepared[c]
            rows = {r: arrays.row(r, c).copy() for r in (H, UP, ZA, ZB, RN, RN2, UB, U, V, A)}
            rows["wb"] = arrays.pstate[arrays.lane[c], PS_WB:PS_WB + len(pc.Mp)].copy()
            rows["after"] = state(c, pc)
            rows["fc"] = arrays.history("out_f", 0, c, pc.n_steps + 1)[k]
            rows["solves"] = int(arrays.history("out_i", 0, c, pc.n_steps + 1)[k])
            records[c].append((k, st, rows))
    return prepared, records


def test_stages_match_the_twin(stepped):
    prepared, records = stepped
    worst: dict[str, float] = {}

    def check(name, value, bound):
        worst[name] = max(worst.get(name, 0.0), value)
        assert value <= bound, (name, value, bound)

    slack_steps = 0
    for c, pc in enumerate(prepared):
        cat = pc.cat
        for k, st, rows in records[c]:
            hd = Head.at(pc, k)
            h, pred = tw.rhs(pc, st.u, st.v, st.a)
            check("rhs", max(_rel(rows[H], h), _rel(rows[UP], pred)), RHS_REL_BOUND)
            wb = tw.pantograph_rhs(pc, st.w, st.wd, st.wdd)
            check("pantograph_rhs", _rel(rows["wb"], wb), RHS_REL_BOUND)
            cols = tw.columns(pc, TwinState.start(pc), hd)
            za, zb, _ = cols
            check("columns", max(_rel(rows[ZA], za), _rel(rows[ZB], zb)), COLUMNS_REL_BOUND)
            fc = tw.contact_heads(pc, k, [hd], [rows["wb"]], tw.compliance(pc, [hd], [cols]), rows[UB])[0]
            check("contact", abs(fc - rows["fc"]), CONTACT_BOUND_N)
            u = rows[U]
            # slack: the kernel's dropper forces meet the twin's convergence criterion at its u
            T = tw._dropper_tension(cat, u)
            sigma = rows["after"].sigma
            assert np.max(np.abs(np.minimum(T, 0.0) - sigma), initial=0.0) <= pc.settings.linearised.slack_tolerance_N
            slack_steps += bool(np.any(sigma < 0.0))
            # remainder at the step's u (where the kernel's check evaluated it), and at the
            # predictor when one solve sufficed (then the remainder solved with is that one)
            check("remainder", _rel(rows[RN2], tw.remainder(pc, u, k)), REMAINDER_REL_BOUND)
            if rows["solves"] == 1:
                check("remainder", _rel(rows[RN], tw.remainder(pc, pred, k)), REMAINDER_REL_BOUND)
            if cat.jacobi_estimate:  # the kernel stopped: the twin's check agrees it had converged
                assert tw.geometric(pc, rows["solves"], rows[RN], rows[RN2], u, None)
            # update from the kernel's u and force
            upd = TwinState(st.u, st.v, st.a, [[st.w, st.wd, st.wdd]], st.sigma)
            tw.update(pc, upd, k, rows[UB] + rows["fc"] * (hd.Ni * rows[ZA] + hd.Nj * rows[ZB]),
                      [rows["wb"] - rows["fc"] * pc.Sp_inv[:, 0]], np.array([rows["fc"]]))
            a = rows["after"]
            check("update", max(_rel(a.v, upd.v), _rel(a.a, upd.a), _rel(a.w, upd.w), _rel(a.wd, upd.wd)),
                  UPDATE_REL_BOUND)
            # the whole step of the twin from the kernel's state before it
            whole = TwinState(st.u, st.v, st.a, [[st.w, st.wd, st.wdd]], st.sigma)
            (fc_twin,), _ = tw.step(pc, whole, k)
            check("step", float(np.max(np.abs(whole.u - u))), STEP_BOUND_M)
            check("step force", abs(fc_twin - rows["fc"]), STEP_FORCE_BOUND_N)
    assert slack_steps > 0  # the slack stage had slack droppers to iterate
    print("worst per stage:", {k: f"{v:.2g}" for k, v in worst.items()})
