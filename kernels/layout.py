"""The data layout of a batch for `kernels.newmark_batch`: row and column names (units in
the names), and `pack`, which turns `sweep.dynamics.linearised.PreparedCase` objects into
a `PackedBatch`: flat arrays with per-system and per-case offsets. The field order of
`PackedBatch` is the kernel's signature (the kernel module checks it at import).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from sweep.dynamics.types import MAX_PANTOGRAPH_MASSES

# Work vectors of a case (rows of `work`): displacement, velocity, acceleration from the
# static state; Newmark right-hand side; scratch; ub; S^-1 e of the two contact-wire nodes;
# ...; cable remainders; last solve; predictor; y.
U, V, A, H, R, UB, ZA, ZB, T, RN, UC, RN2, UL, UP, Y = range(15)
SLOT0, NSLOT = 15, 8  # rows 15..22: S^-1 g_d of recently slack droppers
N_ROWS = SLOT0 + NSLOT
# Per-system integer table columns (sys_i): DOFs, offsets into the flat arrays, counts,
# whether the geometric iteration may use the Jacobi estimate.
S_N, S_DOF, S_PTR, S_L, S_U, S_K, S_D, S_ND, S_CW, S_SA, S_NSA, S_C, S_JAC = range(13)
# Per-case integer table columns (case_i): its system, steps, offsets, the solve budget per
# step, geometric nonlinearity on.
C_SYS, C_STEPS, C_STEP_OFF, C_WORK, C_SIG, C_SA, C_MAX_SOLVES, C_GEOM = range(8)
# Per-case float table columns (case_f): Newmark coefficients a0..a5 (1/s^2, 1/s, ...),
# time step (s), gamma, contact stiffness (N/m), slack tolerance (N), divergence limit (m),
# static contact force (N), head reference height (m), geometric tolerance (m).
(F_A0, F_A1, F_A2, F_A3, F_A4, F_A5, F_DT_S, F_GAMMA, F_KS_N_M, F_SLACK_TOL_N, F_MAX_U_M, F_STATIC_FORCE_N, F_ZP0_M,
 F_GEOM_TOL_M) = range(14)
NP = MAX_PANTOGRAPH_MASSES  # pantograph masses (padded)


@dataclass(frozen=True)
class PackedBatch:
    """The kernel's arrays, in the order of its parameters (after ``k_begin, k_end,
    n_cases``). Outputs and loop state are written in place: ``work``, ``sigma``,
    ``tension``, ``slot_d``/``slot_t``, ``out_f`` (force, head, wire uplift per step),
    ``out_i`` (solves, slack droppers per step), ``sa_max``, ``status`` (code, failing step),
    ``carry_f``/``carry_i`` (register state between time chunks)."""

    sys_i: np.ndarray
    sys_f: np.ndarray
    case_i: np.ndarray
    case_f: np.ndarray
    pant: np.ndarray
    perm: np.ndarray
    mass: np.ndarray
    L_ptr: np.ndarray
    L_idx: np.ndarray
    L_val: np.ndarray
    U_ptr: np.ndarray
    U_idx: np.ndarray
    U_val: np.ndarray
    U_diag: np.ndarray
    S_diag: np.ndarray
    K_ptr: np.ndarray
    K_idx: np.ndarray
    K_val: np.ndarray
    d_dof: np.ndarray
    d_g: np.ndarray
    d_f: np.ndarray
    c_dof: np.ndarray
    c_d0: np.ndarray
    c_e0: np.ndarray
    c_par: np.ndarray
    cw_dof: np.ndarray
    sa_dof: np.ndarray
    elem: np.ndarray
    c_lo: np.ndarray
    c_hi: np.ndarray
    Nj_s: np.ndarray
    zref: np.ndarray
    work: np.ndarray
    sigma: np.ndarray
    tension: np.ndarray
    slot_d: np.ndarray
    slot_t: np.ndarray
    out_f: np.ndarray
    out_i: np.ndarray
    sa_max: np.ndarray
    status: np.ndarray
    carry_f: np.ndarray
    carry_i: np.ndarray

    @classmethod
    def field_names(cls) -> list[str]:
        return [f.name for f in fields(cls)]

    def kernel_args(self) -> list[np.ndarray]:
        return [getattr(self, n) for n in self.field_names()]

    def __getitem__(self, name: str) -> np.ndarray:
        return getattr(self, name)

    @property
    def n_cases(self) -> int:
        return len(self.case_i)


def pack(prepared) -> PackedBatch:
    """Flat arrays of a batch of `PreparedCase` (systems shared by identity)."""
    sys_of: dict[int, int] = {}
    cats = []
    for pc in prepared:
        if id(pc.cat) not in sys_of:
            sys_of[id(pc.cat)] = len(cats)
            cats.append(pc.cat)
    fa = [c.factor_arrays() for c in cats]
    sys_i = np.zeros((len(cats), S_JAC + 1), np.int32)
    sys_f = np.zeros((len(cats), 2))
    offs = dict(dof=0, ptr=0, L=0, U=0, K=0, d=0, cw=0, sa=0, c=0)
    for s, (cat, f) in enumerate(zip(cats, fa)):
        sys_i[s] = (cat.n, offs["dof"], offs["ptr"], offs["L"], offs["U"], offs["K"], offs["d"],
                    len(cat.dropper_T0_N), offs["cw"], offs["sa"], len(cat.sa_dof), offs["c"], int(cat.jacobi_estimate))
        sys_f[s] = (cat.alpha_1_s, cat.beta_s)
        offs["dof"] += cat.n
        offs["ptr"] += cat.n + 1
        offs["L"] += len(f["L_val"])
        offs["U"] += len(f["U_val"])
        offs["K"] += cat.K_damp.nnz
        offs["d"] += len(cat.dropper_T0_N)
        offs["cw"] += len(cat.cw_dof)
        offs["sa"] += len(cat.sa_dof)
        offs["c"] += len(cat.cable_dof)
    cat_ = lambda key: np.concatenate([f[key] for f in fa])  # noqa: E731
    out = dict(
        sys_i=sys_i, sys_f=sys_f,
        perm=cat_("perm").astype(np.int32), mass=np.concatenate([c.mass_kg for c in cats]),
        L_ptr=cat_("L_ptr").astype(np.int32), L_idx=cat_("L_idx").astype(np.int32), L_val=cat_("L_val"),
        U_ptr=cat_("U_ptr").astype(np.int32), U_idx=cat_("U_idx").astype(np.int32), U_val=cat_("U_val"),
        U_diag=cat_("U_diag"), S_diag=np.concatenate([c.S_diag for c in cats]),
        K_ptr=np.concatenate([c.K_damp.indptr for c in cats]).astype(np.int32),  # Rayleigh stiffness
        K_idx=np.concatenate([c.K_damp.indices for c in cats]).astype(np.int32),
        K_val=np.concatenate([c.K_damp.data for c in cats]).astype(float),
        d_dof=np.concatenate([c.dropper_dof for c in cats]).astype(np.int32).reshape(-1, 6),
        d_g=np.concatenate([c.dropper_g for c in cats]).reshape(-1, 6),
        d_f=np.concatenate([np.stack([c.dropper_T0_N, c.dropper_k_N_m, c.dropper_c_m_N], 1) for c in cats]).reshape(-1, 3),
        c_dof=np.concatenate([c.cable_dof for c in cats]).astype(np.int32).reshape(-1, 6),
        c_d0=np.concatenate([c.cable_d0_m for c in cats]).reshape(-1, 3),
        c_e0=np.concatenate([c.cable_e0 for c in cats]).reshape(-1, 3),
        c_par=np.concatenate([c.cable_par for c in cats]).reshape(-1, 3),
        cw_dof=np.concatenate([c.cw_dof for c in cats]).astype(np.int32),
        sa_dof=np.concatenate([c.sa_dof for c in cats]).astype(np.int32),
    )
    nc = len(prepared)
    case_i = np.zeros((nc, 8), np.int32)
    case_f = np.zeros((nc, 14))
    pant = np.zeros((nc, NP + 2 * NP * NP))
    so = wo = sgo = sao = 0
    for c, pc in enumerate(prepared):
        cat, st, co = pc.cat, pc.settings, pc.cat.coefficients
        case_i[c] = (sys_of[id(cat)], pc.n_steps, so, wo, sgo, sao, st.newton.max_iterations,
                     int(st.geometric_nonlinearity))
        case_f[c] = (co.a0, co.a1, co.a2, co.a3, co.a4, co.a5, co.dt, co.gamma, st.contact_stiffness_N_m,
                     st.slack_tolerance_N, st.max_displacement_m, pc.f_static_N, pc.z_p0_m,
                     st.geometric_tolerance_m)
        m = len(pc.Mp)
        Cp = np.zeros((NP, NP))
        Si = np.zeros((NP, NP))
        Cp[:m, :m], Si[:m, :m] = pc.Cp, pc.Sp_inv
        pant[c, :m] = pc.Mp
        pant[c, NP: NP + NP * NP] = Cp.ravel()
        pant[c, NP + NP * NP:] = Si.ravel()
        so += pc.n_steps + 1
        wo += cat.n
        sgo += len(cat.dropper_T0_N)
        sao += len(cat.sa_dof)
    work = np.zeros((N_ROWS, wo))
    sigma = np.zeros(sgo)
    sa_max = np.zeros(sao)
    for c, pc in enumerate(prepared):
        w0, g0, a0 = case_i[c, C_WORK], case_i[c, C_SIG], case_i[c, C_SA]
        work[U, w0: w0 + pc.cat.n] = pc.u0
        sigma[g0: g0 + len(pc.sigma0)] = pc.sigma0
        sa_max[a0: a0 + len(pc.cat.sa_dof)] = pc.initial_sa_uplift_m
    out.update(
        case_i=case_i, case_f=case_f, pant=pant,
        elem=np.concatenate([pc.element for pc in prepared]).astype(np.int32),
        c_lo=np.concatenate([pc.c_lo for pc in prepared]).astype(np.int32),
        c_hi=np.concatenate([pc.c_hi for pc in prepared]).astype(np.int32),
        Nj_s=np.concatenate([pc.N_j for pc in prepared]),
        zref=np.concatenate([pc.zref_m for pc in prepared]),
        work=work, sigma=sigma, tension=np.zeros(sgo), slot_d=np.full((nc, NSLOT), -1, np.int32), slot_t=np.full((nc, NSLOT), -1, np.int32),
        out_f=np.zeros((3, so)), out_i=np.zeros((2, so), np.int32),
        sa_max=sa_max, status=np.zeros((nc, 2), np.int32),
        carry_f=np.zeros((nc, 3 * NP)), carry_i=np.zeros((nc, 4), np.int32),
    )
    return PackedBatch(**out)
