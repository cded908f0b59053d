"""Implicit quasi-static update of disk RVEs: Newton on the RVE's own equilibrium with
its stiffness matrix (``H dx = -r``; the matrix of :mod:`dem_kernel.stiffness`, as in
Agnolin & Roux 2007), instead of a load ramp and an explicit relaxation.

The load of an ``apply`` (cell ``h_c -> F h_c``, ``F = R U``; grain length factor
``a0 -> a1``, Eq. 16) is applied in one increment from the committed state. Unknowns:
grain positions (fractional ``s``) and orientations ``th``; the start is affine (``s``
kept, ``th`` turned by the rigid spin ``theta``). The contact law is the one of
:func:`dem_kernel.integrate.contact_force` in total form over the increment (a return
mapping):

* ``fn = kn δ`` (δ the overlap of the grains of radii ``a1 r``);
* ``fs_trial = fs_c - kt [t·(l - R l_c) - a_i φ_i - a_j φ_j]`` and
  ``fs = cone(fs_trial, mu fn)``: the trial inside the Coulomb cone (sticking) or its
  limit ``±mu fn`` (sliding), with a C1 blend over ±:data:`SMOOTH` of the limit
  (:func:`cone`); ``l_c``, ``fs_c`` the committed branch vector and tangential force,
  ``φ = th - th_c - theta`` the grains' own rotations, ``a_i, a_j`` the contact arms
  (contacts open at the commit start from ``fs_c = 0``). A rigid rotation of the cell
  leaves every force unchanged (objective).

Newton (:func:`implicit_rve`):

* Jacobian: the RVE stiffness matrix of :mod:`dem_kernel.stiffness` (the return
  mapping's sticking/sliding linearisation, geometric terms, envelope LU on an RCM order
  of the load-bearing grains), keeping :data:`SLIDE_KT` of kt on sliding contacts (a
  grain whose contacts all slide would have no rotational stiffness); reused while an
  iteration gains more than ``1 / refactor`` (modified Newton);
* semi-smooth active set (:func:`predict_active_set`): contacts the step would switch
  between sticking, sliding and open take that branch, with the jump of their force in
  the right-hand side, and the step is solved again (at most :data:`_ACTIVE_SWEEPS`);
* rattlers (fewer than two load-bearing contacts) carry no force at equilibrium: they
  are moved out of their overlaps (:func:`clear_rattlers`) and their contacts are left
  out of the right-hand side and of the convergence test;
* a trust region (:data:`STEP_CAP` mean overlaps) and backtracking on the ratio
  ``mean |f, tq / r_mean| / mean |contact force|`` of the load-bearing grains (the
  explicit test of :func:`dem_kernel.integrate.step_status`, torques included).

Converged below ``tol``, or below ``accept`` when it stalls; the final test counts every
grain and contact. The relaxed consistent tangent of the final contact state comes from
one more assembly (``D = S_eps + S_q H^-1 Xi``, :func:`final_tangent`).

An RVE whose Newton does not converge in ``max_iter`` iterations, or whose grains move
further than the Verlet skin allows, is restored and reported: the batch relaxes it
explicitly instead (``RVEBatch`` with ``DEMParams(solver="implicit")``, then polished).
Measured on the column's packing: docs/performance.md.
"""
from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit, prange

from .cell import inv2_into, ramp_F
from .contacts import rebuild_pairs
from .envelope import envelope_lu, envelope_solve
from .geometry import branch, contact_disk
from .integrate import set_reach, worker_view
from .state import rve_arrays
from .stiffness import (_AI, _AJ, _D, _FN, _FS, _GN, _GP, _GS, _LX, _LY, _NX, _NY, _ST, _SLIDE,
                        _STICK, REC, TangentLaw, contact_system, prune_rattlers,
                        solve_tangent)

#: contact record of the implicit update: the stiffness module's columns and the trial
#: tangential force of the return mapping
_TR = REC
REC_I = REC + 1

