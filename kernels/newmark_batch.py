"""Batched Newmark integration of linearised pantograph-catenary cases (Taichi, f64), in
lane groups.

A launch runs every lane group of a batch (`kernels.layout`): the outermost loop is over
groups (one thread each, in parallel on the CPU cores or the GPU), and a thread advances
its ``B`` lanes (cases that share a sparsity pattern) in lockstep through a chunk of the
time loop. Every per-lane operation is a loop over the lanes unrolled at compile time
(``ti.static(range(B))``) on case-innermost arrays, which LLVM turns into SIMD on the CPU;
a triangular solve walks the shared pattern once for all lanes. `run_packed` launches the
chunks one after another (about 1 s each, so that a signal is handled promptly); the state
lives in the arrays between launches, so the result is bitwise that of one launch.

The algorithm is, step for step and operation for operation, the one of the numpy twin
`sweep.dynamics.twin.run_prepared_numpy` (its module docstring writes it out). The
step is staged in named functions, each the twin's function of the same name:
`columns` (S^-1 e of the contact-wire nodes under the head and the contact compliance),
`rhs` (Newmark right-hand side and predictor), `pantograph_rhs`, `remainder` (the cables'
second-order force), `solve`, `contact`, `slack` (the slack-dropper iteration), `geometric`
(the remainder's convergence check) and `update` (Newmark update, divergence checks,
outputs); tests/test_kernel_stages.py compares them stage by stage.

Several pantographs: a batch's cases all carry ``NH`` heads (`PackedBatch.heads`, a
template argument like the lane width, so one head compiles to the one-head code). Each
head has its own S^-1 e rows, pantograph state, reference height and outputs; the contact
forces of a lane's heads are solved together at every iteration (`contact_heads`, k x k
by active sets), and u = ub + sum_h f_h S^-1 N_h wherever u is needed.

Per-lane control flow: the lanes of a group differ in speed (element under the head, step
count), slack droppers, iteration counts and failure. The iteration counters of a step are
shared (every lane starts a step's iterations together); per-lane masks say which lanes
take part in an operation, and a lane outside the mask keeps its state: its loops run, in
its own order, exactly the operations it would run alone. A lane that fails stops alone
with a code and the step (`kernels.contract.FAILURE_TEXT`); the others go on.

Updates of arrays are written ``a[i] = a[i] + x``, never ``a[i] += x``: Taichi compiles an
augmented assignment to a global array as an atomic add (a compare-and-swap loop for f64
on the CPU), and every group's thread owns its entries anyway.
"""

import functools
import inspect
import time

import numpy as np
import taichi as ti

from kernels import runtime
from kernels.suspend import Monitor, StopBetweenChunks, Suspended, restore, snapshot
from kernels.layout import (A, C_GEOM, C_JAC, C_MAX_SLACK, C_MAX_SOLVES, C_STEPS, F_A0, F_A1, F_A2, F_A3, F_A4,
                            F_A5, F_ALPHA_1_S, F_BETA_S, F_DT_S, F_GAMMA, F_GEOM_TOL_M, F_KS_N_M, F_MAX_U_M, F_SLACK_TOL_N,
                            F_STATIC_FORCE_N, F_ZP0_M, F_ZP0_TRAILING, G_C, G_D, G_DOF, G_K, G_L, G_PAT, G_SA,
                            G_STEP, G_STEPS, PS_BLOCK, ZA_ROWS,
                            G_U, H, LS_CODE, LS_STEP, LS_ZA, NP, NSLOT, P_C, P_CW, P_D,
                            P_DOF, P_K, P_L, P_N, P_ND, P_NSA, P_PTR, P_SA, P_U, PS_W, PS_WB, PS_WD, PS_WDD, R, RN,
                            RN2, SLOT0, UB, UC, UL, UP, ZA, PackedBatch, T, U, V, Y,
                            choose_lanes, pack)
from kernels.contract import CONTACT_NOT_SETTLED, NON_FINITE, NOT_CONVERGED, NOT_CONVERGED_GEOMETRIC, OK, TOO_LARGE

i32_1 = ti.types.ndarray(dtype=ti.i32, ndim=1)
i32_2 = ti.types.ndarray(dtype=ti.i32, ndim=2)
f64_1 = ti.types.ndarray(dtype=ti.f64, ndim=1)
f64_2 = ti.types.ndarray(dtype=ti.f64, ndim=2)


@ti.dataclass
class Offsets:
    """A group's offsets: its pattern's (``n``, DOF-level, row pointers, L, U, K, droppers,
    contact wire, steady arms, cables) and its lane values' (``v*``: L, U, K, droppers,
    cables; ``wo``: the DOF-level offset, of mass/U_diag/S_diag and within a row of work;
    steps, steady arms)."""

    n: ti.i32
    do: ti.i32
    po: ti.i32
    lo: ti.i32
    uo: ti.i32
    ko: ti.i32
    dd: ti.i32
    nd: ti.i32
    cwo: ti.i32
    sao: ti.i32
    nsa: ti.i32
    co: ti.i32
    vl: ti.i32
    vu: ti.i32
    vk: ti.i32
    vd: ti.i32
    vc: ti.i32
    wo: ti.i32
    so: ti.i32
    gsa: ti.i32
    ws: ti.i32  # stride of the rows of `work`


# Every stage below takes the lane width B as a compile-time (template) argument, so that
# the lane loops unroll; `_run` is compiled once per width. Stages that give the same
# result run twice (they only read the state and overwrite their output rows): `kernel`'s
# ``twice`` runs one of them twice, so that the difference of wall times is that stage's
# cost (benchmarks/step_profile.py).
REPEATABLE_STAGES = ("rhs", "remainder", "solve")


@ti.func
def _lanes(B: ti.template(), v: ti.i32):
    """A lane vector of ``v``."""
    return ti.Vector([v for _ in ti.static(range(B))])


@ti.func
def _any(B: ti.template(), m: ti.template()) -> ti.i32:
    r = 0
    for b in ti.static(range(B)):
        if m[b] != 0:
            r = 1
    return r

@ti.func
def _row_minus(B: ti.template(), work: ti.template(), o: ti.template(), i: ti.i32, ptr: ti.template(),
               idx: ti.template(), io: ti.i32, val: ti.template(), vo: ti.i32):
    """Row i of a triangular sweep on the scratch row T, for all lanes:
    ``t_i - sum_p val_p t_idx_p`` over the row's stored entries (the pattern once)."""
    s = ti.Vector([work[T * o.ws + (o.wo + i) * B + b] for b in ti.static(range(B))])
    for p in range(ptr[o.po + i], ptr[o.po + i + 1]):
        j = idx[io + p]
        for b in ti.static(range(B)):
            s[b] -= val[(vo + p) * B + b] * work[T * o.ws + (o.wo + j) * B + b]
    return s


