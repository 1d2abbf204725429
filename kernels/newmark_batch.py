"""Batched Newmark integration of linearised pantograph-catenary cases (Taichi, f64).

A launch runs every case of a batch: the outermost loop is over cases (one thread each,
in parallel on the CPU cores or the GPU), each case runs a chunk of its time loop serially;
`run_packed` launches the chunks one after another (about 1 s each, so that a signal is
handled promptly), the state a case keeps in registers carried between them through
``carry_f``/``carry_i``, so the result is bitwise that of one launch.
The algorithm is, step for step and operation for operation, the one of the numpy twin
`sweep.dynamics.linearised.run_prepared_numpy` (its module docstring writes it out); the
tests compare the two. Cases whose `PreparedCase.cat` is the same `LinearCatenary` object
share its system arrays and LU factors (`sweep.dynamics.linearised.prepare_all` builds one
per static state and `system_key`: time step, Rayleigh, steady-arm stiffness, scheme).
A case that fails stops alone, with a code and the step (`sweep.dynamics.linearised`'s
`FAILURE_TEXT`, whose codes the kernel uses); the others go on.

Data layout: flat arrays with per-system and per-case offsets (`kernels.layout.pack`,
a `PackedBatch` whose field order is the kernel's signature), so that a case's arithmetic
does not depend on what else is in its batch (bitwise on the CPU).

Updates of arrays are written ``a[i] = a[i] + x``, never ``a[i] += x``: Taichi compiles an
augmented assignment to a global array as an atomic add (a compare-and-swap loop for f64
on the CPU), and every case's thread owns its rows anyway. The atomics made a 1 km case
twice as slow (200 m of the benchmarks/throughput.py case: 1.8 against 0.9 ms per step).
"""


import inspect
import time

import numpy as np
import taichi as ti

from kernels import runtime
from kernels.layout import (A, C_GEOM, C_MAX_SOLVES, C_SA, C_SIG, C_STEP_OFF, C_STEPS, C_SYS, C_WORK, F_A0, F_A1,
                            F_A2, F_A3, F_A4, F_A5, F_DT_S, F_GAMMA, F_GEOM_TOL_M, F_KS_N_M, F_MAX_U_M, F_SLACK_TOL_N,
                            F_STATIC_FORCE_N, F_ZP0_M, H, NP, NSLOT, RN, RN2, S_C, S_CW, S_D, S_DOF, S_JAC, S_K, S_L,
                            S_N, S_ND, S_NSA, S_PTR, S_SA, S_U, SLOT0, UB, UC, UL, UP, ZA, ZB, PackedBatch, R, T, U, V,
                            Y,
                            pack)
from sweep.dynamics.types import NON_FINITE, NOT_CONVERGED, NOT_CONVERGED_GEOMETRIC, OK, TOO_LARGE

i32_1 = ti.types.ndarray(dtype=ti.i32, ndim=1)
i32_2 = ti.types.ndarray(dtype=ti.i32, ndim=2)
f64_1 = ti.types.ndarray(dtype=ti.f64, ndim=1)
f64_2 = ti.types.ndarray(dtype=ti.f64, ndim=2)


@ti.func
def _solve(work: ti.template(), src: ti.i32, dst: ti.i32, wo: ti.i32, n: ti.i32, do: ti.i32, po: ti.i32,
           lo: ti.i32, uo: ti.i32, perm: ti.template(), L_ptr: ti.template(), L_idx: ti.template(),
           L_val: ti.template(), U_ptr: ti.template(), U_idx: ti.template(), U_val: ti.template(),
           U_diag: ti.template()):
    """work[dst] = S^-1 work[src] with S = P^T L U P (see LinearCatenary.factor_arrays)."""
    for i in range(n):
        work[T, wo + perm[do + i]] = work[src, wo + i]
    for i in range(n):
        s = work[T, wo + i]
        for p in range(L_ptr[po + i], L_ptr[po + i + 1]):
            s -= L_val[lo + p] * work[T, wo + L_idx[lo + p]]
        work[T, wo + i] = s
    for ii in range(n):
        i = n - 1 - ii
        s = work[T, wo + i]
        for p in range(U_ptr[po + i], U_ptr[po + i + 1]):
            s -= U_val[uo + p] * work[T, wo + U_idx[uo + p]]
        work[T, wo + i] = s / U_diag[do + i]
    for i in range(n):
        work[dst, wo + i] = work[T, wo + perm[do + i]]