#: tol (unbalanced-force ratio), accept (the ratio an update that stalls above ``tol``
#: may end at), refactor (refactor when one iteration reduces the ratio by less than
#: this factor), max_iter (int), want_tangent (bool)
ImplicitControl = namedtuple("ImplicitControl", "tol accept refactor max_iter want_tangent")

IMPLICIT_OK = 0
#: why an implicit update stopped unconverged (it then relaxes explicitly)
IMPLICIT_MAX_ITER = 1       # max_iter iterations
IMPLICIT_SKIN = 2           # grains moved beyond the Verlet skin
IMPLICIT_UNSTABLE = 3       # overlap > 1/4 of a centre distance, or not finite
IMPLICIT_SINGULAR = 4       # zero pivot
#: tangential stiffness (fraction of kt) the Newton Jacobian keeps on sliding contacts:
#: with none, a grain whose contacts all slide has no rotational stiffness and a torque
#: that only a return into the cone can balance, which Newton never finds
SLIDE_KT = 1e-3
#: half width of the smoothed Coulomb cone, relative to mu fn (:func:`cone`): contacts
#: within it carry a tangential force that differs from the hard cone by at most w / 4
SMOOTH = 0.01
#: trust region of a Newton step, in mean contact overlaps (:func:`step_cap`)
STEP_CAP = 0.5
#: active-set predictions (each a new factorisation) per Newton iteration
_ACTIVE_SWEEPS = 3
#: line-search halvings per iteration
_BACKTRACK = 6


@njit(cache=True, inline="always", error_model="numpy")
def cone(trial, fmax):
    """Coulomb limit of a trial tangential force, smoothed over a band of relative width
    :data:`SMOOTH` on each side of the cone: (fs, g', g - y g') with ``y = |trial| /
    fmax`` and ``fs = sign(trial) fmax g(y)``, g(y) = y inside, 1 outside, and
    ``y - (y - 1 + w)^2 / (4 w)`` in the band (C1: Newton's Jacobian has no jump at the
    cone; ``dfs = g' dtrial + sign mu (g - y g') dfn``)."""
    y = abs(trial) / fmax if fmax > 0.0 else math.inf
    sg = 1.0 if trial >= 0.0 else -1.0
    w = SMOOTH
    if y <= 1.0 - w:
        return trial, 1.0, 0.0
    if y >= 1.0 + w:
        return sg * fmax, 0.0, 1.0
    z = y - (1.0 - w)
    g = y - z * z / (4.0 * w)
    gp = 1.0 - z / (2.0 * w)
    return sg * fmax * g, gp, g - y * gp


@njit(cache=True, error_model="numpy")
def return_map(s, th, rx, a, pairs, h, ref, law, out):
    """Contact forces of the current configuration by the return mapping of the module
    docstring: forces and torques into ``f``, ``tq``, tangential forces into ``ft``,
    touching contacts into ``ci, cj, rec`` (``out`` = (f, tq, ft, ci, cj, rec));
    ``pairs`` = (pi, pj, npair), ``ref`` = (l_ref (rotated committed branches), fs_c,
    th_ref). Returns (contacts, sum |contact force|, largest overlap / distance)."""
    pi, pj, npair = pairs
    l_ref, fs_c, th_ref = ref
    f, tq, ft, ci, cj, rec = out
    kn, kt, mu = law.kn, law.kt, law.mu
    f[:, :] = 0.0
    tq[:] = 0.0
    m = 0
    sum_fc = 0.0
    max_pen = 0.0
    for k in range(npair):
        i, j, lx, ly = branch(k, pi, pj, s, h)
        delta, nx, ny, _, _, _, _ = contact_disk(lx, ly, a * rx[i], a * rx[j])
        if delta <= 0.0:
            ft[k] = 0.0
            continue
        tx, ty = -ny, nx
        ai = a * rx[i] - 0.5 * delta
        aj = a * rx[j] - 0.5 * delta
        slip = (tx * (lx - l_ref[k, 0]) + ty * (ly - l_ref[k, 1])
                - ai * (th[i] - th_ref[i]) - aj * (th[j] - th_ref[j]))
        fn = kn * delta
        trial = fs_c[k] - kt * slip
        fs, gp, gs = cone(trial, mu * fn)
        ft[k] = fs
        Fx = fn * nx + fs * tx
        Fy = fn * ny + fs * ty
        f[j, 0] += Fx
        f[j, 1] += Fy
        f[i, 0] -= Fx
        f[i, 1] -= Fy
        tq[i] -= ai * fs
        tq[j] -= aj * fs
        d = math.sqrt(lx * lx + ly * ly)
        ci[m] = i
        cj[m] = j
        r = rec[m]
        r[_LX], r[_LY], r[_NX], r[_NY], r[_D] = lx, ly, nx, ny, d
        r[_AI], r[_AJ], r[_FN], r[_FS] = ai, aj, fn, fs
        r[_ST], r[_GP], r[_GS], r[_TR] = _STICK if gp > 0.0 else _SLIDE, gp, gs, trial
        r[_GN] = 1.0
        m += 1
        sum_fc += math.sqrt(fn * fn + fs * fs)
        max_pen = max(max_pen, delta / d)
    return m, sum_fc, max_pen