@ti.func
def solve(B: ti.template(), work: ti.template(), src: ti.i32, dst: ti.template(), mask: ti.template(),
          o: ti.template(), perm: ti.template(), L_ptr: ti.template(), L_idx: ti.template(), L_val: ti.template(),
          U_ptr: ti.template(), U_idx: ti.template(), U_val: ti.template(), U_diag: ti.template()):
    """work[dst[b]] = S_b^-1 work[src] for the lanes b in ``mask`` (S = P^T L U P, see
    LinearCatenary.factor_arrays): forward sweep with L, backward with U, in row T."""
    wo, n = o.wo, o.n
    for i in range(n):
        pi = perm[o.do + i]
        for b in range(B):
            work[T * o.ws + (wo + pi) * B + b] = work[src * o.ws + (wo + i) * B + b]
    for i in range(n):
        s = _row_minus(B, work, o, i, L_ptr, L_idx, o.lo, L_val, o.vl)
        for b in ti.static(range(B)):
            work[T * o.ws + (wo + i) * B + b] = s[b]
    for ii in range(n):
        i = n - 1 - ii
        s = _row_minus(B, work, o, i, U_ptr, U_idx, o.uo, U_val, o.vu)
        for b in ti.static(range(B)):
            work[T * o.ws + (wo + i) * B + b] = s[b] / U_diag[(o.wo + i) * B + b]
    for i in range(n):
        pi = perm[o.do + i]
        for b in range(B):
            if mask[b] != 0:
                work[dst[b] * o.ws + (wo + i) * B + b] = work[T * o.ws + (wo + pi) * B + b]


@ti.func
def _at(B: ti.template(), work: ti.template(), row: ti.i32, o: ti.template(), dof: ti.i32, b: ti.i32) -> ti.f64:
    v = 0.0
    if dof >= 0:
        v = work[row * o.ws + (o.wo + dof) * B + b]
    return v

@ti.func
def _za_row(h: ti.i32) -> ti.i32:
    """Row of head h's S^-1 e_i (the next row holds its S^-1 e_j): `kernels.layout.ZA_ROWS`."""
    r = ZA
    if h > 0:
        r = SLOT0 + 2 * (h - 1)
    return r


@ti.func
def _za_col(h: ti.i32) -> ti.i32:
    """lstate column of the DOF cached in head h's first row: `kernels.layout.LS_ZA_COLS`."""
    r = LS_ZA
    if h > 0:
        r = LS_STEP + 1 + 2 * (h - 1)
    return r


@ti.func
def columns(B: ti.template(), NH: ti.template(), work: ti.template(), act: ti.template(), di: ti.template(),
            dj: ti.template(), Ni: ti.template(), Nj: ti.template(), cc: ti.template(), c0: ti.i32, o: ti.template(),
            lstate: ti.template(), pant: ti.template(), perm: ti.template(), L_ptr: ti.template(),
            L_idx: ti.template(), L_val: ti.template(), U_ptr: ti.template(), U_idx: ti.template(),
            U_val: ti.template(), U_diag: ti.template()):
    """S^-1 e_i of the two contact-wire nodes under each head h in its rows (`_za_row`;
    cached: a solve per node reached; a node that moves from the second to the first place
    is copied) and the heads' contact compliance matrix
    cc[h NH + g] = yp_0 [h = g] + N_h^T S^-1 N_g (one head: yp_0 + N^T S^-1 N)."""
    for h in range(NH):  # run-time loops: one copy of the solve in the code
        ra, la = _za_row(h), _za_col(h)
        need_a = ti.Vector.zero(ti.i32, B)
        for b in range(B):
            if act[b] != 0:
                za, zb = lstate[c0 + b, la], lstate[c0 + b, la + 1]
                if za != di[h, b]:
                    if zb == di[h, b]:
                        for i in range(o.n):
                            work[ra * o.ws + (o.wo + i) * B + b] = work[(ra + 1) * o.ws + (o.wo + i) * B + b]
                        lstate[c0 + b, la + 1] = -2
                    else:
                        need_a[b] = 1
                    lstate[c0 + b, la] = di[h, b]
        for step in range(2):
            need = ti.Vector.zero(ti.i32, B)
            for b in range(B):
                if step == 0:
                    need[b] = need_a[b]
                elif act[b] != 0 and lstate[c0 + b, la + 1] != dj[h, b]:
                    need[b] = 1
                    lstate[c0 + b, la + 1] = dj[h, b]
            if _any(B, need) != 0:
                for i in range(o.n):
                    for b in ti.static(range(B)):
                        work[(R) * o.ws + (o.wo + i) * B + b] = 0.0
                dst = _lanes(B, ra + step)
                for b in range(B):
                    dof = di[h, b]
                    if step == 1:
                        dof = dj[h, b]
                    if need[b] != 0 and dof >= 0:
                        work[(R) * o.ws + (o.wo + dof) * B + b] = 1.0
                solve(B, work, R, dst, need, o, perm, L_ptr, L_idx, L_val, U_ptr, U_idx, U_val, U_diag)
    for b in range(B):
        yp0 = pant[c0 + b, NP + NP * NP]
        for h in ti.static(range(NH)):
            for g in ti.static(range(NH)):
                ra = ti.static(ZA_ROWS[g])
                na = Ni[h, b] * _at(B, work, ra, o, di[h, b], b) + Nj[h, b] * _at(B, work, ra, o, dj[h, b], b)
                nb = Ni[h, b] * _at(B, work, ra + 1, o, di[h, b], b) + Nj[h, b] * _at(B, work, ra + 1, o, dj[h, b], b)
                if ti.static(h == g):
                    cc[h * NH + g, b] = yp0 + Ni[g, b] * na + Nj[g, b] * nb
                else:
                    cc[h * NH + g, b] = Ni[g, b] * na + Nj[g, b] * nb

