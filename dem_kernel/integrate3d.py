"""Explicit quasi-static relaxation of 3D sphere RVEs (the 3D :mod:`dem_kernel.integrate`).

One DEM step of an RVE:

1. (ramp steps only) cell ``h = F_k h0`` with ``F_k = R(k/n w) (I + k/n (U - I))``,
   radii scaled by ``a_k = a0 + k/n (a1 - a0)`` (Eq. 16), the tangential forces of all
   pairs turned by the rigid rotation of the step (polar factor of ``F_k F_{k-1}^-1``);
2. contact forces: linear normal spring ``fn = kn overlap``; tangential spring kept in the
   contact plane and turned with it as YADE's ScGeom does (projected onto the new plane,
   then twisted by the mean spin of the two spheres about the normal), incremented by
   ``-kt du_t`` and clipped to the Coulomb limit ``mu fn``;
3. local (Cundall) damping and leapfrog, or FIRE after the ramp; positions advanced in
   fractional coordinates ``s += h^-1 v dt``.

Equilibrium: unbalanced-force ratio mean|net force| / mean|contact force| < ftol after
the ramp (:func:`dem_kernel.integrate.step_status`).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .cell3d import (cell_scalars, image3, inv3_into, matmul3_into, polar3_into,
                     ramp_F3)
from .contacts import STATUS_NOT_CONVERGED
from .contacts3d import rebuild_pairs3
from .integrate import (damped, fire_adapt, fire_coefficients, grain_scales, largest,
                        row_length, step_status, tree_sum)

_FAST = {"nsz", "arcp", "contract", "afn", "reassoc"}

# rows of the per-worker matrices ``mats`` (14, 3, 3)
M_H, M_HINV, M_FK, M_FPINV, M_G, M_US, M_DU, M_HRB, M_HRBINV, M_M, M_DR, M_RK = range(12)
M_TMP = 12          # rows 12, 13: scratch of polar3_into


#: rows of the per-pair work array of :func:`compute_forces3`
SPHERE_ROWS = 17
#: pairs per tile of :func:`compute_forces3` in the batches (rows of
#: ``integrate.row_length(TILE3)``)
TILE3 = 512


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def compute_forces3(s, v, om, rad, pi, pj, ft, npair, h, dU, a, law, f, tq, W):
    """Contact forces of one RVE into ``f``, torques into ``tq`` (n, 3) (zeroed here).

    ``a`` grain length factor (Eq. 16), ``law`` = (kn, kt, mu, dt) with ``dt`` the step
    of the current velocities, ``dU`` stretch increment of the step minus I (affine
    slip; the rigid spin gives none). Arms to the contact point (middle of the overlap):
    ``r_i = (a R_i - delta/2) n``, ``r_j = -(a R_j - delta/2) n``. ``W``
    (:data:`SPHERE_ROWS`, any length) is scratch: the pairs run through it in tiles of
    its rows' length (:data:`TILE3` in the batches: 17 rows of the largest pair count
    were 26 B per particle and worker of a 64-RVE batch; tiles of 512 pairs cost ~3 %
    of the loop). Returns (sum |contact force|, touching contacts, max
    overlap/distance).

    Three passes over the pairs, as :func:`dem_kernel.integrate.disk_forces`:
    :func:`gather_spheres`, :func:`sphere_law` (SIMD code: no branch, no indexed
    access), :func:`scatter_spheres` (in pair order). 1.7x the fused loop it replaces
    (500-sphere packing, docs/performance.md).
    """
    f[:, :] = 0.0
    tq[:, :] = 0.0
    sum_fc = 0.0
    n_c = 0
    max_pen = 0.0
    tile = W.shape[1]
    for k0 in range(0, npair, tile):            # tiles of the rows' length
        k1 = min(npair, k0 + tile)
        m = k1 - k0
        gather_spheres(s, v, om, rad, pi[k0:k1], pj[k0:k1], ft[k0:k1], m, a, W)
        s_fc, c = sphere_law(W, m, h, dU, law)
        pen = scatter_spheres(pi[k0:k1], pj[k0:k1], ft[k0:k1], m, rad, a, W, f, tq)
        sum_fc += s_fc
        n_c += c
        max_pen = max(max_pen, pen)
    return sum_fc, n_c, max_pen


@njit(cache=True, inline="always")
def sphere_rows(W):
    """The rows of :func:`compute_forces3`' work array. Inputs: fractional branch (3),
    radii (2), relative velocity (3), spins of i (3) and j (3), spring force (3). The
    outputs of :func:`sphere_law` overwrite inputs it has read: force on j over the
    velocity, ``c = n x ft`` over the spins of i, the arms ``a_i`` (-1: no contact) and
    ``a_j`` over the radii, the new spring over the old one (with more distinct rows
    LLVM cannot prove them apart and leaves the loop scalar)."""
    return (W[0], W[1], W[2], W[3], W[4], W[5], W[6], W[7], W[8], W[9], W[10], W[11],
            W[12], W[13], W[14], W[15], W[16])


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FAST)
def gather_spheres(s, v, om, rad, pi, pj, ft, npair, a, W):
    """Pass 1 of :func:`compute_forces3`: the inputs of every pair into rows of ``W``
    (indices used unsigned: no wrap-around code; grain i's values are loaded once for
    its run of pairs, the lists being sorted by i)."""
    d0_, d1_, d2_, ri_, rj_, vx_, vy_, vz_, wix, wiy, wiz, wjx, wjy, wjz, px_, py_, pz_ = \
        sphere_rows(W)
    cur = -1
    si0 = si1 = si2 = ri = vi0 = vi1 = vi2 = oi0 = oi1 = oi2 = 0.0
    for k in range(npair):
        if pi[k] != cur:
            cur = pi[k]
            i = np.uint64(cur)
            si0, si1, si2, ri = s[i, 0], s[i, 1], s[i, 2], a * rad[i]
            vi0, vi1, vi2 = v[i, 0], v[i, 1], v[i, 2]
            oi0, oi1, oi2 = om[i, 0], om[i, 1], om[i, 2]
        j = np.uint64(pj[k])
        d0_[k] = s[j, 0] - si0
        d1_[k] = s[j, 1] - si1
        d2_[k] = s[j, 2] - si2
        ri_[k] = ri
        rj_[k] = a * rad[j]
        vx_[k] = v[j, 0] - vi0
        vy_[k] = v[j, 1] - vi1
        vz_[k] = v[j, 2] - vi2
        wix[k] = oi0
        wiy[k] = oi1
        wiz[k] = oi2
        wjx[k] = om[j, 0]
        wjy[k] = om[j, 1]
        wjz[k] = om[j, 2]
        px_[k] = ft[k, 0]
        py_[k] = ft[k, 1]
        pz_[k] = ft[k, 2]


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FAST)
def sphere_law(W, npair, h, dU, law):
    """Pass 2 of :func:`compute_forces3`: geometry and contact law of every pair (rows
    of ``W`` in and out, :func:`sphere_rows`); returns (sum |contact force|, touching)."""
    kn, kt, mu, dt = law
    hm = cell_scalars(h)
    du = cell_scalars(dU)
    d0_, d1_, d2_, ri_, rj_, vx_, vy_, vz_, wix, wiy, wiz, wjx, wjy, wjz, px_, py_, pz_ = \
        sphere_rows(W)
    fx_, fy_, fz_, cx_, cy_, cz_, ai_, aj_ = vx_, vy_, vz_, wix, wiy, wiz, ri_, rj_
    sum_fc = 0.0
    n_c = 0
    for k in range(npair):
        lx, ly, lz = image3(d0_[k], d1_[k], d2_[k], hm)
        ri = ri_[k]
        rj = rj_[k]
        rs = ri + rj
        d2 = lx * lx + ly * ly + lz * lz
        touching = d2 < rs * rs
        d = math.sqrt(d2)
        nx = lx / d
        ny = ly / d
        nz = lz / d
        delta = rs - d
        ai = ri - 0.5 * delta
        aj = rj - 0.5 * delta
        fn = kn * delta
        # displacement of j's contact point w.r.t. i's: dU l + (v_j - v_i - w x n) dt
        wx = ai * wix[k] + aj * wjx[k]
        wy = ai * wiy[k] + aj * wjy[k]
        wz = ai * wiz[k] + aj * wjz[k]
        ux = du[0] * lx + du[1] * ly + du[2] * lz + (vx_[k] - (wy * nz - wz * ny)) * dt
        uy = du[3] * lx + du[4] * ly + du[5] * lz + (vy_[k] - (wz * nx - wx * nz)) * dt
        uz = du[6] * lx + du[7] * ly + du[8] * lz + (vz_[k] - (wx * ny - wy * nx)) * dt
        twist = 0.5 * dt * ((wix[k] + wjx[k]) * nx + (wiy[k] + wjy[k]) * ny
                            + (wiz[k] + wjz[k]) * nz)
        px, py, pz, q2 = tangential_force(px_[k], py_[k], pz_[k], nx, ny, nz, twist,
                                          ux, uy, uz, kt, mu * fn)
        px = px if touching else 0.0
        py = py if touching else 0.0
        pz = pz if touching else 0.0
        px_[k] = px
        py_[k] = py
        pz_[k] = pz
        # force F on j from i (-F on i); torques r x F = -a (n x ft) = -a c on both
        fx_[k] = fn * nx + px
        fy_[k] = fn * ny + py
        fz_[k] = fn * nz + pz
        cx_[k] = ny * pz - nz * py
        cy_[k] = nz * px - nx * pz
        cz_[k] = nx * py - ny * px
        ai_[k] = ai if touching else -1.0
        aj_[k] = aj
        sum_fc += math.sqrt(fn * fn + q2) if touching else 0.0
        n_c += 1 if touching else 0
    return sum_fc, n_c


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FAST)
def scatter_spheres(pi, pj, ft, npair, rad, a, W, f, tq):
    """Pass 3 of :func:`compute_forces3`: new springs into ``ft``, forces and torques
    of the touching pairs added onto their grains; returns the largest overlap /
    distance."""
    rows = sphere_rows(W)
    fx_, fy_, fz_, cx_, cy_, cz_, ai_, aj_ = rows[5:11] + rows[3:5]
    px_, py_, pz_ = rows[14:]
    max_pen = 0.0
    # pairs are sorted by i: the force and torque on i are summed in registers and
    # written once per particle (``acc``: the running sums of particle ``cur``)
    cur = -1
    acc = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    for k in range(npair):
        ft[k, 0] = px_[k]
        ft[k, 1] = py_[k]
        ft[k, 2] = pz_[k]
        ai = ai_[k]
        if ai < 0.0:
            continue
        ii = pi[k]
        i = np.uint64(ii)
        j = np.uint64(pj[k])
        if ii != cur:
            flush3(f, tq, cur, acc)
            cur = ii
            acc = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        aj = aj_[k]
        Fx = fx_[k]
        Fy = fy_[k]
        Fz = fz_[k]
        cx = cx_[k]
        cy = cy_[k]
        cz = cz_[k]
        f[j, 0] += Fx
        f[j, 1] += Fy
        f[j, 2] += Fz
        tq[j, 0] -= aj * cx
        tq[j, 1] -= aj * cy
        tq[j, 2] -= aj * cz
        acc = (acc[0] + Fx, acc[1] + Fy, acc[2] + Fz, acc[3] + ai * cx, acc[4] + ai * cy,
               acc[5] + ai * cz)
        delta = 2.0 * (a * rad[i] - ai)       # overlap and distance of the contact
        dd = ai + aj
        if delta * delta > max_pen * dd * dd:
            max_pen = delta * delta / (dd * dd)
    flush3(f, tq, cur, acc)
    return math.sqrt(max_pen)


@njit(cache=True, inline="always")
def flush3(f, tq, i, acc):
    """Subtract the summed force (acc[:3]) and torque (acc[3:]) from particle i (none
    when i < 0)."""
    if i >= 0:
        f[i, 0] -= acc[0]
        f[i, 1] -= acc[1]
        f[i, 2] -= acc[2]
        tq[i, 0] -= acc[3]
        tq[i, 1] -= acc[4]
        tq[i, 2] -= acc[5]


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FAST)
def tangential_force(fx, fy, fz, nx, ny, nz, twist, ux, uy, uz, kt, fmax):
    """New tangential force of a contact from its last one ``(fx, fy, fz)``: turned into
    the contact plane (:func:`turn_history`), minus ``kt`` times the tangential part of
    the relative displacement u, clipped to the Coulomb limit ``fmax`` (without a
    branch); returns (px, py, pz, |p|^2)."""
    px, py, pz = turn_history(fx, fy, fz, nx, ny, nz, twist)
    un = ux * nx + uy * ny + uz * nz
    px -= kt * (ux - un * nx)
    py -= kt * (uy - un * ny)
    pz -= kt * (uz - un * nz)
    q2 = px * px + py * py + pz * pz
    sc = min(1.0, fmax / math.sqrt(max(q2, 1e-300)))     # Coulomb slider
    return px * sc, py * sc, pz * sc, min(q2, fmax * fmax)


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FAST)
def turn_history(fx, fy, fz, nx, ny, nz, twist):
    """Tangential force of the last step in the new contact plane (normal n): projected
    onto it (the turn of the normal; the magnitude changes at second order in the turn
    of a step, as with YADE's first-order ScGeom::rotate), then turned by ``twist`` rad
    about n (mean spin x dt). Rigid rotations of the RVE are applied exactly by the ramp
    (``ramp_step3``)."""
    fo = fx * nx + fy * ny + fz * nz
    px = fx - fo * nx
    py = fy - fo * ny
    pz = fz - fo * nz
    # p -= p x (twist n)
    cx = py * nz - pz * ny
    cy = pz * nx - px * nz
    cz = px * ny - py * nx
    return px - twist * cx, py - twist * cy, pz - twist * cz


@njit(cache=True, inline="always", error_model="numpy")
def move3(vf, sf, hinv, dt, disp):
    """Advance the spheres by their velocities over dt (fractional coordinates,
    wrapped; ``vf``, ``sf`` the flat (3 n,) views of velocities and positions, as in
    :func:`dem_kernel.integrate.move`) and add the displacements to ``disp``; returns the
    largest displacement since the last pair-list rebuild."""
    for p in range(disp.shape[0]):
        dx = vf[3 * p] * dt
        dy = vf[3 * p + 1] * dt
        dz = vf[3 * p + 2] * dt
        for c in range(3):
            x = sf[3 * p + c] + hinv[c, 0] * dx + hinv[c, 1] * dy + hinv[c, 2] * dz
            sf[3 * p + c] = x - math.floor(x)
        disp[p] += math.sqrt(dx * dx + dy * dy + dz * dz)
    return largest(disp)


@njit(cache=True, error_model="numpy")
def leapfrog3(s, v, om, invm, invI, f, tq, hinv, damp, dt, disp, gs):
    """Damped leapfrog update of one RVE (spheres: isotropic inertia, so the spin needs
    no orientation); returns (sum |f|, max accumulated displacement). ``gs`` (>= 1, n)
    is scratch."""
    vf, wf, ff, tf = v.reshape(-1), om.reshape(-1), f.reshape(-1), tq.reshape(-1)
    fn = gs[0]
    n = disp.shape[0]
    for p in range(n):
        fn[p] = math.sqrt(ff[3 * p] ** 2 + ff[3 * p + 1] ** 2 + ff[3 * p + 2] ** 2)
        for c in range(3):
            q = 3 * p + c
            vf[q] += damped(ff[q], vf[q], damp) * invm[p] * dt
            wf[q] += damped(tf[q], wf[q], damp) * invI[p] * dt
    return tree_sum(fn, n), move3(vf, s.reshape(-1), hinv, dt, disp)


@njit(cache=True, error_model="numpy")
def fire_sums3(v, om, f, tq, invm, invI, gs):
    """(sum |f|, power ``P = f.v + tq.om``, ``v.M.v``, ``F.M^-1.F``) before a FIRE step,
    each grain's terms into the rows of ``gs`` (>= 4, n), then summed by
    :func:`dem_kernel.integrate.tree_sum` (as :func:`dem_kernel.integrate.fire_sums`)."""
    vf, wf, ff, tf = v.reshape(-1), om.reshape(-1), f.reshape(-1), tq.reshape(-1)
    fn, pw, kin, ff2 = gs[0], gs[1], gs[2], gs[3]
    n = invm.shape[0]
    for p in range(n):
        f2 = ff[3 * p] ** 2 + ff[3 * p + 1] ** 2 + ff[3 * p + 2] ** 2
        P = 0.0
        v2 = 0.0
        w2 = 0.0
        t2 = 0.0
        for c in range(3):
            q = 3 * p + c
            P += ff[q] * vf[q] + tf[q] * wf[q]
            v2 += vf[q] * vf[q]
            w2 += wf[q] * wf[q]
            t2 += tf[q] * tf[q]
        iI = invI[p]
        fn[p] = math.sqrt(f2)
        pw[p] = P
        kin[p] = v2 / invm[p] + (w2 / iI if iI > 0.0 else 0.0)
        ff2[p] = f2 * invm[p] + t2 * iI
    return tree_sum(fn, n), tree_sum(pw, n), tree_sum(kin, n), tree_sum(ff2, n)


@njit(cache=True, error_model="numpy")
def fire_move3(s, v, om, invm, invI, f, tq, hinv, dt, A, B, disp):
    """``v <- A v + B M^-1 F`` (translations and spins), then ``x += dt v``; returns the
    largest accumulated displacement."""
    vf, wf, ff, tf = v.reshape(-1), om.reshape(-1), f.reshape(-1), tq.reshape(-1)
    for p in range(invm.shape[0]):
        for c in range(3):
            q = 3 * p + c
            vf[q] = A * vf[q] + B * ff[q] * invm[p]
            wf[q] = A * wf[q] + B * tf[q] * invI[p]
    return move3(vf, s.reshape(-1), hinv, dt, disp)


@njit(cache=True, error_model="numpy")
def fire_step3(s, v, om, invm, invI, f, tq, hinv, disp, gs, dt, fire):
    """One FIRE update of an RVE; ``fire`` = (dt_c, dt_max, alpha, n_pos) (step adapted
    between dt/50 and dt_max, velocities zeroed when the power F.v turns negative; the
    update of :func:`dem_kernel.integrate.fire_coefficients`).
    Returns (sum |f|, max displacement, dt_c, alpha, n_pos)."""
    dt_c, dt_max, alpha, n_pos = fire
    sum_f, P, vmv, fmf = fire_sums3(v, om, f, tq, invm, invI, gs)
    dt_c, alpha, n_pos = fire_adapt(P, dt, dt_c, dt_max, alpha, n_pos)
    A, B = fire_coefficients(P, vmv, fmf, dt_c, alpha)
    dmax = fire_move3(s, v, om, invm, invI, f, tq, hinv, dt_c, A, B, disp)
    return sum_f, dmax, dt_c, alpha, n_pos


@njit(cache=True, error_model="numpy")
def ramp_step3(step, n_ramp, w, U, h0, a0, a1, mats, ft, npair, reach, rad, v, om):
    """Ramp step ``step`` (< n_ramp): cell ``h = F_k h0`` and its inverse, the stretch
    increment ``dU`` of the step (left stretch minus I), reach, and the tangential forces, fluctuating
    velocities and spins turned by the step's rigid rotation (they live in the turning
    RVE: a rigid rotation of a moving packing is then objective to round-off); returns
    the grain length factor ``a_k``."""
    Fk = mats[M_FK]
    Fprev_inv = mats[M_FPINV]
    G = mats[M_G]
    dR = mats[M_DR]
    dU = mats[M_DU]
    frac = (step + 1.0) / n_ramp
    ramp_F3(w, U, frac, mats[M_RK], Fk)
    matmul3_into(Fk, Fprev_inv, G)          # step increment G = F_k F_{k-1}^-1 = dR Us
    polar3_into(G, dR, mats[M_US], mats[M_TMP:M_TMP + 2])
    # slip of the step in the current frame: left stretch V = dR Us dR^T acting on the
    # current branch vectors (l_k - dR l_{k-1} = (V - I) l_k to first order); the right
    # stretch Us would mix the step's rotation into the slip, an error ~ dtheta per step
    M = mats[M_M]
    matmul3_into(dR, mats[M_US], M)
    for r in range(3):
        for c in range(3):
            dU[r, c] = M[r, 0] * dR[c, 0] + M[r, 1] * dR[c, 1] + M[r, 2] * dR[c, 2]
        dU[r, r] -= 1.0
    inv3_into(Fk, Fprev_inv)
    matmul3_into(Fk, h0, mats[M_H])
    inv3_into(mats[M_H], mats[M_HINV])
    a = a0 + frac * (a1 - a0)
    for p in range(reach.shape[0]):
        reach[p] = a * rad[p]
    turn_rows(dR, ft, npair)                # contact history turns with the rigid spin
    turn_rows(dR, v, v.shape[0])
    turn_rows(dR, om, om.shape[0])
    return a


@njit(cache=True, inline="always")
def turn_rows(Q, x, m):
    """x[k] <- Q x[k] for the first m rows of x (m, 3)."""
    for k in range(m):
        a = x[k, 0]
        b = x[k, 1]
        c = x[k, 2]
        for r in range(3):
            x[k, r] = Q[r, 0] * a + Q[r, 1] * b + Q[r, 2] * c


@njit(cache=True, error_model="numpy")
def pairs_stale3(mats, dmax, a, a_rb, rmax_ref, skin):
    """Verlet list validity (fluctuations, affine change of the cell since the rebuild,
    growth of the grains); True when it must be rebuilt."""
    M = mats[M_M]
    matmul3_into(mats[M_H], mats[M_HRBINV], M)
    defo = 0.0
    for r in range(3):
        for c in range(3):
            defo += (M[r, c] - (1.0 if r == c else 0.0)) ** 2
    defo = math.sqrt(defo)
    cut = 2.0 * a * rmax_ref + skin
    return 2.0 * dmax + defo * (cut + skin) + 2.0 * abs(a - a_rb) * rmax_ref > skin


@njit(cache=True, error_model="numpy")
def rebuild3(s, rad, pi, pj, ft, npair, ws, a, skin):
    """Rebuild the Verlet list at grain factor ``a`` (``ws`` worker scratch); remembers
    the cell of the rebuild and clears the displacements. Returns the pair count
    (negative: a status)."""
    f, tq, disp, reach, ti, tj, tft, head, nxt, mats = ws
    for p in range(s.shape[0]):
        reach[p] = a * rad[p]
        disp[p] = 0.0
    npair = rebuild_pairs3(s, reach, mats[M_H], skin, pi, pj, ft, npair, ti, tj, tft,
                           head, nxt)
    mats[M_HRB][:, :] = mats[M_H]
    inv3_into(mats[M_HRB], mats[M_HRBINV])
    return npair


@njit(cache=True, inline="always")
def shared_rows(w, n, cap, work):
    """The three uses of worker ``w``'s array ``work.pw`` (rows of one length,
    C-contiguous views; live one after the other in a step): the force loop's
    :data:`SPHERE_ROWS` per-pair rows (their length is its tile), the four per-grain
    rows of the grain sums (``row_length(n)`` apart, off multiples of 4 KiB) and the
    rebuild's springs (cap, 3)."""
    P = work.pw[w]
    flat = P.reshape(-1)
    ln = row_length(n)
    return (P[:SPHERE_ROWS], flat[:4 * ln].reshape(4, ln),
            flat[:3 * cap].reshape(cap, 3))