@njit(cache=True, error_model="numpy")
def unbalance(f, tq, rmean, m, sum_fc):
    """Unbalanced-force ratio mean |(f, tq / r_mean)| / mean |contact force|."""
    acc = 0.0
    for p in range(f.shape[0]):
        t = tq[p] / rmean
        acc += math.sqrt(f[p, 0] ** 2 + f[p, 1] ** 2 + t * t)
    return ratio_of(acc, f.shape[0], m, sum_fc)


@njit(cache=True, inline="always")
def ratio_of(acc, n, m, sum_fc):
    """(acc / n) / (sum_fc / m): mean unbalanced force over mean contact force (0 or 1
    without contacts)."""
    if m == 0:
        return 0.0 if acc == 0.0 else 1.0
    return (acc / n) / (sum_fc / m)


@njit(cache=True, error_model="numpy")
def clear_rattlers(s, hinv, alive, contacts, kn):
    """Move every rattler (a grain outside the load-bearing set ``alive``: fewer than two
    load-bearing contacts, :func:`~dem_kernel.stiffness.prune_rattlers`) out of its
    overlaps, along the normals by the overlap and 0.1 % more (a contact between two
    rattlers shared): at equilibrium a rattler carries no force. Returns the number of
    rattler contacts."""
    ci, cj, rec, m = contacts
    moved = 0
    for c in range(m):
        i, j = ci[c], cj[c]
        if alive[i] and alive[j]:
            continue
        moved += 1
        gap = 1.001 * rec[c, _FN] / kn
        share = 0.5 if not (alive[i] or alive[j]) else 1.0
        for p, sgn in ((i, -1.0), (j, 1.0)):
            if not alive[p]:
                dx = sgn * share * gap * rec[c, _NX]
                dy = sgn * share * gap * rec[c, _NY]
                s[p, 0] += hinv[0, 0] * dx + hinv[0, 1] * dy
                s[p, 1] += hinv[1, 0] * dx + hinv[1, 1] * dy
    return moved


@njit(cache=True, error_model="numpy")
def load_bearing_unbalance(f, tq, contacts, alive, rmean, sum_fc):
    """Unbalanced-force ratio of the load-bearing grains ``alive`` without the forces of
    the rattlers' contacts (which :func:`clear_rattlers` removes), as :func:`unbalance`."""
    m = contacts[3]
    n = f.shape[0]
    g3 = load_bearing_forces(f, tq, alive, contacts)
    acc = 0.0
    for p in range(n):
        if alive[p]:
            acc += math.sqrt(g3[p, 0] ** 2 + g3[p, 1] ** 2 + (g3[p, 2] / rmean) ** 2)
    return ratio_of(acc, n, m, sum_fc)


