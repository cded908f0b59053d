"""Relaxed consistent tangent of disk RVEs from their own stiffness matrix
(``../shared/TANGENT.md``; Agnolin & Roux 2007, Maloney & Lemaître 2006).

A relaxed RVE at equilibrium answers a small macro strain ``ε`` (the cell goes from
``h`` to ``(I + ε) h``) by grain translations ``u`` and rotations ``θ`` that keep every
grain in equilibrium. Linearising the contact law of ``integrate.compute_forces``:

* branch ``l = x_j - x_i`` (periodic image), ``dl = ε l + u_j - u_i``; ``d = |l|``,
  ``n = l / d``, ``t = e_z x n``; contact arms ``a_i = r_i - δ/2``, ``a_j = r_j - δ/2``;
* normal force ``fn = kn δ``: ``dfn = -kn n·dl``;
* tangential force ``fs`` along ``t``: sticking ``dfs = -kt (t·dl - a_i dθ_i - a_j dθ_j)``
  (slip of the contact points); sliding ``fs = s μ fn`` (``s = sign fs``, it stays on the
  cone): ``dfs = s μ dfn``; open contacts carry nothing;
* force on j from i ``F = fn n + fs t``; ``dF = dfn n + dfs t + γ (fn t - fs n)(t·dl)/d``
  (γ = 1: the existing force turns with the branch, ``dn = t (t·dl)/d``);
* torques ``τ_i = -a_i fs``, ``τ_j = -a_j fs``: ``dτ = -a dfs - γ fs (n·dl)/2`` (the arm
  shortens with the overlap);
* Love stress ``σ = -(1/V) Σ F ⊗ l``: ``dσ = -(1/V) Σ (dF ⊗ l + γ F ⊗ dl) - γ σ tr ε``.

With ``H = -∂f/∂q`` (grain forces and torques ``f`` over grain dofs ``q``),
``Ξ = ∂f/∂ε``, ``S_q = ∂σ/∂q`` and ``S_ε = ∂σ/∂ε``, equilibrium ``H dq = Ξ dε`` gives

    D = S_ε + S_q H⁻¹ Ξ,

which without the geometric terms (γ = 0) and for sticking or frictionless contacts is
the symmetric form ``(D_aff - Ξᵀ H⁻¹ Ξ) / V`` with ``D_aff`` of Eq. 18
(``S_q = -Ξᵀ/V``). The γ terms make ``H`` non-symmetric by ~δ/d.

Singular directions: grains with fewer than two contacts (rattlers) are removed,
recursively, with their contacts (a rattler relaxes to zero force); one grain's
translation is fixed (rigid translation of the periodic packing); rotation dofs without
sticking contacts are dropped; a diagonal ``reg * kn`` (``reg * kn * r_mean^2`` for
rotations) regularises the floppy modes left. The linear solve is an envelope LU on a
reverse Cuthill–McKee order of the grains (``dem_kernel.envelope``).

The strain modes are ``E_0 = e_x⊗e_x``, ``E_1 = e_y⊗e_y`` and
``E_2 = e_x⊗e_y + e_y⊗e_x``; the tangent is returned as ``D_ijkl`` (n, 2, 2, 2, 2) with
minor symmetry in (k, l), like ``RVEBatch.relaxed_tangent`` (the rigid spin of
``grad_du`` only turns the stress).
"""
from __future__ import annotations

import math
from collections import namedtuple

import numba
import numpy as np
from numba import njit, prange

from .envelope import envelope_lu, envelope_solve, rcm_order
from .geometry import branch, contact_disk
from .state import rve_arrays