@ti.func
def _unit(work: ti.template(), row: ti.i32, wo: ti.i32, n: ti.i32, dof: ti.i32):
    for i in range(n):
        work[row, wo + i] = 0.0
    if dof >= 0:
        work[row, wo + dof] = 1.0


@ti.func
def _at(work: ti.template(), row: ti.i32, wo: ti.i32, dof: ti.i32) -> ti.f64:
    v = 0.0
    if dof >= 0:
        v = work[row, wo + dof]
    return v


@ti.func
def _u_at(work: ti.template(), wo: ti.i32, ra: ti.i32, rb: ti.i32, fc: ti.f64, Ni: ti.f64, Nj: ti.f64,
          dof: ti.i32) -> ti.f64:
    """One entry of u = ub + fc (Ni S^-1 e_i + Nj S^-1 e_j), without forming u."""
    x = work[UB, wo + dof] + fc * (Ni * work[ra, wo + dof] + Nj * work[rb, wo + dof])
    return x


@ti.func
def _gu(work: ti.template(), wo: ti.i32, ra: ti.i32, rb: ti.i32, fc: ti.f64, Ni: ti.f64, Nj: ti.f64,
        d_dof: ti.template(), d_g: ti.template(), d: ti.i32) -> ti.f64:
    """``g_d . u`` of dropper d (its six DOFs, held ones skipped)."""
    gu = 0.0
    for q in ti.static(range(6)):
        g = d_dof[d, q]
        if g >= 0:
            gu += d_g[d, q] * _u_at(work, wo, ra, rb, fc, Ni, Nj, g)
    return gu


@ti.func
def _contact(work: ti.template(), wo: ti.i32, di: ti.i32, dj: ti.i32, Ni: ti.f64, Nj: ti.f64, z_free: ti.f64,
             Ks: ti.f64, cc: ti.f64) -> ti.f64:
    """Exact penalty force of the linear step at ub (the head's gap without contact z_free)."""
    gap_b = z_free - (Ni * _at(work, UB, wo, di) + Nj * _at(work, UB, wo, dj))
    fc = 0.0
    if gap_b > 0.0:
        fc = Ks * gap_b / (1.0 + Ks * cc)
    return fc


@ti.func
def _remainder(work: ti.template(), out: ti.i32, src: ti.i32, wo: ti.i32, n: ti.i32,
               co: ti.i32, e_lo: ti.i32, e_hi: ti.i32, c_dof: ti.template(), c_d0: ti.template(), c_e0: ti.template(),
               c_par: ti.template()):
    """work[out] = second-order cable force (`sweep.dynamics.linear_model.cable_remainder`)
    at work[src] (the Newmark predictor UP, or UC), of the elements e_lo:e_hi."""
    for i in range(n):
        work[out, wo + i] = 0.0
    for e in range(e_lo, e_hi):
        dd = ti.Vector.zero(ti.f64, 3)
        d0 = ti.Vector.zero(ti.f64, 3)
        e0 = ti.Vector.zero(ti.f64, 3)
        for q in ti.static(range(3)):
            ui, uj = 0.0, 0.0
            gi, gj = c_dof[co + e, q], c_dof[co + e, 3 + q]
            if gi >= 0:
                ui = work[src, wo + gi]
            if gj >= 0:
                uj = work[src, wo + gj]
            dd[q] = uj - ui
            d0[q] = c_d0[co + e, q]
            e0[q] = c_e0[co + e, q]
        k, l0, t0 = c_par[co + e, 0], c_par[co + e, 1], c_par[co + e, 2]
        d = d0 + dd
        L = ti.sqrt(d.dot(d))
        ed = e0.dot(dd)
        r = (k * (L - l0) / L) * d - t0 * d0 - k * ed * e0 - t0 * (dd - ed * e0)
        for q in ti.static(range(3)):
            gi, gj = c_dof[co + e, q], c_dof[co + e, 3 + q]
            if gj >= 0:
                work[out, wo + gj] = work[out, wo + gj] + r[q]
            if gi >= 0:
                work[out, wo + gi] = work[out, wo + gi] - r[q]