@njit(cache=True, error_model="numpy")
def load_bearing_forces(f, tq, alive, contacts):
    """Generalised forces (n, 3) = (f, tq) without the forces and torques of the
    contacts of rattlers (grains not ``alive``)."""
    ci, cj, rec, m = contacts
    n = f.shape[0]
    g3 = np.empty((n, 3))
    g3[:, :2] = f
    g3[:, 2] = tq
    for c in range(m):
        if not (alive[ci[c]] and alive[cj[c]]):
            add_contact_force(g3, ci[c], cj[c], rec[c], -rec[c, _FN], -rec[c, _FS])
    return g3


@njit(cache=True, inline="always", error_model="numpy")
def add_contact_force(g3, i, j, r, dn, dt):
    """Add a contact force ``dn n + dt t`` on grain j from grain i (contact record
    ``r``), its reaction on i and their torques ``-a dt`` to the generalised forces
    ``g3`` (n, 3)."""
    nx, ny = r[_NX], r[_NY]
    Fx = dn * nx - dt * ny
    Fy = dn * ny + dt * nx
    g3[j, 0] += Fx
    g3[j, 1] += Fy
    g3[i, 0] -= Fx
    g3[i, 1] -= Fy
    g3[i, 2] -= r[_AI] * dt
    g3[j, 2] -= r[_AJ] * dt


@njit(cache=True, error_model="numpy")
def committed_reference(s, th, pairs, h0, theta, l_ref, fs_c, th_ref, ft):
    """Committed branch vectors turned by the rigid spin ``theta``, tangential forces and
    orientations (plus ``theta``) of the pairs ``pairs`` = (pi, pj, npair)."""
    pi, pj, npair = pairs
    c = math.cos(theta)
    sn = math.sin(theta)
    for k in range(npair):
        _, _, lx, ly = branch(k, pi, pj, s, h0)
        l_ref[k, 0] = c * lx - sn * ly
        l_ref[k, 1] = sn * lx + c * ly
        fs_c[k] = ft[k]
    for p in range(th.shape[0]):
        th_ref[p] = th[p] + theta


@njit(cache=True, error_model="numpy")
def final_cell(theta, U, h0, h, hinv):
    """``h = R(theta) U h0`` and its inverse; returns |U - I| (Frobenius: the rotation
    changes no distance, so no pair list)."""
    F = np.empty((2, 2))
    ramp_F(theta, U, 1.0, F)
    for r in range(2):
        for q in range(2):
            h[r, q] = F[r, 0] * h0[0, q] + F[r, 1] * h0[1, q]
    inv2_into(h, hinv)
    return math.sqrt((U[0, 0] - 1.0) ** 2 + U[0, 1] ** 2 + U[1, 0] ** 2
                     + (U[1, 1] - 1.0) ** 2)


@njit(cache=True, error_model="numpy")
def newton_step(system, alive, dof, contacts, offset, law, f, tq, du):
    """Grain increments (n, 3) of one (modified) Newton step on the factored ``system``
    (A, b, first) (zero for the rattlers, :func:`clear_rattlers` moves them). The
    forces of the rattlers' contacts are left out of the right-hand side: clearing
    removes them (counted in, they make the rattler and its neighbour take turns)."""
    A, b, first = system
    ci, cj, rec, m = contacts
    n = f.shape[0]
    nd = A.shape[0]
    g3 = load_bearing_forces(f, tq, alive, contacts)
    for c in range(m):                   # predicted switches: force jumps
        if offset[c, 0] != 0.0 or offset[c, 1] != 0.0:
            add_contact_force(g3, ci[c], cj[c], rec[c], offset[c, 0], offset[c, 1])
    rhs = np.zeros((nd, 1))
    for p in range(n):
        for e in range(3):
            g = dof[p, e]
            if g >= 0:
                rhs[g, 0] = g3[p, e]
    envelope_solve(A, b, first, rhs)
    du[:, :] = 0.0
    for p in range(n):
        if alive[p]:
            for e in range(3):
                g = dof[p, e]
                du[p, e] = rhs[g, 0] if g >= 0 else 0.0