#: a contact with |fs| >= mu fn (1 - slip_tol) slides (the tolerance of Eq. 18,
#: homogenise.SLIP_TOL). The DEM clips fs to exactly ±mu fn, but fn changes over the last
#: relaxation steps, so a contact that slid sits on the cone only to about the
#: equilibrium tolerance. Measured on the shipped mu = 0.5 packing after a 2e-4 shear
#: (599 contacts): with ftol 1e-4 the margins
#: 1 - |fs|/(mu fn) of the contacts that slid are -1.1e-4..1.8e-4 and the next one is
#: 1.3e-3; with ftol 1e-6 they are -2.3e-6..1.1e-5, next 4.4e-4. 1e-3 separates them at
#: the default ftol; a tighter slip_tol would call contacts that slid sticking.
SLIP_TOL = 1e-3
#: regularisation of floppy modes, relative to kn (kn r_mean^2 for rotations)
REG = 1e-9
_STICK, _SLIDE = 1, 2
#: kn, kt (N/m), mu, slip_tol, geo (1.0: geometric terms, 0.0: none), reg, slide_kt
#: (tangential stiffness kept on sliding contacts, a fraction of kt: 0 for the tangent;
#: the implicit update's Newton uses a little, see dem_kernel.implicit), as floats
TangentLaw = namedtuple("TangentLaw", "kn kt mu slip_tol geo reg slide_kt")
# contact record columns
#: (_GP, _GS: dfs = GP dfs_stick + sign(fs) mu GS dfn; sticking (1, 0), sliding (0, 1), a
#: smoothed cone in between; _GN: 1 touching, 0 a contact the implicit update's Newton
#: treats as opening: dem_kernel.implicit)
_LX, _LY, _NX, _NY, _D, _AI, _AJ, _FN, _FS, _ST, _GP, _GS, _GN = range(13)
REC = 13


@njit(cache=True, error_model="numpy")
def touching_contacts(grains, st, r, a, law, ci, cj, rec):
    """Touching disk contacts of RVE ``r`` into ``ci, cj`` and ``rec`` (m, REC): branch,
    normal, distance, arms, fn, fs, state (1 sticking, 2 sliding) and its linearisation
    weights. Returns m."""
    s, _, rx, pi, pj, ft, h = rve_arrays(grains, st, r)
    kn = law.kn
    mu = law.mu
    slip_tol = law.slip_tol
    m = 0
    for k in range(st.npair[r]):
        i, j, lx, ly = branch(k, pi, pj, s, h)
        delta, nx, ny, rix, riy, rjx, rjy = contact_disk(lx, ly, a * rx[i], a * rx[j])
        if delta <= 0.0:
            continue
        fn = kn * delta
        fs = ft[k]
        ci[m] = i
        cj[m] = j
        r = rec[m]
        r[_LX] = lx
        r[_LY] = ly
        r[_NX] = nx
        r[_NY] = ny
        r[_D] = math.sqrt(lx * lx + ly * ly)
        r[_AI] = a * rx[i] - 0.5 * delta
        r[_AJ] = a * rx[j] - 0.5 * delta
        r[_FN] = fn
        r[_FS] = fs
        stick = abs(fs) < mu * fn * (1.0 - slip_tol)
        r[_ST] = _STICK if stick else _SLIDE
        r[_GP] = 1.0 if stick else 0.0
        r[_GS] = 0.0 if stick else 1.0
        r[_GN] = 1.0
        m += 1
    return m


@njit(cache=True, error_model="numpy")
def prune_rattlers(n, ci, cj, m, alive):
    """Mark grains with fewer than 2 contacts (recursively) dead; returns the number of
    grains left."""
    cnt = np.zeros(n, np.int64)
    for c in range(m):
        cnt[ci[c]] += 1
        cnt[cj[c]] += 1
    stack = np.empty(n, np.int64)
    top = 0
    for p in range(n):
        alive[p] = True
        if cnt[p] < 2:
            alive[p] = False
            stack[top] = p
            top += 1
    while top > 0:
        top -= 1
        p = stack[top]
        for c in range(m):       # rare: a few rattlers per RVE
            q = -1
            if ci[c] == p:
                q = cj[c]
            elif cj[c] == p:
                q = ci[c]
            if q >= 0 and alive[q]:
                cnt[q] -= 1
                if cnt[q] < 2:
                    alive[q] = False
                    stack[top] = q
                    top += 1
    left = 0
    for p in range(n):
        if alive[p]:
            left += 1
    return left


@njit(cache=True, error_model="numpy")
def grain_graph(n, ci, cj, m, alive):
    """CSR adjacency (start, adj) of the alive grains over their contacts."""
    start = np.zeros(n + 1, np.int64)
    for c in range(m):
        if alive[ci[c]] and alive[cj[c]]:
            start[ci[c] + 1] += 1
            start[cj[c] + 1] += 1
    for p in range(n):
        start[p + 1] += start[p]
    fill = start[:n].copy()
    adj = np.empty(start[n], np.int64)
    for c in range(m):
        i = ci[c]
        j = cj[c]
        if alive[i] and alive[j]:
            adj[fill[i]] = j
            fill[i] += 1
            adj[fill[j]] = i
            fill[j] += 1
    return start, adj