@ti.func
def rhs(B: ti.template(), work: ti.template(), cf: ti.template(), o: ti.template(), mass: ti.template(),
        K_ptr: ti.template(), K_idx: ti.template(), K_val: ti.template()):
    """Newmark right-hand side h = M (a0 u + a2 v + a3 a + alpha y) + beta Kd y with
    y = a1 u + a4 v + a5 a (row Y), and the predictor u + dt v + dt^2/2 a (row UP)."""
    wo = o.wo
    for i in range(o.n):
        for b in ti.static(range(B)):
            ui, vi, ai = work[(U) * o.ws + (wo + i) * B + b], work[(V) * o.ws + (wo + i) * B + b], work[(A) * o.ws + (wo + i) * B + b]
            work[(Y) * o.ws + (wo + i) * B + b] = cf[F_A1, b] * ui + cf[F_A4, b] * vi + cf[F_A5, b] * ai
            dt = cf[F_DT_S, b]
            work[(UP) * o.ws + (wo + i) * B + b] = ui + dt * vi + (0.5 * dt * dt) * ai
    for i in range(o.n):
        ky = ti.Vector.zero(ti.f64, B)
        for p in range(K_ptr[o.po + i], K_ptr[o.po + i + 1]):
            j = K_idx[o.ko + p]
            for b in ti.static(range(B)):
                ky[b] += K_val[(o.vk + p) * B + b] * work[(Y) * o.ws + (wo + j) * B + b]
        for b in ti.static(range(B)):
            x = (wo + i) * B + b
            work[(H) * o.ws + x] = mass[(o.wo + i) * B + b] * (cf[F_A0, b] * work[(U) * o.ws + x] + cf[F_A2, b] * work[(V) * o.ws + x]
                                                     + cf[F_A3, b] * work[(A) * o.ws + x] + cf[F_ALPHA_1_S, b] * work[(Y) * o.ws + x]) \
                + cf[F_BETA_S, b] * ky[b]

@ti.func
def pantograph_rhs(c: ti.i32, b: ti.i32, ps: ti.i32, cf: ti.template(), pant: ti.template(),
                   pstate: ti.template()) -> ti.f64:
    """wb = Sp^-1 [Mp (a0 w + a2 wd + a3 wdd) + Cp (a1 w + a4 wd + a5 wdd) + e0 f_s] of
    lane b's pantograph whose state starts at column ``ps`` of pstate (stored there);
    returns wb_0."""
    hp = ti.Vector.zero(ti.f64, NP)
    yv = ti.Vector.zero(ti.f64, NP)
    for i in ti.static(range(NP)):
        w, wd, wdd = pstate[c, ps + PS_W + i], pstate[c, ps + PS_WD + i], pstate[c, ps + PS_WDD + i]
        hp[i] = pant[c, i] * (cf[F_A0, b] * w + cf[F_A2, b] * wd + cf[F_A3, b] * wdd)
        yv[i] = cf[F_A1, b] * w + cf[F_A4, b] * wd + cf[F_A5, b] * wdd
    for i in ti.static(range(NP)):
        s = 0.0
        for j in ti.static(range(NP)):
            s += pant[c, NP + NP * i + j] * yv[j]
        hp[i] = hp[i] + s
    hp[0] = hp[0] + cf[F_STATIC_FORCE_N, b]
    for i in ti.static(range(NP)):
        s = 0.0
        for j in ti.static(range(NP)):
            s += pant[c, NP + NP * NP + NP * i + j] * hp[j]
        pstate[c, ps + PS_WB + i] = s
    return pstate[c, ps + PS_WB]

@ti.func
def remainder(B: ti.template(), work: ti.template(), out: ti.i32, src: ti.i32, mask: ti.template(),
              e_lo: ti.template(), e_hi: ti.template(), o: ti.template(), c_dof: ti.template(), c_d0: ti.template(),
              c_e0: ti.template(), c_par: ti.template()):
    """work[out] = the cables' second-order force
    (`sweep.dynamics.linear_model.cable_remainder`) at work[src] of the elements
    e_lo:e_hi of each lane in ``mask``; the lanes walk their own windows side by side
    (element e_lo + j of every lane at once)."""
    wo = o.wo
    for i in range(o.n):
        for b in ti.static(range(B)):
            if mask[b] != 0:
                work[(out) * o.ws + (wo + i) * B + b] = 0.0
    for b in range(B):
        if mask[b] != 0:
            for jj in range(e_lo[b], e_hi[b]):
                e = o.co + jj
                ev3 = (o.vc + jj) * 3
                dd = ti.Vector.zero(ti.f64, 3)
                d0 = ti.Vector.zero(ti.f64, 3)
                e0 = ti.Vector.zero(ti.f64, 3)
                for q in ti.static(range(3)):
                    ui, uj = 0.0, 0.0
                    gi, gj = c_dof[e, q], c_dof[e, 3 + q]
                    if gi >= 0:
                        ui = work[(src) * o.ws + (wo + gi) * B + b]
                    if gj >= 0:
                        uj = work[(src) * o.ws + (wo + gj) * B + b]
                    dd[q] = uj - ui
                    d0[q] = c_d0[(ev3 + q) * B + b]
                    e0[q] = c_e0[(ev3 + q) * B + b]
                k, l0, t0 = c_par[ev3 * B + b], c_par[(ev3 + 1) * B + b], c_par[(ev3 + 2) * B + b]
                d = d0 + dd
                L = ti.sqrt(d.dot(d))
                ed = e0.dot(dd)
                r = (k * (L - l0) / L) * d - t0 * d0 - k * ed * e0 - t0 * (dd - ed * e0)
                for q in ti.static(range(3)):
                    gi, gj = c_dof[e, q], c_dof[e, 3 + q]
                    if gj >= 0:
                        work[(out) * o.ws + (wo + gj) * B + b] = work[(out) * o.ws + (wo + gj) * B + b] + r[q]
                    if gi >= 0:
                        work[(out) * o.ws + (wo + gi) * B + b] = work[(out) * o.ws + (wo + gi) * B + b] - r[q]

@ti.func
def contact(B: ti.template(), work: ti.template(), o: ti.template(), b: ti.i32, di: ti.i32, dj: ti.i32, Ni: ti.f64,
            Nj: ti.f64, z_free: ti.f64, Ks: ti.f64, cc: ti.f64) -> ti.f64:
    """Exact penalty force of the linear step at ub (the head's gap without contact z_free)."""
    gap_b = z_free - (Ni * _at(B, work, UB, o, di, b) + Nj * _at(B, work, UB, o, dj, b))
    fc = 0.0
    if gap_b > 0.0:
        fc = Ks * gap_b / (1.0 + Ks * cc)
    return fc