@njit(cache=True, error_model="numpy")
def step_cap(du, overlap, rmean):
    """Largest fraction <= 1 of the step ``du`` (n, 3) that moves no grain by more than
    :data:`STEP_CAP` mean overlaps ``overlap`` (rotations: times ``rmean``): a trust
    region against the near-mechanisms of sliding contacts."""
    big = 0.0
    for p in range(du.shape[0]):
        big = max(big, abs(du[p, 0]), abs(du[p, 1]), abs(du[p, 2]) * rmean)
    cap = STEP_CAP * overlap
    return 1.0 if big <= cap else cap / big


@njit(cache=True, error_model="numpy")
def set_up(r, grains, st, load, ws):
    """Pair list (at the start cell, for the larger grains), reference of the return
    mapping, final cell and Verlet margin of RVE ``r``: (npair, (l_ref, fs_c, th_ref),
    hinv, margin); -> npair < 0 on a pair-list overflow."""
    s, th, rx, pi, pj, ft, h = rve_arrays(grains, st, r)
    n = s.shape[0]
    reach = ws[3]
    h0 = load.h_start[r].copy()
    amax = max(load.a0[r], load.a1[r])
    skin = grains.skin[r]
    reach_ref = grains.reach_ref[grains.poff[r]:grains.poff[r + 1]]
    set_reach(reach, reach_ref, amax)
    npair = rebuild_pairs(s, reach, h0, skin, pi, pj, ft, st.npair[r], ws[4], ws[5], ws[6],
                          ws[7], ws[8])
    l_ref = np.empty((max(npair, 0), 2))
    fs_c = np.empty(max(npair, 0))
    th_ref = np.empty(n)
    hinv = np.empty((2, 2))
    if npair < 0:
        return npair, (l_ref, fs_c, th_ref), hinv, 0.0
    committed_reference(s, th, (pi, pj, npair), h0, load.theta[r], l_ref, fs_c, th_ref, ft)
    th[:] = th_ref
    defo = final_cell(load.theta[r], load.U[r], h0, h, hinv)
    rmax = 0.0
    for p in range(n):
        rmax = max(rmax, reach_ref[p])
    margin = skin - defo * (2.0 * amax * rmax + 2.0 * skin)
    return npair, (l_ref, fs_c, th_ref), hinv, margin


@njit(cache=True, error_model="numpy")
def evaluate(s, th, model):
    """Return mapping, load-bearing grains (into ``alive``) and their unbalanced-force
    ratio of the configuration ``s, th`` (``model`` = (rx, a, pairs, h, ref, law, out,
    r_mean, alive), see :func:`return_map`): (contacts, sum |fc|, max overlap, ratio)."""
    rx, a, pairs, h, ref, law, out, rmean, alive = model
    m, sum_fc, max_pen = return_map(s, th, rx, a, pairs, h, ref, law, out)
    f, tq, _, ci, cj, rec = out
    prune_rattlers(f.shape[0], ci, cj, m, alive)
    return m, sum_fc, max_pen, load_bearing_unbalance(f, tq, (ci, cj, rec, m), alive, rmean,
                                                      sum_fc)


@njit(cache=True, error_model="numpy")
def line_search(s, th, du, hinv, alpha, ratio, model):
    """Backtracking from the step ``alpha du`` until the unbalanced-force ratio falls
    below ``ratio`` (at most :data:`_BACKTRACK` halvings, then no step: ``alpha`` 0;
    ``model`` of :func:`evaluate`). Returns (alpha, contacts, sum |fc|, max overlap, new
    ratio)."""
    n = s.shape[0]
    s0 = s.copy()
    th0 = th.copy()
    for _ in range(_BACKTRACK + 1):
        for p in range(n):
            s[p, 0] = s0[p, 0] + alpha * (hinv[0, 0] * du[p, 0] + hinv[0, 1] * du[p, 1])
            s[p, 1] = s0[p, 1] + alpha * (hinv[1, 0] * du[p, 0] + hinv[1, 1] * du[p, 1])
            th[p] = th0[p] + alpha * du[p, 2]
        m, sum_fc, max_pen, new = evaluate(s, th, model)
        if new < ratio or alpha == 0.0:
            break
        alpha = 0.5 * alpha if alpha > 0.5 ** _BACKTRACK else 0.0   # last: no step
    return alpha, m, sum_fc, max_pen, new