@njit(cache=True, error_model="numpy")
def number_dofs(n, ci, cj, rec, m, alive, kt, slide_kt, order, count, dof):
    """Dofs of the grains in ``order[:count]``: (x, y, θ) each, -1 if absent (dead
    grains, the translation of the first grain, rotations without a sticking
    contact, or, with ``slide_kt`` > 0, without any contact). Returns the number of
    dofs."""
    rot = np.zeros(n, np.bool_)
    if kt > 0.0:
        for c in range(m):
            if (rec[c, _ST] == _STICK or slide_kt > 0.0) and alive[ci[c]] and alive[cj[c]]:
                rot[ci[c]] = True
                rot[cj[c]] = True
    dof[:, :] = -1
    nd = 0
    for q in range(count):
        p = order[q]
        if q > 0:                        # the first grain's translation is fixed
            dof[p, 0] = nd
            dof[p, 1] = nd + 1
            nd += 2
        if rot[p]:
            dof[p, 2] = nd
            nd += 1
    return nd


@njit(cache=True, error_model="numpy")
def contact_blocks(r, law, V, Kloc, Xloc, Sq, Se):
    """Local matrices of one contact over (u_i, θ_i, u_j, θ_j): ``Kloc`` (6, 6) = -∂f/∂q,
    ``Xloc`` (6, 3) = ∂f/∂ε, ``Sq`` (4, 6) = ∂σ/∂q and ``Se`` (4, 3) = ∂σ/∂ε (stress
    components xx, xy, yx, yy); see the module docstring."""
    gn = r[_GN]
    kn, kt, mu, geo = law.kn, law.kt, law.mu, law.geo * gn
    lx, ly, nx, ny, d = r[_LX], r[_LY], r[_NX], r[_NY], r[_D]
    ai, aj, fn, fs = r[_AI], r[_AJ], r[_FN], r[_FS]
    tx, ty = -ny, nx
    n_ = (nx, ny)
    t_ = (tx, ty)
    l_ = (lx, ly)
    F = (fn * nx + fs * tx, fn * ny + fs * ty)
    gp, gs = r[_GP], r[_GS]
    G = np.empty((2, 2))                 # dF = G dl + g_i dθ_i + g_j dθ_j
    w = np.empty(2)                      # dfs = w·dl + c_i dθ_i + c_j dθ_j
    sg = 1.0 if fs >= 0.0 else -1.0
    ks = (gp + (1.0 - gp) * law.slide_kt) * kt * gn
    for p in range(2):
        w[p] = -ks * t_[p] - sg * mu * gs * kn * n_[p]
    for p in range(2):
        for q in range(2):
            G[p, q] = -gn * kn * n_[p] * n_[q] + t_[p] * w[q]
            G[p, q] += geo * (fn * t_[p] - fs * n_[p]) * t_[q] / d
    ci_ = ks * ai
    cj_ = ks * aj
    # ∂dl/∂q columns: u_i -> -I, u_j -> +I; dF/dq (2, 6), dfs/dq (6,)
    dF = np.zeros((2, 6))
    dfs = np.zeros(6)
    dl = np.zeros((2, 6))
    for p in range(2):
        dl[p, p] = -1.0
        dl[p, 3 + p] = 1.0
        for q in range(2):
            dF[p, q] = -G[p, q]
            dF[p, 3 + q] = G[p, q]
        dF[p, 2] = t_[p] * ci_
        dF[p, 5] = t_[p] * cj_
    for q in range(2):
        dfs[q] = -w[q]
        dfs[3 + q] = w[q]
    dfs[2] = ci_
    dfs[5] = cj_
    # generalised forces (−F on i, τ_i, +F on j, τ_j)
    for c in range(6):
        ndl = n_[0] * dl[0, c] + n_[1] * dl[1, c]
        for p in range(2):
            Kloc[p, c] = dF[p, c]
            Kloc[3 + p, c] = -dF[p, c]
        Kloc[2, c] = ai * dfs[c] + geo * 0.5 * fs * ndl
        Kloc[5, c] = aj * dfs[c] + geo * 0.5 * fs * ndl
        for p in range(2):
            for q in range(2):
                Sq[2 * p + q, c] = -(dF[p, c] * l_[q] + geo * F[p] * dl[q, c]) / V
    for mode in range(3):
        e0, e1 = (lx, 0.0) if mode == 0 else ((0.0, ly) if mode == 1 else (ly, lx))
        e_ = (e0, e1)
        Ge = (G[0, 0] * e0 + G[0, 1] * e1, G[1, 0] * e0 + G[1, 1] * e1)
        we = w[0] * e0 + w[1] * e1
        ne = nx * e0 + ny * e1
        for p in range(2):
            Xloc[p, mode] = -Ge[p]
            Xloc[3 + p, mode] = Ge[p]
            for q in range(2):
                Se[2 * p + q, mode] = -(Ge[p] * l_[q] + geo * F[p] * e_[q]) / V
        Xloc[2, mode] = -ai * we - geo * 0.5 * fs * ne
        Xloc[5, mode] = -aj * we - geo * 0.5 * fs * ne


