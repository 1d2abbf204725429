"""The linearised catenary model of the batched kernels (cheaper than the reference).

What changes against `sweep.dynamics.reference` (which the tests compare it with)
    * the cables: their internal force is ``K_c u`` with ``K_c`` the analytic cable
      tangent at ``u = 0`` (of the 3D static state), plus the second-order part of each
      element's equivalent bar (`cable_remainder`), which is what an uplift of 5-10 cm
      changes (without it the contact force differed from the reference by ~1 % RMS of
      sigma, with it 0.3 %: docs/convergence_kernel.md). The remainder goes to the
      right-hand side and is iterated with full solves (`sweep.dynamics.twin`);
    * droppers stay nonlinear where it matters: tension-only. A dropper acts along its
      static direction with its axial stiffness, ``T = T0 + k g.u`` (``g = dL/dx``); the
      geometric term ``T0/L`` of its tangent (~50 N/m against k ~ 1e6 N/m) is left out.
      A slack one (``T <= 0``) carries nothing: ``S`` keeps every dropper and the
      difference is a pseudo-force ``sigma g`` on the right-hand side (``sigma = min(T, 0)``),
      found at every step by a Newton iteration on ``sigma`` with the diagonal compliance
      ``c_d = g^T S^-1 g`` of each dropper (precomputed) and ``S^-1 g`` cached per
      dropper, so an iteration costs vector updates, not a solve;
    * in-plane: only the x and z increments are unknowns. The static state keeps its
      stagger (the tangents are those of the 3D state), but the lateral increments, which
      vertical loads excite only through the stagger angle (~0.3 m / 25 m), are held;
    * the contact is exact for the linear system: the head couples to the two contact-wire
      nodes under it through a rank-one (Schur) update, with ``S^-1 e_i`` cached per node.

Because ``S = K + c_m M + c_c C`` is constant, it is factorised once per system (sparse LU
in symmetric mode, SuperLU's minimum-degree ordering): each step costs a triangular solve
pair per geometric iteration (1.4 on average at the defaults), plus one per new
contact-wire node reached and one per dropper that first goes slack.

Everything here is plain numpy/scipy and builds the arrays both the numpy twin
(`sweep.dynamics.twin`) and the Taichi kernels (`kernels.newmark_batch`) consume.
Boundary conditions, mass lumping, Rayleigh damping, steady arms and the start-up are as in
the reference solver (see its docstring).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from sweep.dynamics.newmark import NewmarkScheme
from sweep.dynamics.common import dynamic_free_mask, lumped_mass_kg
from sweep.dynamics.types import DynamicsSettings
from sweep.elements import cable, truss
from sweep.errors import ConvergenceError
from sweep.statics.assembly import chords
from sweep.statics.tcud import StaticState


JACOBI_MASS_SHARE = 0.25  # 1 ms steps: >= 0.45 (dropper nodes); 20 ms: 0.003


@dataclass(frozen=True)
class NewmarkCoefficients:
    """``S = K + c_m M + c_c C``; ``h = M (a0 u + a2 v + a3 a) + C (a1 u + a4 v + a5 a)``."""

    dt: float
    gamma: float
    a0: float
    a1: float
    a2: float
    a3: float
    a4: float
    a5: float

    @classmethod
    def of(cls, dt: float, scheme: NewmarkScheme = NewmarkScheme()) -> "NewmarkCoefficients":
        b, g = scheme.beta, scheme.gamma
        return cls(dt, g, 1 / (b * dt * dt), g / (b * dt), 1 / (b * dt), 0.5 / b - 1, g / b - 1,
                   dt * (0.5 * g / b - 1))


@dataclass
class LinearCatenary:
    """The catenary part of one linearised system (shared by every case on it).

    n : free DOFs (`common.dynamic_free_mask` order); mass_kg : (n,)
    K : (n, n) CSR, cable tangents + taut droppers + steady-arm springs at the static state
    K_damp : the same without the droppers; alpha_1_s, beta_s : Rayleigh
    ``C = alpha M + beta K_damp`` (as `sweep.dynamics.reference`)
    lu : SuperLU of ``S`` (symmetric mode: ``perm_r == perm_c``)
    dropper_dof : (m, 6) free-DOF numbers (MW node xyz, CW node xyz), -1 held
    dropper_g : (m, 6) ``dL/dx`` at the static state; dropper_T0_N, dropper_k_N_m : static
    tension and axial stiffness; dropper_c_m_N : (m,) ``g^T S^-1 g``
    cw_x_m : (k,) contact-wire reference chainages; cw_z_m : (k,) static heights;
    cw_dof : (k,) free-DOF number of each CW node's z (-1 held)
    sa_x_m, sa_dof : steady arms; dof_of : (3 n_nodes,) node*3+axis -> free DOF or -1
    cable_dof : (m_c, 6) free DOFs of every cable element; cable_d0_m : (m_c, 3) static
    chords; cable_e0 : (m_c, 3) their unit vectors; cable_par : (m_c, 3)
    ``(EA/l0, l0, T_bar/L0)`` of the equivalent bar; cable_x_m : (m_c,) mid-chainages, by
    which the cable elements are sorted (the remainder's window is an index range)
    (`cable_remainder`); S_diag : (n,) diagonal of ``S``
    jacobi_estimate : ``S`` is dominated by its mass part at every vertical DOF (at least
        `JACOBI_MASS_SHARE` of the diagonal), so ``|r_i| / S_ii`` estimates what a
        right-hand-side change ``r`` does (short time steps); otherwise the geometric
        iteration checks the displacement change of an actual re-solve
    """

    state: StaticState
    n: int
    mass_kg: np.ndarray
    K: sp.csr_matrix
    K_damp: sp.csr_matrix
    alpha_1_s: float
    beta_s: float
    coefficients: NewmarkCoefficients
    lu: object
    dropper_dof: np.ndarray
    dropper_g: np.ndarray
    dropper_T0_N: np.ndarray
    dropper_k_N_m: np.ndarray
    dropper_c_m_N: np.ndarray
    cw_x_m: np.ndarray
    cw_z_m: np.ndarray
    cw_dof: np.ndarray
    sa_x_m: np.ndarray
    sa_dof: np.ndarray
    dof_of: np.ndarray
    cable_dof: np.ndarray
    cable_d0_m: np.ndarray
    cable_e0: np.ndarray
    cable_par: np.ndarray
    cable_x_m: np.ndarray
    S_diag: np.ndarray
    jacobi_estimate: bool

    def solve(self, b: np.ndarray) -> np.ndarray:
        return self.lu.solve(b)

    def static_lu(self):
        """LU of ``K`` (the static start-up of every case on this system), made once."""
        if getattr(self, "_static_lu", None) is None:
            self._static_lu = spla.splu(self.K.tocsc())
        return self._static_lu

    def factor_arrays(self) -> dict[str, np.ndarray]:
        """CSR arrays of the LU factors for the kernels: ``S = P^T L U P`` with
        ``(P b)[perm[i]] = b[i]``, L unit lower (strict part stored), U upper (diagonal
        apart); ``x[i] = w[perm[i]]``. Made once (do not modify the arrays)."""
        if getattr(self, "_factor_arrays", None) is not None:
            return self._factor_arrays
        L = sp.tril(self.lu.L, k=-1).tocsr()
        U = self.lu.U.tocsr()
        Ud = U.diagonal().copy()
        U = sp.triu(U, k=1).tocsr()
        for A in (L, U):
            A.sort_indices()
        self._factor_arrays = {
            "perm": self.lu.perm_r.astype(np.int32),
            "L_ptr": L.indptr.astype(np.int64), "L_idx": L.indices.astype(np.int32), "L_val": L.data.astype(float),
            "U_ptr": U.indptr.astype(np.int64), "U_idx": U.indices.astype(np.int32), "U_val": U.data.astype(float),
            "U_diag": Ud,
        }
        return self._factor_arrays


def system_key(settings: DynamicsSettings, scheme: NewmarkScheme = NewmarkScheme()) -> tuple:
    """The settings ``S`` depends on: cases on one static state with equal keys share it."""
    return (settings.time_step_s, settings.rayleigh_alpha_1_s, settings.rayleigh_beta_s,
            settings.steady_arm_stiffness_N_m, scheme.beta, scheme.gamma)


def build_linear_catenary(state: StaticState, settings: DynamicsSettings,
                          scheme: NewmarkScheme = NewmarkScheme()) -> LinearCatenary:
    """Linearise, assemble and factorise the catenary of ``state`` for ``settings``."""
    mesh = state.mesh
    X = state.X_m
    free = dynamic_free_mask(state)
    free[:, 1] = False  # in-plane model: lateral increments held (see the module docstring)
    free_idx = np.flatnonzero(free.ravel())
    n = len(free_idx)
    dof_of = -np.ones(3 * mesh.n_nodes, dtype=np.int64)
    dof_of[free_idx] = np.arange(n)

    def el_dofs(nodes):
        g = np.concatenate([3 * nodes[:, :1] + np.arange(3), 3 * nodes[:, 1:] + np.arange(3)], axis=1)
        return dof_of[g]

    # Cable tangents at the static forces; droppers along their static direction, axial
    # stiffness only (released droppers are out of the model).
    K6c, _ = cable.tangent(state.forces.cable_f_i, state.l0_cable_m, mesh.cable_weight_N_m, mesh.cable_EA_N)
    on = ~state.dropper_released
    dn = mesh.dropper_nodes[on]
    d = chords(dn, X)
    l0_d = state.l0_dropper_m[on]
    T0, L, e, active = truss.axial_force(np.zeros_like(d), d, l0_d, mesh.dropper_EA_N[on], mesh.dropper_k_N_m[on], True)
    if not np.all(active):
        raise ConvergenceError("a dropper is slack in the static state: the linearised model needs taut droppers")
    k_ax = mesh.dropper_EA_N[on] / l0_d + mesh.dropper_k_N_m[on]  # dT/dL, as in `truss.axial_force`
    g6 = np.concatenate([-e, e], axis=1)  # dL/d(x_mw, x_cw)
    K6d = k_ax[:, None, None] * g6[:, :, None] * g6[:, None, :]

    def assemble(blocks, diag_dof, diag_val) -> sp.csr_matrix:
        rows, cols, vals = [diag_dof], [diag_dof], [diag_val]
        for dofs, K6 in blocks:
            r = np.broadcast_to(dofs[:, :, None], K6.shape)
            c = np.broadcast_to(dofs[:, None, :], K6.shape)
            ok = (r >= 0) & (c >= 0)
            rows.append(r[ok])
            cols.append(c[ok])
            vals.append(K6[ok])
        A = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
        A.sum_duplicates()
        A.sort_indices()
        return A

    sa_dof = dof_of[3 * mesh.steady_arm_nodes + 2]
    k_sa = np.full(len(sa_dof), settings.steady_arm_stiffness_N_m)
    cables = (el_dofs(mesh.cable_nodes), K6c)
    K = assemble([cables, (el_dofs(dn), K6d)], sa_dof, k_sa)
    # Rayleigh stiffness without the droppers, as in the reference solver (a slack dropper
    # must not damp).
    K_damp = assemble([cables], sa_dof, k_sa)

    mass = np.repeat(lumped_mass_kg(state), 3)[free_idx]
    co = NewmarkCoefficients.of(settings.time_step_s, scheme)
    a, b = settings.rayleigh_alpha_1_s, settings.rayleigh_beta_s
    S = (K + co.a1 * b * K_damp + sp.diags(mass * (co.a0 + co.a1 * a))).tocsc()
    lu = spla.splu(S, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options=dict(SymmetricMode=True))
    if not np.array_equal(lu.perm_r, lu.perm_c):  # the kernels' solve assumes one permutation
        raise ConvergenceError("sparse LU pivoted off the diagonal: the Newmark matrix is not positive definite")

    # Diagonal compliance of every dropper (its own Newton scaling for slackening).
    ddof = el_dofs(dn)
    G = np.zeros((n, len(dn)))
    for j in range(len(dn)):
        ok = ddof[j] >= 0
        G[ddof[j][ok], j] = g6[j][ok]
    c_d = np.einsum("ij,ij->j", G, lu.solve(G)) if len(dn) else np.zeros(0)

    zdof = dof_of[2::3]
    zdof = zdof[zdof >= 0]
    mass_part = mass * (co.a0 + co.a1 * a)
    jacobi = bool(np.min(mass_part[zdof] / S.diagonal()[zdof]) >= JACOBI_MASS_SHARE) if len(zdof) else False

    cw, _ = state.contact_wire_nodes()
    d0 = chords(mesh.cable_nodes, X)
    L0 = np.linalg.norm(d0, axis=1)
    k_bar = mesh.cable_EA_N / state.l0_cable_m
    T_bar = k_bar * (L0 - state.l0_cable_m)
    x_mid = 0.5 * (X[mesh.cable_nodes[:, 0], 0] + X[mesh.cable_nodes[:, 1], 0])
    order = np.argsort(x_mid, kind="stable")
    par = np.stack([k_bar, state.l0_cable_m, T_bar / L0], 1)
    return LinearCatenary(
        state=state, n=n, mass_kg=mass, K=K, K_damp=K_damp, alpha_1_s=a, beta_s=b, coefficients=co, lu=lu,
        dropper_dof=ddof, dropper_g=g6, dropper_T0_N=T0, dropper_k_N_m=k_ax, dropper_c_m_N=c_d,
        cw_x_m=X[cw, 0].copy(), cw_z_m=X[cw, 2].copy(), cw_dof=dof_of[3 * cw + 2],
        sa_x_m=X[mesh.steady_arm_nodes, 0].copy(), sa_dof=sa_dof, dof_of=dof_of,
        cable_dof=el_dofs(mesh.cable_nodes)[order], cable_d0_m=d0[order], cable_e0=(d0 / L0[:, None])[order],
        cable_par=par[order], cable_x_m=x_mid[order],
        S_diag=S.diagonal().copy(), jacobi_estimate=jacobi,
    )


def cable_remainder(cat: LinearCatenary, u: np.ndarray, lo: int = 0, hi: int | None = None) -> np.ndarray:
    """(n,) second-order part of the cables' internal force at ``u``, from each element's
    equivalent straight elastic bar (the chord, ``T = EA/l0 (L - l0)``):
    ``f(d0 + du) - f(d0) - K_bar du`` at its second node, minus that at its first.

    The linear model's cable forces are ``K_c u``; this adds what the large rotations and
    stretch of an uplifted wire change beyond that (the wire stiffening under a 5-8 cm
    uplift). Using the bar rather than the analytic element for the second-order part only
    is what keeps it cheap: a 0.25 m contact-wire element sags 3 um, a 10 m messenger
    element 6 mm, against uplifts of centimetres. Only the elements ``lo:hi`` (in
    `cable_x_m` order) count: the window around the head (`remainder_window`)."""
    sl = slice(lo, hi)
    dof = cat.cable_dof[sl]
    uu = np.where(dof >= 0, u[np.maximum(dof, 0)], 0.0)
    dd = uu[:, 3:] - uu[:, :3]
    k, l0, t0 = cat.cable_par[sl, 0], cat.cable_par[sl, 1], cat.cable_par[sl, 2]
    d0 = cat.cable_d0_m[sl]
    d = d0 + dd
    L = np.sqrt(np.einsum("ni,ni->n", d, d))
    e0 = cat.cable_e0[sl]
    ed = np.einsum("ni,ni->n", e0, dd)
    # f(d) = k (L - l0) d / L ; f(d0) = t0 d0 ; K_bar dd = k ed e0 + t0 (dd - ed e0)
    r = (k * (L - l0) / L)[:, None] * d - t0[:, None] * d0 - k[:, None] * ed[:, None] * e0 \
        - t0[:, None] * (dd - ed[:, None] * e0)
    out = np.zeros(cat.n)
    for q in range(3):
        ok = dof[:, 3 + q] >= 0
        np.add.at(out, dof[ok, 3 + q], r[ok, q])
        ok = dof[:, q] >= 0
        np.add.at(out, dof[ok, q], -r[ok, q])
    return out


def remainder_window(cat: LinearCatenary, x_m: np.ndarray, half_width_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Per chainage of the head, the index range ``lo:hi`` of the cable elements whose
    mid-chainage lies within ``half_width_m`` of it (``inf``: all of them)."""
    if not half_width_m > 0:  # NaN too
        raise ValueError(f"geometric_window_m must be > 0 (m) or inf, got {half_width_m}")
    if not np.isfinite(half_width_m):
        m = len(cat.cable_x_m)
        return np.zeros(len(x_m), np.int32), np.full(len(x_m), m, np.int32)
    lo = np.searchsorted(cat.cable_x_m, x_m - half_width_m, side="left")
    hi = np.searchsorted(cat.cable_x_m, x_m + half_width_m, side="right")
    return lo.astype(np.int32), hi.astype(np.int32)