@njit(cache=True, error_model="numpy")
def predict_active_set(du, contacts, alive, law, offset):
    """Semi-smooth Newton: the sticking or sliding branch each contact takes at the end
    of the step ``du`` (n, 3), from its trial force and normal force linearised along
    the step. A contact whose branch changes gets that branch's linearisation in the
    record (``_GP``, ``_GS``) and the jump of its tangential force at the current
    configuration in ``offset``. Returns the number of switches."""
    ci, cj, rec, m = contacts
    kn, kt, mu = law.kn, law.kt, law.mu
    flips = 0
    for c in range(m):
        i = ci[c]
        j = cj[c]
        if not (alive[i] and alive[j]):
            continue
        r = rec[c]
        nx, ny = r[_NX], r[_NY]
        dlx = du[j, 0] - du[i, 0]
        dly = du[j, 1] - du[i, 1]
        tr = r[_TR] - kt * (-ny * dlx + nx * dly - r[_AI] * du[i, 2] - r[_AJ] * du[j, 2])
        fn = r[_FN] - kn * (nx * dlx + ny * dly)
        fmax = mu * fn
        open_now = r[_GN] == 0.0
        if open_now != (fn <= 0.0):
            flips += 1
            if fn <= 0.0:                # opens: its force vanishes
                r[_GN], r[_GP], r[_GS] = 0.0, 0.0, 0.0
                offset[c, 0] = -r[_FN]
                offset[c, 1] = -r[_FS]
                continue
            r[_GN] = 1.0                 # closes again: back to its return mapping
            offset[c, 0] = 0.0
            offset[c, 1] = 0.0
            sticks = abs(r[_TR]) <= mu * r[_FN]
            r[_GP], r[_GS] = (1.0, 0.0) if sticks else (0.0, 1.0)
        if fn <= 0.0:
            continue
        stick_now = r[_GP] >= 0.5
        y = abs(tr) / fmax if fmax > 0.0 else math.inf
        if (stick_now and y <= 1.0 + SMOOTH) or (not stick_now and y >= 1.0 - SMOOTH):
            continue                     # stays on its branch (or in the smoothed band)
        stick_next = not stick_now
        flips += 1
        if stick_next:
            r[_GP], r[_GS], r[_ST] = 1.0, 0.0, _STICK
            offset[c, 1] = r[_TR] - r[_FS]
        else:
            sg = 1.0 if tr >= 0.0 else -1.0
            r[_GP], r[_GS], r[_ST] = 0.0, 1.0, _SLIDE
            offset[c, 1] = sg * mu * r[_FN] - r[_FS]
    return flips


@njit(cache=True, error_model="numpy")
def newton_direction(fac, system, contacts, predict, refactor, du):
    """Step ``du`` (n, 3) of one Newton iteration: the factorisation ``fac`` = (A, b,
    first, alive, dof) reused unless ``refactor``, then (``predict``) up to
    :data:`_ACTIVE_SWEEPS` active-set predictions, each refactored; ``system`` = (rx, a,
    V, law, f, tq). Returns (factorisation, factorisations done; -1: singular)."""
    rx, a, V, law, f, tq = system
    offset = np.zeros((contacts[3], 2))
    Dk = np.zeros((4, 3))
    nf = 0
    for _ in range(_ACTIVE_SWEEPS if predict else 1):
        if refactor:
            A, b, first, _, _, _, _, alive, dof = contact_system(rx, a, V, law, contacts,
                                                                 Dk, Dk.copy())
            if envelope_lu(A, b, first, 1e-300) != 0:
                return fac, -1
            fac = (A, b, first, alive, dof)
            nf += 1
        A, b, first, alive, dof = fac
        newton_step((A, b, first), alive, dof, contacts, offset, law, f, tq, du)
        if not predict or predict_active_set(du, contacts, alive, law, offset) == 0:
            break
        refactor = True
    return fac, nf