@ti.func
def contact_heads(B: ti.template(), NH: ti.template(), work: ti.template(), o: ti.template(), b: ti.i32,
                  di: ti.template(), dj: ti.template(), Ni: ti.template(), Nj: ti.template(), z_free: ti.template(),
                  Ks: ti.f64, cc: ti.template(), fc: ti.template()) -> ti.i32:
    """`contact` of every head of lane b at ub, solved together: f = K_s max(0, g - C f)
    (C: the compliance matrix ``cc``) by active sets, as the twin's `contact_heads`;
    writes fc[h, b], returns 1 when the active set settled (one head: `contact`)."""
    settled = 1
    if ti.static(NH == 1):
        fc[0, b] = contact(B, work, o, b, di[0, b], dj[0, b], Ni[0, b], Nj[0, b], z_free[0, b], Ks, cc[0, b])
    else:
        g = ti.Vector.zero(ti.f64, NH)
        act = ti.Vector.zero(ti.i32, NH)
        for h in ti.static(range(NH)):
            g[h] = z_free[h, b] - (Ni[h, b] * _at(B, work, UB, o, di[h, b], b)
                                   + Nj[h, b] * _at(B, work, UB, o, dj[h, b], b))
            if g[h] > 0.0:
                act[h] = 1
        f = ti.Vector.zero(ti.f64, NH)
        settled = 0
        for _ in range(2 * NH + 2):
            # (I + K_s C_AA) f_A = K_s g_A, the inactive heads' rows the identity (f = 0):
            # Gaussian elimination without pivoting (I + K_s C is symmetric positive definite).
            M = ti.Matrix.zero(ti.f64, NH, NH)
            r = ti.Vector.zero(ti.f64, NH)
            for h in ti.static(range(NH)):
                if act[h] != 0:
                    r[h] = Ks * g[h]
                    for q in ti.static(range(NH)):
                        if act[q] != 0:
                            if ti.static(h == q):
                                M[h, q] = 1.0 + Ks * cc[h * NH + q, b]
                            else:
                                M[h, q] = Ks * cc[h * NH + q, b]
                else:
                    M[h, h] = 1.0
            for p in ti.static(range(NH)):
                for q in ti.static(range(p + 1, NH)):
                    m = M[q, p] / M[p, p]
                    for t in ti.static(range(p + 1, NH)):
                        M[q, t] = M[q, t] - m * M[p, t]
                    r[q] = r[q] - m * r[p]
            for pp in ti.static(range(NH)):
                p = ti.static(NH - 1 - pp)
                x = r[p]
                for q in ti.static(range(p + 1, NH)):
                    x = x - M[p, q] * f[q]
                f[p] = x / M[p, p]
            lo = 0
            for h in ti.static(range(1, NH)):
                if f[h] < f[lo]:
                    lo = h
            if f[lo] < 0.0:  # a head pushed off: out of the set
                act[lo] = 0
            else:
                enter = 0
                for h in ti.static(range(NH)):
                    if act[h] == 0:
                        gap = g[h]
                        for q in ti.static(range(NH)):
                            gap = gap - cc[h * NH + q, b] * f[q]
                        if gap > 0.0:
                            act[h] = 1
                            enter = 1
                if enter == 0:
                    settled = 1
                    break
        for h in ti.static(range(NH)):
            fc[h, b] = f[h]
    return settled


@ti.func
def _u_at(B: ti.template(), NH: ti.template(), work: ti.template(), o: ti.template(), b: ti.i32, fc: ti.template(),
          Ni: ti.template(), Nj: ti.template(), dof: ti.i32) -> ti.f64:
    """One entry of u = ub + sum_h fc_h (Ni_h S^-1 e_i + Nj_h S^-1 e_j), without forming u."""
    x = (o.wo + dof) * B + b
    u = work[UB * o.ws + x]
    for h in ti.static(range(NH)):
        ra = ti.static(ZA_ROWS[h])
        u = u + fc[h, b] * (Ni[h, b] * work[ra * o.ws + x] + Nj[h, b] * work[(ra + 1) * o.ws + x])
    return u

@ti.func
def slack(B: ti.template(), NH: ti.template(), work: ti.template(), part: ti.template(), conv: ti.template(),
          unsettled: ti.template(), fc: ti.template(), k: ti.i32, c0: ti.i32, cf: ti.template(), ci: ti.template(),
          o: ti.template(), di: ti.template(),
          dj: ti.template(), Ni: ti.template(), Nj: ti.template(), z_free: ti.template(), cc: ti.template(),
          d_dof: ti.template(), d_g: ti.template(), d_f: ti.template(), sigma: ti.template(), tension: ti.template(),
          slot_d: ti.template(), slot_t: ti.template(), perm: ti.template(), L_ptr: ti.template(),
          L_idx: ti.template(), L_val: ti.template(), U_ptr: ti.template(), U_idx: ti.template(),
          U_val: ti.template(), U_diag: ti.template()):
    """Slack-dropper iteration of the lanes in ``part`` at u = ub + sum_h fc_h S^-1 N_h: tensions
    and residuals; a lane has converged (``conv``) when every |r_d| <= tol (NaN is not).
    The tensions are kept: every dropper's update uses them (Jacobi, as the twin), not
    the tension after the earlier droppers' updates of ub. S^-1 g_d comes from a slot
    cache per lane (the least recently used slot replaced)."""
    wo = o.wo
    it = 0
    for b in range(B):
        if part[b] != 0:  # the others keep theirs (a lane done earlier in the step)
            conv[b] = 0
    while True:
        inn = ti.Vector.zero(ti.i32, B)
        for b in ti.static(range(B)):
            if part[b] != 0 and conv[b] == 0 and it < ci[C_MAX_SLACK, b]:
                inn[b] = 1
        if _any(B, inn) == 0:
            break
        it += 1
        bad = ti.Vector.zero(ti.i32, B)
        for d in range(o.nd):
            dg = o.dd + d
            for b in ti.static(range(B)):
                if inn[b] != 0:
                    gu = 0.0
                    for q in ti.static(range(6)):
                        g = d_dof[dg, q]
                        if g >= 0:
                            gu += d_g[((o.vd + d) * 6 + q) * B + b] * _u_at(B, NH, work, o, b, fc, Ni, Nj, g)
                    x = (o.vd + d) * B + b
                    f3 = (o.vd + d) * 3
                    Td = d_f[f3 * B + b] + d_f[(f3 + 1) * B + b] * gu
                    tension[x] = Td
                    if not (ti.abs(ti.min(Td, 0.0) - sigma[x]) <= cf[F_SLACK_TOL_N, b]):
                        bad[b] = 1
        upd = ti.Vector.zero(ti.i32, B)
        for b in range(B):
            if inn[b] != 0:
                if bad[b] == 0:
                    conv[b] = 1
                elif it < ci[C_MAX_SLACK, b]:
                    upd[b] = 1
        if _any(B, upd) != 0:
            for d in range(o.nd):
                dg = o.dd + d
                ds = ti.Vector.zero(ti.f64, B)
                slot = _lanes(B, -1)
                miss = ti.Vector.zero(ti.i32, B)
                use = ti.Vector.zero(ti.i32, B)
                for b in range(B):
                    if upd[b] != 0:
                        x = (o.vd + d) * B + b
                        Td = tension[x]
                        r = ti.min(Td, 0.0) - sigma[x]
                        ds[b] = r
                        if Td < 0.0:
                            f3 = (o.vd + d) * 3
                            ds[b] = r / (1.0 - d_f[(f3 + 1) * B + b] * d_f[(f3 + 2) * B + b])
                        if ds[b] != 0.0:
                            use[b] = 1
                            c = c0 + b
                            for q in range(NSLOT * NH):
                                if slot_d[c, q] == d:
                                    slot[b] = q
                            if slot[b] < 0:
                                oldest = 0
                                for q in range(NSLOT * NH):
                                    if slot_t[c, q] < slot_t[c, oldest]:
                                        oldest = q
                                slot[b] = oldest
                                miss[b] = 1
                                slot_d[c, oldest] = d
                            slot_t[c, slot[b]] = k
                if _any(B, miss) != 0:
                    for i in range(o.n):
                        for b in ti.static(range(B)):
                            work[(R) * o.ws + (wo + i) * B + b] = 0.0
                    for q in ti.static(range(6)):
                        g = d_dof[dg, q]
                        if g >= 0:
                            for b in ti.static(range(B)):
                                work[(R) * o.ws + (wo + g) * B + b] = work[(R) * o.ws + (wo + g) * B + b] + \
                                    d_g[((o.vd + d) * 6 + q) * B + b]
                    dst = ti.Vector.zero(ti.i32, B)
                    for b in range(B):
                        dst[b] = SLOT0 + 2 * (NH - 1) + ti.max(slot[b], 0)  # `kernels.layout.slot_row0`
                    solve(B, work, R, dst, miss, o, perm, L_ptr, L_idx, L_val, U_ptr, U_idx, U_val, U_diag)
                if _any(B, use) != 0:
                    for i in range(o.n):
                        for b in ti.static(range(B)):
                            if use[b] != 0:
                                x = (wo + i) * B + b
                                row = SLOT0 + 2 * (NH - 1) + slot[b]  # `kernels.layout.slot_row0`
                                work[(UB) * o.ws + x] = work[(UB) * o.ws + x] + ds[b] * work[row * o.ws + x]
                    for b in range(B):
                        if use[b] != 0:
                            x = (o.vd + d) * B + b
                            sigma[x] = sigma[x] + ds[b]
            for b in range(B):
                if upd[b] != 0:
                    if contact_heads(B, NH, work, o, b, di, dj, Ni, Nj, z_free, cf[F_KS_N_M, b], cc, fc) == 0:
                        unsettled[b] = 1