@njit(cache=True, error_model="numpy")
def envelope_pattern(ci, cj, m, alive, dof, nd):
    """First column of each row of H's envelope and its half bandwidth."""
    first = np.arange(nd)
    for c in range(m):
        i = ci[c]
        j = cj[c]
        if not (alive[i] and alive[j]):
            continue
        lo = nd
        for e in range(3):
            for g in (dof[i, e], dof[j, e]):
                if 0 <= g < lo:
                    lo = g
        for e in range(3):
            for g in (dof[i, e], dof[j, e]):
                if g >= 0 and lo < first[g]:
                    first[g] = lo
    b = 0
    for g in range(nd):
        b = max(b, g - first[g])
    return first, b


@njit(cache=True, error_model="numpy")
def assemble(contacts, alive, dof, b, law, V, system, D, D_aff):
    """Scatter the blocks of the ``contacts`` (ci, cj, rec, m): H into the band ``A``, Ξ
    into ``X``, S_q into ``Sq`` (``system`` = (A, X, Sq)); S_ε and -γ σ tr ε into ``D``
    (kept contacts) and ``D_aff`` (all contacts)."""
    ci, cj, rec, m = contacts
    A, X, Sq = system
    geo = law.geo
    sig = np.zeros(4)                         # Love stress of the kept contacts
    sig_all = np.zeros(4)                     # ... of all touching contacts
    Kl = np.empty((6, 6))
    Xl = np.empty((6, 3))
    Sql = np.empty((4, 6))
    Sel = np.empty((4, 3))
    loc = np.empty(6, np.int64)
    for c in range(m):
        contact_blocks(rec[c], law, V, Kl, Xl, Sql, Sel)
        i = ci[c]
        j = cj[c]
        live = alive[i] and alive[j]
        F = (rec[c, _FN] * rec[c, _NX] - rec[c, _FS] * rec[c, _NY],
             rec[c, _FN] * rec[c, _NY] + rec[c, _FS] * rec[c, _NX])
        for pq in range(4):
            fl = F[pq // 2] * rec[c, _LX + pq % 2] / V
            sig_all[pq] -= fl
            for mode in range(3):
                D_aff[pq, mode] += Sel[pq, mode]
            if live:
                sig[pq] -= fl
                for mode in range(3):
                    D[pq, mode] += Sel[pq, mode]
        if not live:
            continue
        for e in range(3):
            loc[e] = dof[i, e]
            loc[3 + e] = dof[j, e]
        for r_ in range(6):
            g = loc[r_]
            if g < 0:
                continue
            for mode in range(3):
                X[g, mode] += Xl[r_, mode]
            for pq in range(4):
                Sq[pq, g] += Sql[pq, r_]
            for c_ in range(6):
                g2 = loc[c_]
                if g2 >= 0:
                    A[g, g2 - g + b] += Kl[r_, c_]
    for pq in range(4):       # -σ tr ε of the volume change (modes 0, 1: trace 1)
        for mode in range(2):
            D[pq, mode] -= geo * sig[pq]
            D_aff[pq, mode] -= geo * sig_all[pq]


@njit(cache=True, error_model="numpy")
def contact_system(rx, a, V, law, contacts, D, D_aff):
    """Rattlers, ordering and the assembled system of the touching ``contacts`` (ci, cj,
    rec, m) of an RVE of grains of radii ``a * rx`` and volume ``V``: (A, b, first, X,
    Sq, grains ordered, grains kept, alive (n,), dof (n, 3)); ``D``, ``D_aff`` get S_ε."""
    ci, cj, rec, m = contacts
    n = rx.shape[0]
    kn = law.kn
    alive = np.empty(n, np.bool_)
    kept = prune_rattlers(n, ci, cj, m, alive)
    start, adj = grain_graph(n, ci, cj, m, alive)
    order = np.empty(n, np.int64)
    count = rcm_order(alive, start, adj, order)
    dof = np.empty((n, 3), np.int64)
    nd = number_dofs(n, ci, cj, rec, m, alive, law.kt, law.slide_kt, order, count, dof)
    first, b = envelope_pattern(ci, cj, m, alive, dof, nd)
    A = np.zeros((nd, 2 * b + 1))
    X = np.zeros((nd, 3))
    Sq = np.zeros((4, nd))
    D[:, :] = 0.0
    D_aff[:, :] = 0.0
    assemble(contacts, alive, dof, b, law, V, (A, X, Sq), D, D_aff)
    rmean = 0.0
    for p in range(n):
        rmean += a * rx[p] / n
    for p in range(n):                        # floppy modes: regularisation
        for e in range(3):
            g = dof[p, e]
            if g >= 0:
                A[g, b] += law.reg * kn * (rmean * rmean if e == 2 else 1.0)
    return A, b, first, X, Sq, count, kept, alive, dof


@njit(cache=True, error_model="numpy")
def rve_system(grains, st, r, a, law, D, D_aff):
    """Contacts, rattlers, ordering and the assembled system of disk RVE ``r``:
    (A, b, first, X, Sq, grains ordered, grains kept); ``D``, ``D_aff`` get S_ε."""
    rx = grains.rx[grains.poff[r]:grains.poff[r + 1]]
    h = st.h[r]
    npair = st.npair[r]
    V = (h[0, 0] * h[1, 1] - h[0, 1] * h[1, 0]) * grains.z_p[r]
    ci = np.empty(npair, np.int64)
    cj = np.empty(npair, np.int64)
    rec = np.empty((npair, REC))
    m = touching_contacts(grains, st, r, a, law, ci, cj, rec)
    A, b, first, X, Sq, count, kept, _, _ = contact_system(rx, a, V, law, (ci, cj, rec, m),
                                                           D, D_aff)
    return A, b, first, X, Sq, count, kept


@njit(cache=True, error_model="numpy")
def solve_tangent(system, D):
    """Add ``S_q H^-1 Ξ`` to ``D`` (4, 3) from a factored ``system`` (A, b, first, X,
    Sq); X is overwritten by ``H^-1 Ξ``."""
    A, b, first, X, Sq = system
    nd = A.shape[0]
    envelope_solve(A, b, first, X)
    for pq in range(4):
        for mode in range(3):
            acc = 0.0
            for g in range(nd):
                acc += Sq[pq, g] * X[g, mode]
            D[pq, mode] += acc


@njit(cache=True, error_model="numpy")
def rve_tangent(grains, st, r, a, law, D, D_aff):
    """Relaxed tangent ``D`` and affine tangent ``D_aff`` (4, 3) (stress components xx,
    xy, yx, yy by strain modes) of disk RVE ``r`` at its state
    (:class:`~dem_kernel.tables.GrainTable`, :class:`~dem_kernel.tables.StateArrays`,
    grain length factor ``a``, :class:`TangentLaw`). Returns
    (status, dofs, half bandwidth, grains kept): status 0 ok, k > 0 zero pivot at dof
    k - 1, -1 no grains kept."""
    A, b, first, X, Sq, count, kept = rve_system(grains, st, r, a, law, D, D_aff)
    nd = A.shape[0]
    if count == 0:
        return -1, nd, b, kept
    status = envelope_lu(A, b, first, 1e-300)
    if status != 0:
        return status, nd, b, kept
    solve_tangent((A, b, first, X, Sq), D)
    return 0, nd, b, kept


@njit(cache=True, parallel=True, error_model="numpy")
def tangent_batch(rve_list, nworkers, grains, st, a, law, out):
    """:func:`rve_tangent` of the RVEs in ``rve_list`` over ``nworkers`` threads (cyclic
    split); ``a`` (n_rve,) grain length factors; ``out`` (D, D_aff (n_rve, 4, 3),
    status, ndof, band (n_rve,))."""
    D, D_aff, status, ndof, band = out      # unpacked before the prange (tables.py)
    m = rve_list.shape[0]
    for w in prange(nworkers):
        for q in range(w, m, nworkers):
            r = rve_list[q]
            st_r, nd, b, _ = rve_tangent(grains, st, r, a[r], law, D[r], D_aff[r])
            status[r] = st_r
            ndof[r] = nd
            band[r] = b


class StiffnessInfo:
    """Diagnostics of the last :func:`stiffness_tangent` (per RVE, -1/0 where not
    computed): ``status`` (0 ok, > 0 singular pivot, -1 no load-bearing grain),
    ``dofs`` and ``band`` (half bandwidth of the ordered matrix)."""

    def __init__(self, n):
        self.status = np.zeros(n, np.int64)
        self.dofs = np.zeros(n, np.int64)
        self.band = np.zeros(n, np.int64)


def modes_to_tensor(Dm):
    """(n, 4, 3) [stress xx, xy, yx, yy] x [modes E_0, E_1, E_2] -> D_ijkl (n, 2, 2, 2, 2)
    with minor symmetry in (k, l)."""
    Dm = np.asarray(Dm)
    D = np.zeros(Dm.shape[:-2] + (2, 2, 2, 2))
    S = Dm.reshape(Dm.shape[:-2] + (2, 2, 3))
    D[..., 0, 0] = S[..., 0]
    D[..., 1, 1] = S[..., 1]
    D[..., 0, 1] = D[..., 1, 0] = 0.5 * S[..., 2]
    return D


def stiffness_tangent(batch, active=None, trial=False, geometric=True,
                      slip_tol=SLIP_TOL, reg=REG, affine=False):
    """Relaxed consistent tangent of the RVEs of ``batch`` from their stiffness matrices.

    Parameters
    ----------
    batch : RVEBatch (disks)
    active : (n,) bool, optional
        RVEs to compute (others: zeros).
    trial : bool
        Use the trial state of the RVEs computed by the last ``apply`` (the others:
        their committed state). Default: the committed states.
    geometric : bool
        Include the initial-stress (geometric) terms.
    slip_tol, reg : float
        Sliding test ``|fs| >= mu fn (1 - slip_tol)``; floppy-mode regularisation.
    affine : bool
        Also return the affine tangent ``D_aff`` (Eq. 18 for ``geometric=False``, over all
        touching contacts, rattlers included).

    Returns
    -------
    D : (n, 2, 2, 2, 2)
        ``d sigma_ij = D_ijkl d eps_kl``, Pa (minor symmetry in (k, l)).
    info : StiffnessInfo
    D_aff : (n, 2, 2, 2, 2), only with ``affine=True``
    """
    if batch.kind_name != "disk":
        raise ValueError(f"stiffness tangent: only disk RVEs are supported, got "
                         f"{batch.kind_name!r} grains")
    if not (0.0 <= slip_tol < 1.0) or not (reg >= 0.0):
        raise ValueError(f"stiffness tangent: slip_tol must lie in [0, 1) and reg be >= 0, "
                         f"got {slip_tol!r}, {reg!r}")
    n = batch.n_rve
    act = np.ones(n, bool) if active is None else np.asarray(active, bool).reshape(n)
    Dm = np.zeros((n, 4, 3))
    Dam = np.zeros((n, 4, 3))
    info = StiffnessInfo(n)
    p = batch.params
    law = TangentLaw(float(p.kn), float(p.kt), float(p.mu), float(slip_tol),
                     1.0 if geometric else 0.0, float(reg), 0.0)
    use_trial = batch._dirty & act if trial else np.zeros(n, bool)
    for st, sel in ((batch.trial, use_trial), (batch.committed, act & ~use_trial)):
        rves = np.flatnonzero(sel).astype(np.int64)
        if rves.size == 0:
            continue
        a = np.asarray(batch._a(st.T), dtype=float)
        tangent_batch(rves, min(numba.get_num_threads(), rves.size), batch.grain_table(st),
                      st.arrays(), a, law, (Dm, Dam, info.status, info.dofs, info.band))
    D = modes_to_tensor(Dm)
    if affine:
        return D, info, modes_to_tensor(Dam)
    return D, info