@njit(cache=True, error_model="numpy")
def final_status(status, ratio, ctl, full_ratio):
    """(status, ratio) at the end: a stalled update below ``ctl.accept`` is accepted;
    an accepted one must also pass with every grain and contact (rattlers included:
    ``full_ratio``)."""
    if status == IMPLICIT_MAX_ITER and ratio < ctl.accept:
        status = IMPLICIT_OK             # stalled, but well below the explicit tolerance
    if status == IMPLICIT_OK:
        ratio = full_ratio
        if not ratio < ctl.accept:
            status = IMPLICIT_MAX_ITER
    return status, ratio


@njit(cache=True, error_model="numpy")
def implicit_rve(r, w, grains, st, load, law, ctl, work, D):
    """Implicit update of disk RVE ``r`` (trial state ``st``, the start state of the
    load ``load`` of :class:`~dem_kernel.tables.LoadTable`; ``law``
    :class:`~dem_kernel.stiffness.TangentLaw`, ``ctl`` :data:`ImplicitControl`) with
    the scratch of worker ``w``; the relaxed tangent (4, 3) into ``D`` when
    ``ctl.want_tangent``. An update that does not converge leaves the state as it found
    it. Returns (status, iterations, pair count, ratio, factorisations): status
    :data:`IMPLICIT_OK`, a reason > 0 (``IMPLICIT_*``) or a negative pair-list status."""
    s, th, rx, pi, pj, ft, h = rve_arrays(grains, st, r)
    n = s.shape[0]
    saved = (s.copy(), th.copy(), pi.copy(), pj.copy(), ft.copy(), h.copy())
    ws = worker_view(w, n, grains.coff[r], grains.coff[r + 1], work)
    f, tq = ws[0], ws[1]
    a = load.a1[r]
    npair, ref, hinv, margin = set_up(r, grains, st, load, ws)
    if npair < 0:
        return npair, 0, 0, 0.0, 0
    rmean = 0.0
    for p in range(n):
        rmean += a * rx[p] / n
    V = (h[0, 0] * h[1, 1] - h[0, 1] * h[1, 0]) * grains.z_p[r]
    contacts = (np.empty(npair, np.int64), np.empty(npair, np.int64), np.empty((npair, REC_I)))
    out = (f, tq, ft) + contacts
    alive_now = np.zeros(n, np.bool_)
    model = (rx, a, (pi, pj, npair), h, ref, law, out, rmean, alive_now)
    m, sum_fc, max_pen, ratio = evaluate(s, th, model)
    du = np.zeros((n, 3))
    disp = np.zeros(n)
    n_fact = 0
    refactor = True
    predict = True
    status = IMPLICIT_MAX_ITER
    fac = (np.zeros((1, 1)), 0, np.zeros(1, np.int64), np.zeros(n, np.bool_),
           np.zeros((n, 3), np.int64))
    its = 0
    while status == IMPLICIT_MAX_ITER and its < ctl.max_iter:
        if max_pen > 0.25 or not math.isfinite(ratio):
            status = IMPLICIT_UNSTABLE
        elif ratio < ctl.tol:
            status = IMPLICIT_OK
        if status != IMPLICIT_MAX_ITER:
            break
        its += 1
        fac, nf = newton_direction(fac, (rx, a, V, law, f, tq), contacts + (m,), predict,
                                   refactor, du)
        n_fact += nf
        if nf < 0:
            status = IMPLICIT_SINGULAR
            break
        alpha = step_cap(du, sum_fc / max(m, 1) / law.kn, rmean)
        alpha, m, sum_fc, max_pen, new = line_search(s, th, du, hinv, alpha, ratio, model)
        if clear_rattlers(s, hinv, alive_now, contacts + (m,), law.kn) > 0:
            m, sum_fc, max_pen, new = evaluate(s, th, model)
        for p in range(n):
            disp[p] += alpha * math.sqrt(du[p, 0] ** 2 + du[p, 1] ** 2)
            if 2.0 * disp[p] >= margin:
                status = IMPLICIT_SKIN
        gain = new / ratio
        ratio = new
        if alpha == 0.0:
            if predict or not refactor:
                predict = False          # the plain Newton direction of this state next
                refactor = True
                continue
            break                        # stalled (active-set chatter)
        predict = True
        refactor = gain > ctl.refactor
    status, ratio = final_status(status, ratio, ctl, unbalance(f, tq, rmean, m, sum_fc))
    if status != IMPLICIT_OK:
        restore(saved, (s, th, pi, pj, ft, h))
        return status, its, st.npair[r], ratio, n_fact
    for p in range(n):                   # fractional positions back into [0, 1)
        s[p, 0] -= math.floor(s[p, 0])
        s[p, 1] -= math.floor(s[p, 1])
    if ctl.want_tangent:
        n_fact += final_tangent(rx, a, V, law, contacts + (m,), D)
    return status, its, npair, ratio, n_fact