@ti.kernel
def _run(k_begin: ti.i32, k_end: ti.i32, n_cases: ti.i32, sys_i: i32_2, sys_f: f64_2, case_i: i32_2, case_f: f64_2, pant: f64_2,
         perm: i32_1, mass: f64_1, L_ptr: i32_1, L_idx: i32_1, L_val: f64_1, U_ptr: i32_1, U_idx: i32_1,
         U_val: f64_1, U_diag: f64_1, S_diag: f64_1, K_ptr: i32_1, K_idx: i32_1, K_val: f64_1, d_dof: i32_2, d_g: f64_2,
         d_f: f64_2, c_dof: i32_2, c_d0: f64_2, c_e0: f64_2, c_par: f64_2, cw_dof: i32_1, sa_dof: i32_1, elem: i32_1, c_lo: i32_1, c_hi: i32_1, Nj_s: f64_1, zref: f64_1, work: f64_2,
         sigma: f64_1, tension: f64_1, slot_d: i32_2, slot_t: i32_2, out_f: f64_2, out_i: i32_2, sa_max: f64_1,
         status: i32_2, carry_f: f64_2, carry_i: i32_2):
    for c in range(n_cases):
        s = case_i[c, C_SYS]
        n, do, po = sys_i[s, S_N], sys_i[s, S_DOF], sys_i[s, S_PTR]
        lo, uo, ko = sys_i[s, S_L], sys_i[s, S_U], sys_i[s, S_K]
        dof_d, nd, cwo = sys_i[s, S_D], sys_i[s, S_ND], sys_i[s, S_CW]
        sao, nsa = sys_i[s, S_SA], sys_i[s, S_NSA]
        co_c, jacobi = sys_i[s, S_C], sys_i[s, S_JAC]
        geometric, tol_g = case_i[c, C_GEOM], case_f[c, F_GEOM_TOL_M]
        n_steps, so, wo = case_i[c, C_STEPS], case_i[c, C_STEP_OFF], case_i[c, C_WORK]
        sgo, csao, max_it = case_i[c, C_SIG], case_i[c, C_SA], case_i[c, C_MAX_SOLVES]
        a0, a1, a2, a3 = case_f[c, F_A0], case_f[c, F_A1], case_f[c, F_A2], case_f[c, F_A3]
        a4, a5, dt, gam = case_f[c, F_A4], case_f[c, F_A5], case_f[c, F_DT_S], case_f[c, F_GAMMA]
        Ks, tol, max_u = case_f[c, F_KS_N_M], case_f[c, F_SLACK_TOL_N], case_f[c, F_MAX_U_M]
        f_s, z_p0 = case_f[c, F_STATIC_FORCE_N], case_f[c, F_ZP0_M]
        alpha, beta = sys_f[s, 0], sys_f[s, 1]
        Mp = ti.Vector.zero(ti.f64, NP)
        Cp = ti.Matrix.zero(ti.f64, NP, NP)
        Spi = ti.Matrix.zero(ti.f64, NP, NP)
        for i in ti.static(range(NP)):
            Mp[i] = pant[c, i]
            for j in ti.static(range(NP)):
                Cp[i, j] = pant[c, NP + NP * i + j]
                Spi[i, j] = pant[c, NP + NP * NP + NP * i + j]
        w = ti.Vector.zero(ti.f64, NP)
        wd = ti.Vector.zero(ti.f64, NP)
        wdd = ti.Vector.zero(ti.f64, NP)
        za_dof, zb_dof = -2, -2  # dofs whose S^-1 e sit in rows ra, rb (-2: none)
        ra, rb = ZA, ZB
        code, fail_step = status[c, 0], status[c, 1]
        if k_begin > 1:  # a later chunk of the time loop: the state the last one left (exact copies)
            for i in ti.static(range(NP)):
                w[i] = carry_f[c, i]
                wd[i] = carry_f[c, NP + i]
                wdd[i] = carry_f[c, 2 * NP + i]
            za_dof, zb_dof = carry_i[c, 0], carry_i[c, 1]
            ra, rb = carry_i[c, 2], carry_i[c, 3]
        for k in range(k_begin, ti.min(k_end, n_steps) + 1):
            if code != OK:
                break
            e = elem[so + k]
            e_lo, e_hi = c_lo[so + k], c_hi[so + k]
            di, dj = cw_dof[cwo + e], cw_dof[cwo + e + 1]
            # Cached S^-1 e_i of the two contact-wire nodes under the head.
            if za_dof != di:
                if zb_dof == di:
                    tmp = ra
                    ra = rb
                    rb = tmp
                    za_dof = zb_dof
                    zb_dof = -2
                else:
                    _unit(work, R, wo, n, di)
                    _solve(work, R, ra, wo, n, do, po, lo, uo, perm, L_ptr, L_idx, L_val, U_ptr, U_idx, U_val,
                           U_diag)
                    za_dof = di
            if zb_dof != dj:
                _unit(work, R, wo, n, dj)
                _solve(work, R, rb, wo, n, do, po, lo, uo, perm, L_ptr, L_idx, L_val, U_ptr, U_idx, U_val, U_diag)
                zb_dof = dj
            Nj = Nj_s[so + k]
            Ni = 1.0 - Nj
            yp0 = Spi[0, 0]
            cc = yp0 + Ni * (Ni * _at(work, ra, wo, di) + Nj * _at(work, ra, wo, dj)) \
                + Nj * (Ni * _at(work, rb, wo, di) + Nj * _at(work, rb, wo, dj))
            # Newmark right-hand side h (Rayleigh damping C = alpha M + beta Kd) from
            # y = a1 u + a4 v + a5 a; the predictor u + dt v + dt^2/2 a on the way.
            for i in range(n):
                ui, vi, ai = work[U, wo + i], work[V, wo + i], work[A, wo + i]
                work[Y, wo + i] = a1 * ui + a4 * vi + a5 * ai
                work[UP, wo + i] = ui + dt * vi + (0.5 * dt * dt) * ai
            for i in range(n):
                ky = 0.0
                for p in range(K_ptr[po + i], K_ptr[po + i + 1]):
                    ky += K_val[ko + p] * work[Y, wo + K_idx[ko + p]]
                work[H, wo + i] = mass[do + i] * (a0 * work[U, wo + i] + a2 * work[V, wo + i] + a3 * work[A, wo + i]
                                                  + alpha * work[Y, wo + i]) + beta * ky
            hp = Mp * (a0 * w + a2 * wd + a3 * wdd) + Cp @ (a1 * w + a4 * wd + a5 * wdd)
            hp[0] += f_s
            wb = Spi @ hp
            z_free = z_p0 + wb[0] - zref[so + k]
            rn, rnew = RN, RN2  # rows of the current and the re-evaluated remainder
            if geometric == 1:  # cable remainder at the Newmark predictor
                _remainder(work, rn, UP, wo, n, co_c, e_lo, e_hi, c_dof, c_d0, c_e0, c_par)
            fc = 0.0
            it = 0
            solves = 0
            converged = 0
            done = 0
            while solves < max_it and done == 0:
                solves += 1
                # ub = S^-1 (h + sum sigma_d g_d - remainder)
                for i in range(n):
                    work[R, wo + i] = work[H, wo + i]
                for d in range(nd):
                    sg = sigma[sgo + d]
                    for q in ti.static(range(6)):
                        g = d_dof[dof_d + d, q]
                        if g >= 0:
                            work[R, wo + g] = work[R, wo + g] + sg * d_g[dof_d + d, q]
                if geometric == 1:
                    for i in range(n):
                        work[R, wo + i] = work[R, wo + i] - work[rn, wo + i]
                _solve(work, R, UB, wo, n, do, po, lo, uo, perm, L_ptr, L_idx, L_val, U_ptr, U_idx, U_val, U_diag)
                fc = _contact(work, wo, di, dj, Ni, Nj, z_free, Ks, cc)
                it = 0
                converged = 0
                while it < max_it and converged == 0:
                    it += 1
                    # Slack-dropper tensions and residuals at u = ub + fc S^-1 N; converged
                    # when every |r_d| <= tol (NaN is not). The tensions are kept: every
                    # dropper's update below uses them (Jacobi, as the twin), not the
                    # tension after the earlier droppers' updates of ub.
                    bad = 0
                    for d in range(nd):
                        Td = d_f[dof_d + d, 0] + d_f[dof_d + d, 1] * _gu(work, wo, ra, rb, fc, Ni, Nj, d_dof, d_g, dof_d + d)
                        tension[sgo + d] = Td
                        if not (ti.abs(ti.min(Td, 0.0) - sigma[sgo + d]) <= tol):
                            bad = 1
                    if bad == 0:
                        converged = 1
                    elif it < max_it:
                        for d in range(nd):
                            Td = tension[sgo + d]
                            r = ti.min(Td, 0.0) - sigma[sgo + d]
                            ds = r
                            if Td < 0.0:
                                ds = r / (1.0 - d_f[dof_d + d, 1] * d_f[dof_d + d, 2])
                            if ds != 0.0:
                                # S^-1 g_d from the slot cache (least recently used slot replaced).
                                slot = -1
                                oldest = 0
                                for q in range(NSLOT):
                                    if slot_d[c, q] == d:
                                        slot = q
                                if slot < 0:
                                    for q in range(NSLOT):
                                        if slot_t[c, q] < slot_t[c, oldest]:
                                            oldest = q
                                    slot = oldest
                                    for i in range(n):
                                        work[R, wo + i] = 0.0
                                    for q in ti.static(range(6)):
                                        g = d_dof[dof_d + d, q]
                                        if g >= 0:
                                            work[R, wo + g] = work[R, wo + g] + d_g[dof_d + d, q]
                                    _solve(work, R, SLOT0 + slot, wo, n, do, po, lo, uo, perm, L_ptr, L_idx, L_val,
                                           U_ptr, U_idx, U_val, U_diag)
                                    slot_d[c, slot] = d
                                slot_t[c, slot] = k
                                for i in range(n):
                                    work[UB, wo + i] = work[UB, wo + i] + ds * work[SLOT0 + slot, wo + i]
                                sigma[sgo + d] = sigma[sgo + d] + ds
                        fc = _contact(work, wo, di, dj, Ni, Nj, z_free, Ks, cc)
                if converged == 0:
                    done = 1
                elif geometric == 0:
                    done = 1
                else:
                    # u = ub + fc S^-1 N; the remainder there; stop when a re-solve would move
                    # u by <= tol_g: estimated DOF by DOF as |rnew - rn|_i / S_ii where S is
                    # mass-dominated, else measured between two solves.
                    for i in range(n):
                        work[UC, wo + i] = work[UB, wo + i] + fc * (Ni * work[ra, wo + i] + Nj * work[rb, wo + i])
                    _remainder(work, rnew, UC, wo, n, co_c, e_lo, e_hi, c_dof, c_d0, c_e0, c_par)
                    est = 0.0
                    if jacobi == 1:
                        for i in range(n):
                            est = ti.max(est, ti.abs(work[rnew, wo + i] - work[rn, wo + i]) / S_diag[do + i])
                    else:  # stiffness-dominated S: the change between two actual solves
                        for i in range(n):
                            est = ti.max(est, ti.abs(work[UC, wo + i] - work[UL, wo + i]))
                            work[UL, wo + i] = work[UC, wo + i]
                    if est <= tol_g and (jacobi == 1 or solves > 1):
                        done = 1
                    else:
                        tmp_r = rn
                        rn = rnew
                        rnew = tmp_r
            if converged == 1 and done == 0:
                code, fail_step = NOT_CONVERGED_GEOMETRIC, k
            if converged == 0:
                code, fail_step = NOT_CONVERGED, k
            elif code == OK:
                # u = ub + fc S^-1 N, the Newmark update and the divergence checks, one pass.
                non_finite, too_large = 0, 0
                if fc != fc:
                    non_finite = 1
                for i in range(n):
                    x = work[UB, wo + i] + fc * (Ni * work[ra, wo + i] + Nj * work[rb, wo + i])
                    if x != x or ti.abs(x) > 1.0e308:
                        non_finite = 1
                    elif ti.abs(x) > max_u:
                        too_large = 1
                    a_new = a0 * (x - work[U, wo + i]) - a2 * work[V, wo + i] - a3 * work[A, wo + i]
                    work[V, wo + i] = work[V, wo + i] + dt * ((1.0 - gam) * work[A, wo + i] + gam * a_new)
                    work[A, wo + i] = a_new
                    work[U, wo + i] = x
                if non_finite == 1:
                    code, fail_step = NON_FINITE, k
                elif too_large == 1:
                    code, fail_step = TOO_LARGE, k
                else:
                    w_new = wb - fc * ti.Vector([Spi[i, 0] for i in ti.static(range(NP))])
                    wdd_new = a0 * (w_new - w) - a2 * wd - a3 * wdd
                    wd = wd + dt * ((1.0 - gam) * wdd + gam * wdd_new)
                    w = w_new
                    wdd = wdd_new
                    n_slack = 0
                    for d in range(nd):
                        if sigma[sgo + d] < 0.0:
                            n_slack += 1
                    out_f[0, so + k] = fc
                    out_f[1, so + k] = w[0]
                    out_f[2, so + k] = Ni * _at(work, U, wo, di) + Nj * _at(work, U, wo, dj)
                    out_i[0, so + k] = solves
                    out_i[1, so + k] = n_slack
                    for q in range(nsa):
                        sa_max[csao + q] = ti.max(sa_max[csao + q], _at(work, U, wo, sa_dof[sao + q]))
        status[c, 0] = code
        status[c, 1] = fail_step
        for i in ti.static(range(NP)):
            carry_f[c, i] = w[i]
            carry_f[c, NP + i] = wd[i]
            carry_f[c, 2 * NP + i] = wdd[i]
        carry_i[c, 0], carry_i[c, 1] = za_dof, zb_dof
        carry_i[c, 2], carry_i[c, 3] = ra, rb