@njit(cache=True, inline="always")
def worker_view3(w, n, cap, work):
    """Scratch of worker ``w`` cut to an RVE of ``n`` spheres and ``cap`` pair slots:
    f, tq, disp, reach, ti, tj, the rebuild's springs (:func:`shared_rows`), head, nxt,
    mats."""
    return (work.f[w, :n], work.tq[w, :n], work.disp[w, :n], work.reach[w, :n],
            work.ti[w, :cap], work.tj[w, :cap], shared_rows(w, n, cap, work)[2],
            work.head[w], work.nxt[w, :n], work.mats[w])


@njit(cache=True, error_model="numpy")
def start_rve3(ws, h0, a0, s, rad, pi, pj, ft, npair, skin):
    """Cell, inverse, zero stretch increment, F_prev^-1 = I and the pair list of an RVE
    before its first step; returns the pair count (negative: a status)."""
    mats = ws[9]
    mats[M_H][:, :] = h0
    inv3_into(mats[M_H], mats[M_HINV])
    mats[M_DU][:, :] = 0.0
    mats[M_FPINV][:, :] = 0.0
    for c in range(3):
        mats[M_FPINV][c, c] = 1.0
    return rebuild3(s, rad, pi, pj, ft, npair, ws, a0, skin)


@njit(cache=True, error_model="numpy")
def relax_rve3(r, w, grains, st, load, ctl, work):
    """Ramp the load of RVE ``r`` onto it and relax it to equilibrium with the scratch of
    worker ``w`` (tables of :func:`dem_kernel.batch_kernels.relax_batch`); the ramp uses the damped leapfrog,
    the relaxation ``ctl.scheme`` (0 leapfrog, 1 FIRE). Writes the final cell to
    ``st.h[r]``. Returns (status, steps, npair, ratio)."""
    p0, p1 = grains.poff[r], grains.poff[r + 1]
    c0, c1 = grains.coff[r], grains.coff[r + 1]
    s, rad, invm, invI = st.s[p0:p1], grains.rad[p0:p1], grains.invm[p0:p1], grains.invI[p0:p1]
    v, om = work.v[w, :p1 - p0], work.om[w, :p1 - p0]
    v[:, :] = 0.0                        # an apply starts at rest
    om[:, :] = 0.0
    pi, pj, ft = st.pi[c0:c1], st.pj[c0:c1], st.ft[c0:c1]
    n = p1 - p0
    ws = worker_view3(w, n, c1 - c0, work)
    f, tq, disp, reach, mats = ws[0], ws[1], ws[2], ws[3], ws[9]
    n_ramp = load.n_ramp[r]
    dt = grains.dt[r]
    skin = grains.skin[r]
    a = load.a0[r]
    npair = start_rve3(ws, load.h_start[r], a, s, rad, pi, pj, ft, st.npair[r], skin)
    if npair < 0:
        return npair, 0, 0, 0.0
    a_rb = a
    rmax_ref, rmean_ref = grain_scales(rad)
    f_gas = ctl.gas_tol * ctl.kn * rmean_ref      # contact force per grain of a gas
    dmax = 0.0
    ratio = 0.0
    steps = 0
    status = STATUS_NOT_CONVERGED
    dt_prev = dt
    fire = (dt, ctl.dt_max_factor * dt, 0.1, 0)     # FIRE: dt_c, dt_max, alpha, n_pos
    W, gs, _ = shared_rows(w, n, 0, work)   # rows of the force loop, of the grain sums
    for step in range(ctl.max_steps):
        steps = step + 1
        if step < n_ramp:
            a = ramp_step3(step, n_ramp, load.w[r], load.U[r], load.h_start[r],
                           load.a0[r], load.a1[r], mats, ft, npair, reach, rad, v, om)
        elif step == n_ramp:
            mats[M_DU][:, :] = 0.0
        if pairs_stale3(mats, dmax, a, a_rb, rmax_ref, skin):
            npair = rebuild3(s, rad, pi, pj, ft, npair, ws, a, skin)
            if npair < 0:
                return npair, step, 0, ratio
            dmax = 0.0
            a_rb = a
        law = (ctl.kn, ctl.kt, ctl.mu, dt_prev)
        sum_fc, n_c, max_pen = compute_forces3(s, v, om, rad, pi, pj, ft, npair, mats[M_H],
                                               mats[M_DU], a, law, f, tq, W)
        if ctl.scheme == 0 or step < n_ramp:
            sum_f, dmax = leapfrog3(s, v, om, invm, invI, f, tq, mats[M_HINV], ctl.damp,
                                    dt, disp, gs)
            dt_prev = dt
        else:
            sum_f, dmax, dt_c, alpha, n_pos = fire_step3(s, v, om, invm, invI, f, tq,
                                                         mats[M_HINV], disp, gs, dt, fire)
            fire = (dt_c, fire[1], alpha, n_pos)
            dt_prev = dt_c
        status, ratio = step_status(step, n, sum_f, sum_fc, n_c, max_pen, n_ramp,
                                    ctl.min_steps, ctl.ftol, f_gas)
        if status != STATUS_NOT_CONVERGED:
            break
    st.h[r][:, :] = mats[M_H]
    return status, steps, npair, ratio