@njit(cache=True, error_model="numpy")
def restore(saved, state):
    """Copy the arrays of ``saved`` back into those of ``state``."""
    s, th, pi, pj, ft, h = state
    s[:, :] = saved[0]
    th[:] = saved[1]
    pi[:] = saved[2]
    pj[:] = saved[3]
    ft[:] = saved[4]
    h[:, :] = saved[5]


@njit(cache=True, error_model="numpy")
def final_tangent(rx, a, V, law, contacts, D):
    """Relaxed consistent tangent (4, 3) of the converged contact state into ``D`` (NaN
    where the stiffness matrix is singular); returns the factorisations done (1)."""
    consistent = TangentLaw(law.kn, law.kt, law.mu, law.slip_tol, law.geo, law.reg, 0.0)
    Dk = np.zeros((4, 3))
    A, b, first, X, Sq, count, _, _, _ = contact_system(rx, a, V, consistent, contacts, Dk,
                                                        Dk.copy())
    if count > 0 and envelope_lu(A, b, first, 1e-300) == 0:
        solve_tangent((A, b, first, X, Sq), Dk)
        D[:, :] = Dk
    else:
        D[:, :] = np.nan
    return 1


@njit(cache=True, parallel=True, error_model="numpy")
def implicit_batch(rve_list, nworkers, grains, st, load, law, ctl, work, out):
    """:func:`implicit_rve` of the RVEs in ``rve_list`` over ``nworkers`` threads
    (cyclic split); ``out`` = (status, iterations, ratio, factorisations (n_rve,),
    tangents (n_rve, 4, 3))."""
    out_status, out_its, out_ratio, out_fact, out_D = out   # unpacked (tables.py)
    npair = st.npair
    m = rve_list.shape[0]
    for w in prange(nworkers):
        for q in range(w, m, nworkers):
            r = rve_list[q]
            status, its, npr, ratio, nf = implicit_rve(r, w, grains, st, load, law, ctl,
                                                       work, out_D[r])
            out_status[r] = status
            out_its[r] = its
            out_ratio[r] = ratio
            out_fact[r] = nf
            if npr >= 0:
                npair[r] = npr


def implicit_control(params, want_tangent: bool) -> ImplicitControl:
    """:data:`ImplicitControl` of a batch's :class:`~dem_kernel.params.DEMParams`."""
    return ImplicitControl(float(params.implicit_tol), float(params.implicit_accept),
                           float(params.implicit_refactor), int(params.implicit_max_iter),
                           bool(want_tangent))


def tangent_law(params, reg: float, slide_kt: float = SLIDE_KT) -> TangentLaw:
    """The contact law of the implicit update's Jacobian (geometric terms on)."""
    return TangentLaw(float(params.kn), float(params.kt), float(params.mu), 0.0, 1.0,
                      float(reg), float(slide_kt))