# The kernel's array parameters are the layout's fields, in order (no list kept by hand).
if list(inspect.signature(_run).parameters)[3:] != PackedBatch.field_names():
    raise RuntimeError("kernels.newmark_batch._run and kernels.layout.PackedBatch disagree on the arrays")

# The time loop runs in chunks of launches of about this wall time, so that the Python side
# gets control back often (a signal handler runs between launches: Ctrl-C stops a run
# within about a second). benchmarks/chunking.py, 4 cases on this 2-core machine: 1 s
# chunks cost +0.6 % and +10 % (medians of two runs) against one launch, 0.2 s chunks
# +22 % and +23 %, though a launch itself costs under 1 ms.
CHUNK_TARGET_S = 1.0
FIRST_CHUNK_STEPS = 32


def run_packed(arrays: PackedBatch, arch: str = "cpu", chunk_steps: int | None = None) -> int:
    """Launch the kernel on packed arrays (outputs written in place), the time loop in
    chunks: ``chunk_steps`` steps per launch, or (None) sized to `CHUNK_TARGET_S` from the
    measured rate (on CUDA, None means one launch). Every chunk continues exactly where the last one stopped (the state that
    lives in registers goes through ``carry_f``/``carry_i``), so the results are bitwise
    those of one launch. Returns the number of launches."""
    runtime.init(arch)
    n_cases = len(arrays["case_i"])
    if n_cases == 0:
        return 0
    n_max = int(arrays["case_i"][:, C_STEPS].max())
    if arch == "cuda" and chunk_steps is None:
        # numpy arguments are copied to the device and back at every launch: one launch
        # there until the arrays live on the device (a signal then waits for the batch).
        chunk_steps = n_max
    args = arrays.kernel_args()
    k, launches = 1, 0
    size = chunk_steps or FIRST_CHUNK_STEPS
    while k <= n_max:
        t0 = time.perf_counter()
        end = min(n_max, k + size - 1)
        _run(k, end, n_cases, *args)
        ti.sync()
        launches += 1
        if chunk_steps is None:  # aim the next launch at CHUNK_TARGET_S (at most 4x longer)
            rate = (end - k + 1) / max(time.perf_counter() - t0, 1e-6)
            size = int(min(4 * size, max(1, rate * CHUNK_TARGET_S)))
        k = end + 1
    return launches