@ti.func
def geometric(B: ti.template(), NH: ti.template(), work: ti.template(), chk: ti.template(), done: ti.template(),
              solves: ti.i32,
              fc: ti.template(), Ni: ti.template(), Nj: ti.template(), e_lo: ti.template(), e_hi: ti.template(),
              cf: ti.template(), ci: ti.template(), o: ti.template(), S_diag: ti.template(), c_dof: ti.template(),
              c_d0: ti.template(), c_e0: ti.template(), c_par: ti.template()):
    """For the lanes in ``chk``: u = ub + sum_h fc_h S^-1 N_h (row UC), the remainder there (row
    RN2); done when a re-solve would move u by <= tol_g: estimated DOF by DOF as
    |rnew - rn|_i / S_ii where S is mass-dominated, else measured between two solves;
    otherwise the new remainder becomes the current one (row RN)."""
    wo = o.wo
    for i in range(o.n):
        for b in ti.static(range(B)):
            if chk[b] != 0:
                work[(UC) * o.ws + (wo + i) * B + b] = _u_at(B, NH, work, o, b, fc, Ni, Nj, i)
    remainder(B, work, RN2, UC, chk, e_lo, e_hi, o, c_dof, c_d0, c_e0, c_par)
    est = ti.Vector.zero(ti.f64, B)
    for i in range(o.n):
        for b in ti.static(range(B)):
            if chk[b] != 0:
                x = (wo + i) * B + b
                if ci[C_JAC, b] == 1:
                    est[b] = ti.max(est[b], ti.abs(work[(RN2) * o.ws + x] - work[(RN) * o.ws + x]) / S_diag[(o.wo + i) * B + b])
                else:  # stiffness-dominated S: the change between two actual solves
                    est[b] = ti.max(est[b], ti.abs(work[(UC) * o.ws + x] - work[(UL) * o.ws + x]))
                    work[(UL) * o.ws + x] = work[(UC) * o.ws + x]
    again = ti.Vector.zero(ti.i32, B)
    for b in range(B):
        if chk[b] != 0:
            if est[b] <= cf[F_GEOM_TOL_M, b] and (ci[C_JAC, b] == 1 or solves > 1):
                done[b] = 1
            else:
                again[b] = 1
    if _any(B, again) != 0:
        for i in range(o.n):
            for b in ti.static(range(B)):
                if again[b] != 0:
                    work[(RN) * o.ws + (wo + i) * B + b] = work[(RN2) * o.ws + (wo + i) * B + b]

@ti.func
def update(B: ti.template(), NH: ti.template(), work: ti.template(), ok: ti.template(), code: ti.template(), fail: ti.template(),
           k: ti.i32, c0: ti.i32, fc: ti.template(), solves: ti.template(), di: ti.template(), dj: ti.template(),
           Ni: ti.template(), Nj: ti.template(), cf: ti.template(), o: ti.template(), pant: ti.template(),
           pstate: ti.template(), sigma: ti.template(), sa_dof: ti.template(), out_f: ti.template(),
           out_i: ti.template(), sa_max: ti.template()):
    """u = ub + sum_h fc_h S^-1 N_h, the Newmark update and the divergence checks in one
    pass, then the pantographs' updates and the step's outputs, for the lanes in ``ok``."""
    wo = o.wo
    non_finite = ti.Vector.zero(ti.i32, B)
    too_large = ti.Vector.zero(ti.i32, B)
    for b in ti.static(range(B)):
        for h in ti.static(range(NH)):
            if fc[h, b] != fc[h, b]:
                non_finite[b] = 1
    for i in range(o.n):
        for b in ti.static(range(B)):
            if ok[b] != 0:
                xi = (wo + i) * B + b
                x = _u_at(B, NH, work, o, b, fc, Ni, Nj, i)
                if x != x or ti.abs(x) > 1.0e308:
                    non_finite[b] = 1
                elif ti.abs(x) > cf[F_MAX_U_M, b]:
                    too_large[b] = 1
                a0, a2, a3, dt, gam = cf[F_A0, b], cf[F_A2, b], cf[F_A3, b], cf[F_DT_S, b], cf[F_GAMMA, b]
                a_new = a0 * (x - work[(U) * o.ws + xi]) - a2 * work[(V) * o.ws + xi] - a3 * work[(A) * o.ws + xi]
                work[(V) * o.ws + xi] = work[(V) * o.ws + xi] + dt * ((1.0 - gam) * work[(A) * o.ws + xi] + gam * a_new)
                work[(A) * o.ws + xi] = a_new
                work[(U) * o.ws + xi] = x
    for b in range(B):
        if ok[b] != 0:
            c = c0 + b
            if non_finite[b] == 1:
                code[b], fail[b] = NON_FINITE, k
            elif too_large[b] == 1:
                code[b], fail[b] = TOO_LARGE, k
            else:
                a0, a2, a3, dt, gam = cf[F_A0, b], cf[F_A2, b], cf[F_A3, b], cf[F_DT_S, b], cf[F_GAMMA, b]
                for h in ti.static(range(NH)):
                    ps = ti.static(h * PS_BLOCK)
                    for i in ti.static(range(NP)):
                        w, wd, wdd = pstate[c, ps + PS_W + i], pstate[c, ps + PS_WD + i], pstate[c, ps + PS_WDD + i]
                        w_new = pstate[c, ps + PS_WB + i] - fc[h, b] * pant[c, NP + NP * NP + NP * i]
                        wdd_new = a0 * (w_new - w) - a2 * wd - a3 * wdd
                        pstate[c, ps + PS_WD + i] = wd + dt * ((1.0 - gam) * wdd + gam * wdd_new)
                        pstate[c, ps + PS_W + i] = w_new
                        pstate[c, ps + PS_WDD + i] = wdd_new
                n_slack = 0
                for d in range(o.nd):
                    if sigma[(o.vd + d) * B + b] < 0.0:
                        n_slack += 1
                x = (o.so + k) * B + b
                for h in ti.static(range(NH)):
                    out_f[3 * h, x] = fc[h, b]
                    out_f[3 * h + 1, x] = pstate[c, h * PS_BLOCK + PS_W]
                    out_f[3 * h + 2, x] = Ni[h, b] * _at(B, work, U, o, di[h, b], b) + Nj[h, b] * _at(B, work, U, o,
                                                                                                  dj[h, b], b)
                out_i[0, x] = solves[b]
                out_i[1, x] = n_slack
                for q in range(o.nsa):
                    y = (o.gsa + q) * B + b
                    sa_max[y] = ti.max(sa_max[y], _at(B, work, U, o, sa_dof[o.sao + q], b))