def run_batch(prepared, arch: str = "cpu", chunk_steps: int | None = None) -> list[tuple]:
    """Run a batch of `sweep.dynamics.linearised.PreparedCase`; per case ``(status code,
    failing step, histories)``, histories None for a failed case, else a dict of the
    (n_t,) arrays ``contact_force_N``, ``head_displacement_m``, ``contact_wire_uplift_m``,
    ``solves``, ``slack_droppers`` (step 0 left for the caller: the start-up) and the
    (n_sa,) ``steady_arm_max_uplift_m``."""
    arrays = pack(prepared)
    run_packed(arrays, arch, chunk_steps)
    res = []
    for c, pc in enumerate(prepared):
        code, step = (int(v) for v in arrays["status"][c])
        if code != OK:
            res.append((code, step, None))
            continue
        so, n_t = arrays["case_i"][c, C_STEP_OFF], pc.n_steps + 1
        fc, w, zc = (arrays["out_f"][r, so: so + n_t].copy() for r in range(3))
        its, slack = (arrays["out_i"][r, so: so + n_t].astype(np.int64) for r in range(2))
        a0 = arrays["case_i"][c, C_SA]
        sa = arrays["sa_max"][a0: a0 + len(pc.cat.sa_dof)].copy()
        res.append((OK, 0, {"contact_force_N": fc, "head_displacement_m": w, "contact_wire_uplift_m": zc,
                            "solves": its, "slack_droppers": slack, "steady_arm_max_uplift_m": sa}))
    return res