@ti.func
def heads_at(B: ti.template(), NH: ti.template(), k: ti.i32, o: ti.template(), elem: ti.template(),
             cw_dof: ti.template(), Nj_s: ti.template(), c_lo: ti.template(), c_hi: ti.template(),
             e_lo: ti.template(), e_hi: ti.template(), di: ti.template(), dj: ti.template(), Ni: ti.template(),
             Nj: ti.template()):
    """Where the heads are at step k, per head h and lane b: the contact-wire z DOFs of the
    element under the head and their shape functions; the lane's window of cable elements
    (the twin's `Head.at` and `PreparedCase.c_lo`/``c_hi``)."""
    for b in range(B):
        e_lo[b], e_hi[b] = c_lo[(o.so + k) * B + b], c_hi[(o.so + k) * B + b]
        for h in ti.static(range(NH)):
            kh = ((o.so + k) * NH + h) * B + b
            e = elem[kh]
            di[h, b], dj[h, b] = cw_dof[o.cwo + e], cw_dof[o.cwo + e + 1]
            Nj[h, b] = Nj_s[kh]
            Ni[h, b] = 1.0 - Nj[h, b]


@ti.func
def free_gaps(B: ti.template(), NH: ti.template(), act: ti.template(), k: ti.i32, c0: ti.i32, o: ti.template(),
              cf: ti.template(), case_f: ti.template(), pant: ti.template(), pstate: ti.template(),
              zref: ti.template(), z_free: ti.template()):
    """Each head's gap without contact at the step's pantograph right-hand side:
    z_free = z_p0 + wb_0 - zref (`pantograph_rhs`, which stores wb), for the lanes in ``act``."""
    for b in range(B):
        if act[b] != 0:
            for h in ti.static(range(NH)):
                zp0 = cf[F_ZP0_M, b]
                if ti.static(h > 0):
                    zp0 = case_f[c0 + b, F_ZP0_TRAILING + h - 1]
                z_free[h, b] = zp0 + pantograph_rhs(c0 + b, b, h * PS_BLOCK, cf, pant, pstate) \
                    - zref[((o.so + k) * NH + h) * B + b]


@ti.kernel
def _run(B: ti.template(), NH: ti.template(), n_rhs: ti.template(), n_rem: ti.template(), n_solve: ti.template(), k_begin: ti.i32,
         k_end: ti.i32, n_groups: ti.i32, pat_i: i32_2, grp_i: i32_2, case_i: i32_2, case_f: f64_2, pant: f64_2,
         perm: i32_1, L_ptr: i32_1, L_idx: i32_1, U_ptr: i32_1, U_idx: i32_1, K_ptr: i32_1, K_idx: i32_1,
         d_dof: i32_2, c_dof: i32_2, cw_dof: i32_1, sa_dof: i32_1, mass: f64_1, L_val: f64_1, U_val: f64_1,
         U_diag: f64_1, S_diag: f64_1, K_val: f64_1, d_g: f64_1, d_f: f64_1, c_d0: f64_1, c_e0: f64_1, c_par: f64_1,
         elem: i32_1, c_lo: i32_1, c_hi: i32_1, Nj_s: f64_1, zref: f64_1, work: f64_1, sigma: f64_1, tension: f64_1,
         slot_d: i32_2, slot_t: i32_2, out_f: f64_2, out_i: i32_2, sa_max: f64_1, pstate: f64_2, lstate: i32_2):
    for g in range(n_groups):
        p = grp_i[g, G_PAT]
        o = Offsets(n=pat_i[p, P_N], do=pat_i[p, P_DOF], po=pat_i[p, P_PTR], lo=pat_i[p, P_L], uo=pat_i[p, P_U],
                    ko=pat_i[p, P_K], dd=pat_i[p, P_D], nd=pat_i[p, P_ND], cwo=pat_i[p, P_CW],
                    sao=pat_i[p, P_SA], nsa=pat_i[p, P_NSA], co=pat_i[p, P_C],
                    vl=grp_i[g, G_L], vu=grp_i[g, G_U], vk=grp_i[g, G_K], vd=grp_i[g, G_D], vc=grp_i[g, G_C],
                    wo=grp_i[g, G_DOF], so=grp_i[g, G_STEP], gsa=grp_i[g, G_SA],
                    ws=work.shape[0] // (SLOT0 + 2 * (NH - 1) + NSLOT * NH))  # `kernels.layout.n_rows`
        c0 = g * B
        # Per-lane settings, lanes in the columns.
        cf = ti.Matrix.zero(ti.f64, F_BETA_S + 1, B)
        ci = ti.Matrix.zero(ti.i32, C_JAC + 1, B)
        for b in ti.static(range(B)):
            for q in ti.static(range(F_BETA_S + 1)):
                cf[q, b] = case_f[c0 + b, q]
            for q in ti.static(range(C_JAC + 1)):
                ci[q, b] = case_i[c0 + b, q]
        code = ti.Vector([lstate[c0 + b, LS_CODE] for b in ti.static(range(B))])
        fail = ti.Vector([lstate[c0 + b, LS_STEP] for b in ti.static(range(B))])
        for k in range(k_begin, ti.min(k_end, grp_i[g, G_STEPS]) + 1):
            act = ti.Vector.zero(ti.i32, B)
            for b in range(B):
                if code[b] == OK and k <= ci[C_STEPS, b]:
                    act[b] = 1
            if _any(B, act) == 0:
                break
            e_lo, e_hi = ti.Vector.zero(ti.i32, B), ti.Vector.zero(ti.i32, B)
            # Per head h and lane b: contact-wire DOFs and shape functions under the head, its
            # gap without contact; the heads' compliance matrix cc[h NH + g] and forces.
            di, dj = ti.Matrix.zero(ti.i32, NH, B), ti.Matrix.zero(ti.i32, NH, B)
            Ni, Nj, z_free = ti.Matrix.zero(ti.f64, NH, B), ti.Matrix.zero(ti.f64, NH, B), ti.Matrix.zero(ti.f64, NH, B)
            cc = ti.Matrix.zero(ti.f64, NH * NH, B)
            heads_at(B, NH, k, o, elem, cw_dof, Nj_s, c_lo, c_hi, e_lo, e_hi, di, dj, Ni, Nj)
            columns(B, NH, work, act, di, dj, Ni, Nj, cc, c0, o, lstate, pant, perm, L_ptr, L_idx, L_val, U_ptr,
                    U_idx, U_val, U_diag)
            for _ in ti.static(range(n_rhs)):
                rhs(B, work, cf, o, mass, K_ptr, K_idx, K_val)
            free_gaps(B, NH, act, k, c0, o, cf, case_f, pant, pstate, zref, z_free)
            geo = ti.Vector.zero(ti.i32, B)
            for b in range(B):
                if act[b] != 0 and ci[C_GEOM, b] == 1:
                    geo[b] = 1
            if _any(B, geo) != 0:  # cable remainder at the Newmark predictor
                for _ in ti.static(range(n_rem)):
                    remainder(B, work, RN, UP, geo, e_lo, e_hi, o, c_dof, c_d0, c_e0, c_par)
            fc = ti.Matrix.zero(ti.f64, NH, B)
            unsettled = ti.Vector.zero(ti.i32, B)  # a lane whose heads' active set did not settle
            conv = ti.Vector.zero(ti.i32, B)
            done = ti.Vector.zero(ti.i32, B)
            solves_b = ti.Vector.zero(ti.i32, B)
            for b in range(B):
                done[b] = 1 - act[b]
            solves = 0
            while True:
                og = ti.Vector.zero(ti.i32, B)
                for b in ti.static(range(B)):
                    if done[b] == 0 and solves < ci[C_MAX_SOLVES, b]:
                        og[b] = 1
                if _any(B, og) == 0:
                    break
                solves += 1
                # ub = S^-1 (h + sum sigma_d g_d - remainder)
                for i in range(o.n):
                    for b in ti.static(range(B)):
                        work[(R) * o.ws + (o.wo + i) * B + b] = work[(H) * o.ws + (o.wo + i) * B + b]
                for d in range(o.nd):
                    for q in ti.static(range(6)):
                        gq = d_dof[o.dd + d, q]
                        if gq >= 0:
                            for b in ti.static(range(B)):
                                x = (o.wo + gq) * B + b
                                y = (o.vd + d) * B + b
                                work[(R) * o.ws + x] = work[(R) * o.ws + x] + sigma[y] * d_g[((o.vd + d) * 6 + q) * B + b]
                for i in range(o.n):
                    for b in ti.static(range(B)):
                        if geo[b] != 0:
                            x = (o.wo + i) * B + b
                            work[(R) * o.ws + x] = work[(R) * o.ws + x] - work[(RN) * o.ws + x]
                for _ in ti.static(range(n_solve)):
                    solve(B, work, R, _lanes(B, UB), og, o, perm, L_ptr, L_idx, L_val, U_ptr, U_idx, U_val, U_diag)
                for b in range(B):
                    if og[b] != 0:
                        solves_b[b] = solves
                        if contact_heads(B, NH, work, o, b, di, dj, Ni, Nj, z_free, cf[F_KS_N_M, b], cc, fc) == 0:
                            unsettled[b] = 1
                slack(B, NH, work, og, conv, unsettled, fc, k, c0, cf, ci, o, di, dj, Ni, Nj, z_free, cc, d_dof, d_g, d_f, sigma,
                       tension, slot_d, slot_t, perm, L_ptr, L_idx, L_val, U_ptr, U_idx, U_val, U_diag)
                chk = ti.Vector.zero(ti.i32, B)
                for b in range(B):
                    if og[b] != 0:
                        if conv[b] == 0 or ci[C_GEOM, b] == 0:
                            done[b] = 1
                        else:
                            chk[b] = 1
                if _any(B, chk) != 0:
                    geometric(B, NH, work, chk, done, solves, fc, Ni, Nj, e_lo, e_hi, cf, ci, o, S_diag, c_dof, c_d0,
                               c_e0, c_par)
            ok = ti.Vector.zero(ti.i32, B)
            for b in range(B):
                if act[b] != 0:
                    if conv[b] == 1 and done[b] == 0:
                        code[b], fail[b] = NOT_CONVERGED_GEOMETRIC, k
                    if unsettled[b] != 0:
                        code[b], fail[b] = CONTACT_NOT_SETTLED, k
                    elif conv[b] == 0:
                        code[b], fail[b] = NOT_CONVERGED, k
                    elif code[b] == OK:
                        ok[b] = 1
            update(B, NH, work, ok, code, fail, k, c0, fc, solves_b, di, dj, Ni, Nj, cf, o, pant, pstate, sigma,
                    sa_dof, out_f, out_i, sa_max)
        for b in range(B):
            lstate[c0 + b, LS_CODE] = code[b]
            lstate[c0 + b, LS_STEP] = fail[b]


# The kernel's array parameters are the layout's fields, in order (no list kept by hand).
if list(inspect.signature(_run).parameters)[8:] != PackedBatch.field_names():
    raise RuntimeError("kernels.newmark_batch._run and kernels.layout.PackedBatch disagree on the arrays")


def kernel(lanes: int, twice: str = "", heads: int = 1):
    """`_run` for lane width ``lanes`` and ``heads`` pantographs per case (compiled on
    first use, one instance per pair: the lane and head loops are unrolled); ``twice``: one
    of `REPEATABLE_STAGES` run twice (profiling only), "" none."""
    if twice and twice not in REPEATABLE_STAGES:
        raise ValueError(f"twice: one of {REPEATABLE_STAGES} or '', got {twice!r}")
    return functools.partial(_run, lanes, heads, *(2 if twice == s else 1 for s in REPEATABLE_STAGES))


# The time loop runs in chunks of launches of about this wall time, so that the Python side
# gets control back often (a signal handler runs between launches: Ctrl-C stops a run
# within about a second). benchmarks/chunking.py measures what the chunks cost.
CHUNK_TARGET_S = 1.0
FIRST_CHUNK_STEPS = 32


def run_packed(arrays: PackedBatch, arch: str = "cpu", chunk_steps: int | None = None, twice: str = "",
               k_begin: int = 1, on_chunk=None, stop=None) -> int:
    """Launch the kernel on packed arrays (outputs written in place), the time loop in
    chunks: ``chunk_steps`` steps per launch, or (None) sized to `CHUNK_TARGET_S` from the
    measured rate (on CUDA, None means one launch). Every chunk continues exactly where the
    last one stopped (the loop state lives in the arrays), so the results are bitwise those
    of one launch. Returns the number of launches. ``twice``: profiling (`kernel`).

    ``k_begin``: the first step to run (a restored snapshot's, `kernels.suspend`);
    ``on_chunk(k_end)`` is called after every chunk with its last step; ``stop()``, asked
    after every chunk but the last, raises `kernels.suspend.StopBetweenChunks` when true."""
    runtime.init(arch)
    if arrays.n_groups == 0:
        return 0
    run = kernel(arrays.lanes, twice, arrays.heads)
    n_max = int(arrays["grp_i"][:, G_STEPS].max())
    if arch == "cuda" and chunk_steps is None:
        # numpy arguments are copied to the device and back at every launch: one launch
        # there until the arrays live on the device (a signal then waits for the batch).
        chunk_steps = n_max
    args = arrays.kernel_args()
    k, launches = k_begin, 0
    size = chunk_steps or FIRST_CHUNK_STEPS
    while k <= n_max:
        t0 = time.perf_counter()
        end = min(n_max, k + size - 1)
        run(k, end, arrays.n_groups, *args)
        ti.sync()
        launches += 1
        if chunk_steps is None:  # aim the next launch at CHUNK_TARGET_S (at most 4x longer)
            rate = (end - k + 1) / max(time.perf_counter() - t0, 1e-6)
            size = int(min(4 * size, max(1, rate * CHUNK_TARGET_S)))
        k = end + 1
        if on_chunk is not None:
            on_chunk(end)
        if stop is not None and k <= n_max and stop():
            raise StopBetweenChunks(k)
    return launches


def run_prepared_batch(prepared, arch: str = "cpu", chunk_steps: int | None = None,
                       lanes: int | None = None, monitor: Monitor | None = None) -> list[tuple]:
    """Run a batch of `sweep.dynamics.prepare.PreparedCase`; per case ``(status code,
    failing step, histories)``, histories None for a failed case, else a dict of the
    (n_t,) arrays ``contact_force_N``, ``head_displacement_m``, ``contact_wire_uplift_m``,
    ``solves``, ``slack_droppers`` (step 0 left for the caller: the start-up), the (n_sa,)
    ``steady_arm_max_uplift_m`` and ``heads``: per pantograph (the leading one first) the
    three (n_t,) head histories. ``lanes``: the lane width (None:
    `kernels.layout.choose_lanes`). Cases with different numbers of pantographs run in
    separate launches (the head loops are unrolled): the batch's launch parts.

    ``monitor`` (`kernels.suspend.Monitor`) hears of every chunk, may stop the batch
    between chunks (`kernels.suspend.Suspended` is raised with a snapshot of every part
    launched so far) and gives back the snapshots of an earlier, stopped run of the same
    batch, which then continues bitwise where it stopped."""
    by_heads: dict[int, list[int]] = {}
    for c, pc in enumerate(prepared):
        by_heads.setdefault(len(pc.tracks), []).append(c)
    res: list[tuple | None] = [None] * len(prepared)
    launched: dict[int, tuple[PackedBatch, int]] = {}  # part -> arrays and next step (finished: n_max + 1)
    for idx in by_heads.values():
        part = [prepared[c] for c in idx]
        arrays = pack(part, lanes or choose_lanes(part))
        if monitor is None:
            run_packed(arrays, arch, chunk_steps)
        else:
            _run_monitored(arrays, part, arch, chunk_steps, monitor, launched)
        for c, r in zip(idx, _results(arrays, part)):
            res[c] = r
    return res


def _run_monitored(arrays: PackedBatch, part, arch, chunk_steps, monitor: Monitor, launched: dict) -> None:
    j = monitor.next_part()
    n_max = int(arrays["grp_i"][:, G_STEPS].max()) if arrays.n_groups else 0
    if monitor.stop_requested():  # before this part started: it runs from its start next time
        raise Suspended({i: snapshot(a, k) for i, (a, k) in launched.items()})
    k0, saved = 1, monitor.saved(j)
    if saved is not None:
        try:
            k0 = restore(arrays, saved)
        except ValueError as err:  # not this part's snapshot (nothing restored): from the start
            monitor.restore_failed(j, str(err))
    n_steps = [pc.n_steps for pc in part]
    try:
        with monitor.hold():
            run_packed(arrays, arch, chunk_steps, k_begin=k0,
                       on_chunk=lambda end: monitor.chunk(j, sum(min(end, n) for n in n_steps)),
                       stop=monitor.stop_requested)
    except StopBetweenChunks as stop:
        launched[j] = (arrays, stop.k_next)
        raise Suspended({i: snapshot(a, k) for i, (a, k) in launched.items()}) from None
    launched[j] = (arrays, n_max + 1)
    monitor.chunk(j, sum(n_steps))


def _results(arrays: PackedBatch, prepared) -> list[tuple]:
    res = []
    for c, pc in enumerate(prepared):
        row = arrays.lane[c]
        code, step = int(arrays["lstate"][row, LS_CODE]), int(arrays["lstate"][row, LS_STEP])
        if code != OK:
            res.append((code, step, None))
            continue
        n_t = pc.n_steps + 1
        heads = [tuple(arrays.history("out_f", 3 * h + r, c, n_t).copy() for r in range(3))
                 for h in range(arrays.heads)]
        its, slack = (arrays.history("out_i", r, c, n_t).astype(np.int64) for r in range(2))
        sa = arrays.per_lane("sa_max", c, G_SA, len(pc.cat.sa_dof)).copy()
        fc, w, zc = heads[0]
        res.append((OK, 0, {"contact_force_N": fc, "head_displacement_m": w, "contact_wire_uplift_m": zc,
                            "solves": its, "slack_droppers": slack, "steady_arm_max_uplift_m": sa, "heads": heads}))
    return res
