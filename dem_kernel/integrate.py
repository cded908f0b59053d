"""Explicit quasi-static relaxation of RVEs: contact forces, damped leapfrog, load ramps.

One DEM step of an RVE:

1. (ramp steps only) cell ``h = F_k h0`` with ``F_k = R(k theta/n) (I + k/n (U - I))``,
   grain lengths scaled by ``a_k = a0 + k/n (a1 - a0)`` (Eq. 16), orientations turned by
   the rigid spin of the step;
2. contact forces (linear spring-slider, Coulomb limit), see ``compute_forces``;
3. non-viscous local damping (Cundall) and leapfrog update, positions advanced in
   fractional coordinates ``s += h^-1 v dt``.

Equilibrium: unbalanced-force ratio mean|sum of forces on a particle| / mean|contact
force| < ftol, tested after the ramp.
"""
from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from .cell import image, inv2_into, polar2_into, ramp_F
from .contacts import STATUS_NOT_CONVERGED, STATUS_OK, STATUS_UNSTABLE, rebuild_pairs
from .geometry import (KIND_DISK, KIND_SUPERELLIPSE, branch, contact_disk,  # noqa: F401
                       disk_overlap, pair_geometry, shape_slices)
from .warm_contact import EP_ROWS, contact_warm_cs, ellipse_pass, ellipse_pass_newton, rotate

_FAST = {"nsz", "arcp", "contract", "afn", "reassoc"}


#: exact cos/sin of an orientation at least every this many incremental updates
RESYNC = 64


@njit(cache=True, error_model="numpy")
def orientations(th, cs):
    """cos and sin of every grain's orientation in ``cs[:, :2]`` (once per DEM step).

    ``cs`` (n, 4) also holds the angle they belong to and a count: a grain that turned by
    less than 1e-3 rad since is updated by a rotation (Taylor to 1e-20, no cos/sin), and
    recomputed exactly every ``RESYNC`` updates (the rotations' rounding stays ~1e-15);
    ``cs[:, 2]`` NaN forces the exact values.
    """
    for p in range(th.shape[0]):
        t = th[p]
        d = t - cs[p, 2]
        if d == 0.0:
            continue
        if abs(d) < 1e-3 and cs[p, 3] < RESYNC:
            c, sn = rotate(cs[p, 0], cs[p, 1], d)
            cs[p, 3] += 1.0
        else:
            c = math.cos(t)
            sn = math.sin(t)
            cs[p, 3] = 0.0
        cs[p, 0] = c
        cs[p, 1] = sn
        cs[p, 2] = t


# The superellipse geometry (``warm_prepare``, ``superellipse_geometry`` and
# ``warm_contact.ellipse_pass``) is compiled without fastmath flags: with them its results
# differed in the last bits between a process that had compiled the kernels and one that
# loaded them from Numba's cache (and then the relaxations took other paths), which
# made a resumed run or another MPI rank disagree with the first one
# (tests/dem/test_numba_cache.py::test_ellipse_bits_do_not_depend_on_the_cache; about 4 %
# of the ellipse throughput). The contact law (``pair_forces``) and the disk and sphere
# kernels keep them: they call no other compiled function that is not inlined.
@njit(cache=True, error_model="numpy")
def warm_prepare(s, h, th, rx, ry, ep, a, pi, pj, npair, psi, cs, w):
    """Per DEM step, before the force loop of superellipses: orientations, branch
    vectors (rows 0-1 of ``w``) and, when every grain is an ellipse, the gathered inputs
    and results of ``ellipse_pass`` (otherwise ``done`` = 0 for every pair)."""
    orientations(th, cs)
    all_ellipses = True
    for p in range(ep.shape[0]):
        if ep[p] != 1.0:
            all_ellipses = False
    for k in range(npair):
        i, j, lx, ly = branch(k, pi, pj, s, h)
        w[0, k] = lx
        w[1, k] = ly
        w[19, k] = 0.0
        if all_ellipses:
            w[2, k] = psi[k, 0]
            w[3, k] = psi[k, 1]
            w[4, k] = cs[i, 0]
            w[5, k] = cs[i, 1]
            w[6, k] = cs[j, 0]
            w[7, k] = cs[j, 1]
            w[8, k] = a * rx[i]
            w[9, k] = a * ry[i]
            w[10, k] = a * rx[j]
            w[11, k] = a * ry[j]
    if all_ellipses:
        ellipse_pass(w, npair)
        left = 0                        # pairs the first pass left
        for k in range(npair):
            left += w[19, k] == 0.0
        if 8 * left > npair:            # grains on the move: the two-evaluation pass
            ellipse_pass_newton(w, npair)


@njit(cache=True, error_model="numpy")
def superellipse_geometry(s, h, th, rx, ry, ep, a, pi, pj, npair, psi, reach, cs, w):
    """Contact geometry of every superellipse pair of an RVE into the rows of ``w``:
    branch vector (rows 0-1), overlap, normal, contact arms ``r_i`` (rows 12-16) and
    ``r_j`` (rows 2-3); overlap <= 0: no contact.

    Pairs outside the bounding circles ``reach`` (current lengths) are rejected first
    (their cache ``psi`` is cleared); ellipse pairs that ``ellipse_pass`` settled keep its
    result; the others are solved by ``contact_warm_cs``, warm-started from ``psi``
    (updated here)."""
    warm_prepare(s, h, th, rx, ry, ep, a, pi, pj, npair, psi, cs, w)
    for k in range(npair):
        i = pi[k]
        j = pj[k]
        lx = w[0, k]
        ly = w[1, k]
        rs = reach[i] + reach[j]
        if lx * lx + ly * ly >= rs * rs:
            psi[k, 0] = math.nan
            w[12, k] = -1.0
            continue
        if w[19, k] == 1.0:
            psi[k, 0] = w[17, k]
            psi[k, 1] = w[18, k]
            w[2, k] = w[15, k] - lx
            w[3, k] = w[16, k] - ly
            continue
        delta, nx, ny, rix, riy, rjx, rjy, cx, cy = contact_warm_cs(
            lx, ly, cs[i, 0], cs[i, 1], a * rx[i], a * ry[i], ep[i],
            cs[j, 0], cs[j, 1], a * rx[j], a * ry[j], ep[j], psi[k, 0], psi[k, 1])
        psi[k, 0] = cx
        psi[k, 1] = cy
        w[12, k] = delta
        w[13, k] = nx
        w[14, k] = ny
        w[15, k] = rix
        w[16, k] = riy
        w[2, k] = rjx
        w[3, k] = rjy


@njit(cache=True, inline="always", error_model="numpy")
def contact_force(ft_k, delta, nx, ny, dux, duy, law):
    """Linear spring-slider of one touching contact: ``fn = kn * overlap``, tangential
    ``fs <- fs - kt * du_t`` clipped to ``|fs| <= mu fn`` (``law`` = (kn, kt, mu, dt));
    returns (fn, fs, Fx, Fy), the force on j from i in (Fx, Fy)."""
    kn, kt, mu = law[0], law[1], law[2]
    tx = -ny
    ty = nx
    fn = kn * delta
    fs = ft_k - kt * (dux * tx + duy * ty)
    fmax = mu * fn
    fs = min(max(fs, -fmax), fmax)      # Coulomb limit, branch-free (sliding is random)
    return fn, fs, fn * nx + fs * tx, fn * ny + fs * ty


@njit(cache=True, inline="always", error_model="numpy")
def touch(k, i, j, l, geo, v, om, ft, dU, law, f, tq, stats):
    """Contact law of the touching pair k of grains i, j (branch vector ``l``, geometry
    ``geo`` = (overlap, nx, ny, r_ix, r_iy, r_jx, r_jy)): updates ``ft[k]`` and adds the
    force on j from i, and its reaction, to ``f`` and ``tq``.

    The tangential increment is the relative displacement of the contact point of j with
    respect to that of i over the step: affine part ``(U_step - I) l`` plus the grains'
    translations and spins times ``dt`` (``law[3]``).

    ``stats`` = (sum of |F|, touching contacts, largest (overlap / |l|)^2) so far;
    returns it with this contact added.
    """
    lx, ly = l
    delta, nx, ny, rix, riy, rjx, rjy = geo
    dt = law[3]
    dux = dU[0, 0] * lx + dU[0, 1] * ly + (v[j, 0] - v[i, 0] - om[j] * rjy + om[i] * riy) * dt
    duy = dU[1, 0] * lx + dU[1, 1] * ly + (v[j, 1] - v[i, 1] + om[j] * rjx - om[i] * rix) * dt
    fn, fs, Fx, Fy = contact_force(ft[k], delta, nx, ny, dux, duy, law)
    ft[k] = fs
    f[j, 0] += Fx
    f[j, 1] += Fy
    f[i, 0] -= Fx
    f[i, 1] -= Fy
    tq[j] += rjx * Fy - rjy * Fx
    tq[i] -= rix * Fy - riy * Fx
    sum_fc, n_c, max_pen = stats
    l2 = lx * lx + ly * ly
    if delta * delta > max_pen * l2:      # a division only for a new maximum
        max_pen = delta * delta / l2
    return sum_fc + math.sqrt(fn * fn + fs * fs), n_c + 1, max_pen


#: rows of the per-pair work array of :func:`disk_forces`
DISK_ROWS = 15


@njit(cache=True, inline="always")
def row_length(cap):
    """Length of the rows of a per-pair work array for ``cap`` pairs: a multiple of 8
    that is not a multiple of 512, so that the rows do not start 4 KiB apart (loads of
    one row and stores to another would alias in the cache: 3x slower, measured)."""
    m = (cap + 7) // 8 * 8
    return m + 8 if m % 512 == 0 else m


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def disk_forces(s, v, om, rx, pi, pj, ft, npair, h, dU, a, law, f, tq, W):
    """Contact forces of a disk RVE into ``f`` (n, 2) and ``tq`` (n,) (zeroed here); see
    :func:`compute_forces`. ``W`` (:data:`DISK_ROWS`, >= npair) is scratch.

    Three passes over the pairs, so that the middle one, the geometry and the contact
    law, has no indexed load or store and compiles to SIMD code (1.4x the fused loop
    it replaces, measured on the 400-disk packing; docs/performance.md):

    1. :func:`gather_disks`: each pair's inputs into rows of ``W``;
    2. :func:`disk_law`: minimum image, overlap, normal, contact arms and
       :func:`contact_force` for every pair, branch-free (a pair that does not touch
       gets zero force and zero spring);
    3. :func:`scatter_disks`: the forces and torques onto the grains, in pair order (the
       sums are those of a single loop), and the statistics of the touching contacts.
    """
    gather_disks(s, v, om, rx, pi, pj, ft, npair, a, W)
    disk_law(W, npair, h, dU, law)
    return scatter_disks(pi, pj, ft, npair, W, f, tq)


@njit(cache=True, inline="always")
def disk_rows(W):
    """The rows of :func:`disk_forces`' work array: fractional branch (2), radii (2),
    relative velocity (2), spins (2), spring force; force on j (2), torques of i and j,
    |contact force|, (overlap / distance)^2 (-1: no contact)."""
    return (W[0], W[1], W[2], W[3], W[4], W[5], W[6], W[7], W[8], W[9], W[10], W[11],
            W[12], W[13], W[14])


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FAST)
def gather_disks(s, v, om, rx, pi, pj, ft, npair, a, W):
    """Pass 1 of :func:`disk_forces`: the inputs of every pair into rows of ``W``. The
    indices are used unsigned: Numba then emits no wrap-around of negative indices,
    which cost as much as the arithmetic."""
    d0, d1, ri_, rj_, dvx, dvy, omi, omj, fs_ = disk_rows(W)[:9]
    cur = -1
    si0 = si1 = ri = vi0 = vi1 = oi = 0.0
    for k in range(npair):
        if pi[k] != cur:            # grain i's values once for its run of pairs
            cur = pi[k]
            i = np.uint64(cur)
            si0, si1, ri, vi0, vi1, oi = s[i, 0], s[i, 1], a * rx[i], v[i, 0], v[i, 1], om[i]
        j = np.uint64(pj[k])
        d0[k] = s[j, 0] - si0
        d1[k] = s[j, 1] - si1
        ri_[k] = ri
        rj_[k] = a * rx[j]
        dvx[k] = v[j, 0] - vi0
        dvy[k] = v[j, 1] - vi1
        omi[k] = oi
        omj[k] = om[j]
        fs_[k] = ft[k]


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FAST)
def disk_law(W, npair, h, dU, law):
    """Pass 2 of :func:`disk_forces`: geometry (``contact_disk`` without its branch) and
    contact law of every pair, rows of ``W`` in, rows out; no indexed access, so LLVM
    vectorises it."""
    dt = law[3]
    h00, h01, h10, h11 = h[0, 0], h[0, 1], h[1, 0], h[1, 1]
    u00, u01, u10, u11 = dU[0, 0], dU[0, 1], dU[1, 0], dU[1, 1]
    d0, d1, ri_, rj_, dvx, dvy, omi, omj, fs_, fx_, fy_, ti_, tj_, fc_, pen_ = disk_rows(W)
    for k in range(npair):
        lx, ly = image(d0[k], d1[k], h00, h01, h10, h11)
        d2 = lx * lx + ly * ly
        rs = ri_[k] + rj_[k]
        touching = d2 < rs * rs
        delta, nx, ny, rix, riy, rjx, rjy = disk_overlap(lx, ly, ri_[k], rj_[k])
        dux = u00 * lx + u01 * ly + (dvx[k] - omj[k] * rjy + omi[k] * riy) * dt
        duy = u10 * lx + u11 * ly + (dvy[k] + omj[k] * rjx - omi[k] * rix) * dt
        fn, fs, Fx, Fy = contact_force(fs_[k], delta, nx, ny, dux, duy, law)
        fs_[k] = fs if touching else 0.0
        fx_[k] = Fx if touching else 0.0
        fy_[k] = Fy if touching else 0.0
        ti_[k] = (rix * Fy - riy * Fx) if touching else 0.0
        tj_[k] = (rjx * Fy - rjy * Fx) if touching else 0.0
        fc_[k] = math.sqrt(fn * fn + fs * fs)
        pen_[k] = delta * delta / d2 if touching else -1.0


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FAST)
def scatter_disks(pi, pj, ft, npair, W, f, tq):
    """Pass 3 of :func:`disk_forces`: new springs into ``ft``, forces and torques of the
    touching pairs onto their grains; returns (sum |f|, touching, max overlap/distance)."""
    fs_, fx_, fy_, ti_, tj_, fc_, pen_ = disk_rows(W)[8:]
    f[:, :] = 0.0
    tq[:] = 0.0
    sum_fc = 0.0
    n_c = 0
    max_pen = 0.0
    for k in range(npair):
        ft[k] = fs_[k]
        if pen_[k] < 0.0:
            continue
        i = np.uint64(pi[k])
        j = np.uint64(pj[k])
        f[j, 0] += fx_[k]
        f[j, 1] += fy_[k]
        f[i, 0] -= fx_[k]
        f[i, 1] -= fy_[k]
        tq[j] += tj_[k]
        tq[i] -= ti_[k]
        sum_fc += fc_[k]
        n_c += 1
        max_pen = max(max_pen, pen_[k])
    return sum_fc, n_c, math.sqrt(max_pen)


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def pair_forces(pi, pj, v, om, ft, npair, dU, law, w, f, tq):
    """Contact forces from the per-pair geometry rows of ``w``
    (:func:`superellipse_geometry`) into ``f`` (n, 2) and ``tq`` (n,) (zeroed here)."""
    f[:, :] = 0.0
    tq[:] = 0.0
    stats = (0.0, 0, 0.0)
    for k in range(npair):
        if w[12, k] <= 0.0:
            ft[k] = 0.0
            continue
        geo = (w[12, k], w[13, k], w[14, k], w[15, k], w[16, k], w[2, k], w[3, k])
        stats = touch(k, pi[k], pj[k], (w[0, k], w[1, k]), geo, v, om, ft, dU, law,
                           f, tq, stats)
    return stats[0], stats[1], math.sqrt(stats[2])


@njit(cache=True, error_model="numpy")
def compute_forces(kind, g, ws, sc, npair, h, dU, a, law):
    """Contact forces of one RVE (``g`` :data:`RVEView`) into the force and torque rows
    ``f`` (n, 2), ``tq`` (n,) of the worker scratch ``ws`` (``worker_view``).

    Normal: ``fn = kn * overlap``, the overlap of the shapes scaled by ``a`` (Eq. 16): the
    thermally induced force (Eq. 14, rebuilt) is the contact law on expanded grains.
    Tangential (incremental linear spring with Coulomb slider, no cohesion):
    ``fs <- fs - kt * du_t`` clipped to ``|fs| <= mu fn``; ``du_t`` is the
    tangential relative displacement of the contact points over the step: affine part
    ``(U_step - I) l`` (the rigid spin of the step produces no slip) plus the fluctuating
    translations and spins times ``dt``. ``law`` = (kn, kt, mu, dt).

    Disks: :func:`disk_forces` (the pair rows ``ws[11]``). Superellipses: the geometry of every
    pair first (:func:`superellipse_geometry`, warm-started normals ``ws.psi``, current
    bounding radii ``ws.reach``, ``sc`` :data:`WarmScratch`), then the contact law
    (:func:`pair_forces`). The kernels take flat arrays: a tuple argument in the force
    loop costs ~20-40 % of the ellipse throughput (measured).

    Returns
    -------
    sum_fc : float   sum of |contact force| over touching contacts
    n_c : int        number of touching contacts
    max_pen : float  largest overlap / centre distance
    """
    if kind == KIND_DISK:
        return disk_forces(g.s, g.v, g.om, g.rx, g.pi, g.pj, g.ft, npair, h, dU, a, law,
                           ws[0], ws[1], ws[11])
    superellipse_geometry(g.s, h, g.th, g.rx, g.ry, g.ep, a, g.pi, g.pj, npair, ws[10],
                          ws[3], sc.cs, sc.wp)
    return pair_forces(g.pi, g.pj, g.v, g.om, g.ft, npair, dU, law, sc.wp, ws[0], ws[1])


@njit(cache=True, error_model="numpy")
def largest(x):
    """Largest entry of ``x`` (>= 0; 0 when empty): a loop of its own, so that the max
    (which LLVM vectorises only without NaNs) keeps no grain pass scalar."""
    m = 0.0
    for p in range(x.shape[0]):
        m = max(m, x[p])
    return m


@njit(cache=True, inline="always", error_model="numpy")
def move(vf, sf, th, om, hinv, dt, disp):
    """Advance the grains by their velocities over dt (positions in fractional
    coordinates, wrapped into the cell; ``vf``, ``sf`` the flat (2 n,) views of the
    velocities and positions) and add the displacements to ``disp``; returns the
    largest displacement since the last pair-list rebuild.

    The grain loops take flat views, indexed ``2 p`` and ``2 p + 1``: on an (n, 2)
    array the row stride is a run-time value and LLVM's vectoriser then keeps the loop
    scalar (1.5 -> 0.6 us for this pass and 1.9 -> 1.0 us for :func:`fire_sums` and its
    tree sums on 400 disks, measured)."""
    h00, h01, h10, h11 = hinv[0, 0], hinv[0, 1], hinv[1, 0], hinv[1, 1]
    for p in range(th.shape[0]):
        dx = vf[2 * p] * dt
        dy = vf[2 * p + 1] * dt
        s0 = sf[2 * p] + h00 * dx + h01 * dy
        s1 = sf[2 * p + 1] + h10 * dx + h11 * dy
        sf[2 * p] = s0 - math.floor(s0)
        sf[2 * p + 1] = s1 - math.floor(s1)
        th[p] += om[p] * dt
        disp[p] += math.sqrt(dx * dx + dy * dy)
    return largest(disp)


@njit(cache=True, inline="always")
def damped(x, vel, damp):
    """Local non-viscous damping of one component: ``x - damp |x| sign(vel)``
    (branch-free: the signs of the velocities are unpredictable); shared by 2D and 3D."""
    return x - damp * abs(x) * ((vel > 0.0) - (vel < 0.0))


@njit(cache=True, inline="always", error_model="numpy")
def add_into(x, y):
    """x += y, element by element."""
    for i in range(x.shape[0]):
        x[i] += y[i]


@njit(cache=True, error_model="numpy")
def tree_sum(x, n):
    """Sum of ``x[:n]`` by pairwise halving, overwriting ``x``: the upper half added onto
    the lower one until one entry is left.

    The grain loops' sums (Eq. 17's unbalanced force, FIRE's power) are formed this way
    rather than as ``s += x[p]``: the halvings are element-wise loops that compile to
    SIMD code without fast-math flags, so the order of the additions is fixed by ``n``
    alone. A reduction vectorised under ``reassoc`` gave other last bits in a process
    that compiled the kernels than in one that loaded them from Numba's cache (likely,
    not proven: the copies of a function compiled alone and inside its callers
    reassociate differently; tests/dem/test_numba_cache.py), and through FIRE's velocity
    update those bits changed the relaxation. Pairwise summation is also the more
    accurate one."""
    m = n
    while m > 1:
        h = m // 2
        add_into(x[:h], x[m - h:m])
        m -= h
    return x[0] if n > 0 else 0.0


@njit(cache=True, error_model="numpy")
def leapfrog(s, v, th, om, invm, invI, f, tq, hinv, damp, dt, disp, gs):
    """Damped leapfrog update of one RVE; returns (sum |f|, max accumulated displacement).
    ``gs`` (>= 1, n) is scratch.

    Local non-viscous damping: ``F_d = F - damp |F| sign(v)`` per component (also for the
    torque).
    """
    vf = v.reshape(-1)
    ff = f.reshape(-1)
    fn = gs[0]
    n = th.shape[0]
    for p in range(n):
        fx = ff[2 * p]
        fy = ff[2 * p + 1]
        fn[p] = math.sqrt(fx * fx + fy * fy)
        vf[2 * p] += damped(fx, vf[2 * p], damp) * invm[p] * dt
        vf[2 * p + 1] += damped(fy, vf[2 * p + 1], damp) * invm[p] * dt
        om[p] += damped(tq[p], om[p], damp) * invI[p] * dt
    return tree_sum(fn, n), move(vf, s.reshape(-1), th, om, hinv, dt, disp)


@njit(cache=True, error_model="numpy")
def fire_sums(v, om, f, tq, invm, invI, gs):
    """The grain sums a FIRE step needs, at the velocities before the step:
    (sum |f|, power ``P = f.v + tq om``, ``v.M.v``, ``F.M^-1.F``; rotations locked where
    ``invI`` = 0). Each grain's terms go to the rows of ``gs`` (>= 4, n), then
    :func:`tree_sum` adds them."""
    vf = v.reshape(-1)
    ff = f.reshape(-1)
    n = om.shape[0]
    fn, pw, kin, ff2 = gs[0], gs[1], gs[2], gs[3]
    for p in range(n):
        fx = ff[2 * p]
        fy = ff[2 * p + 1]
        vx = vf[2 * p]
        vy = vf[2 * p + 1]
        t = tq[p]
        w = om[p]
        iI = invI[p]
        f2 = fx * fx + fy * fy
        fn[p] = math.sqrt(f2)
        pw[p] = fx * vx + fy * vy + t * w
        kin[p] = (vx * vx + vy * vy) / invm[p] + (w * w / iI if iI > 0.0 else 0.0)
        ff2[p] = f2 * invm[p] + t * t * iI
    return tree_sum(fn, n), tree_sum(pw, n), tree_sum(kin, n), tree_sum(ff2, n)


@njit(cache=True, error_model="numpy")
def fire_move(s, v, th, om, invm, invI, f, tq, hinv, dt, A, B, disp):
    """``v <- A v + B M^-1 F`` (translations and spins), then ``x += dt v``; returns the
    largest accumulated displacement."""
    vf = v.reshape(-1)
    ff = f.reshape(-1)
    for p in range(om.shape[0]):
        vf[2 * p] = A * vf[2 * p] + B * ff[2 * p] * invm[p]
        vf[2 * p + 1] = A * vf[2 * p + 1] + B * ff[2 * p + 1] * invm[p]
        om[p] = A * om[p] + B * tq[p] * invI[p]
    return move(vf, s.reshape(-1), th, om, hinv, dt, disp)


@njit(cache=True, inline="always")
def fire_coefficients(P, vmv, fmf, dt_c, alpha):
    """One FIRE velocity update as ``v <- A v + B M^-1 F`` (Bitzek et al. 2006;
    semi-implicit Euler as in FIRE 2.0, Guénolé et al. 2020); shared by 2D and 3D.

    P > 0: ``v' = v + dt_c M^-1 F``, then ``v <- (1 - alpha) v' + alpha |v'| F^`` in the
    kinetic-energy metric, where ``|v'|^2 = v.M.v + 2 dt_c P + dt_c^2 F.M^-1.F``
    (``M M^-1 F = F``), so one pass over the grains before the update gives every sum.
    P <= 0: the velocities are zeroed and no mixing: ``v <- dt_c M^-1 F``.
    """
    if P <= 0.0:
        return 0.0, dt_c
    if fmf <= 0.0:                  # no force acts: nothing to mix with
        return 1.0, dt_c
    vv = vmv + 2.0 * dt_c * P + dt_c * dt_c * fmf
    cf = alpha * math.sqrt(vv / fmf)
    return 1.0 - alpha, (1.0 - alpha) * dt_c + cf


@njit(cache=True, error_model="numpy")
def rebuild_warm(s, reach, h, skin, pi, pj, ft, npair, tmp, head, nxt, psi, keep):
    """``rebuild_pairs`` that also carries the warm-start cache ``psi`` of every pair
    found again (the lists are sorted by (i, j): a merge); new pairs get NaN.
    ``tmp`` = (tmp_i, tmp_j, tmp_ft) scratch of ``rebuild_pairs``; ``keep`` = (keep_i,
    keep_j (cap,), keep_psi (cap, 2)) scratch."""
    tmp_i, tmp_j, tmp_ft = tmp
    keep_i, keep_j, keep_psi = keep
    for k in range(npair):
        keep_i[k] = pi[k]
        keep_j[k] = pj[k]
        keep_psi[k, 0] = psi[k, 0]
        keep_psi[k, 1] = psi[k, 1]
    nnew = rebuild_pairs(s, reach, h, skin, pi, pj, ft, npair, tmp_i, tmp_j, tmp_ft,
                         head, nxt)
    a = 0
    for k in range(nnew):
        psi[k, 0] = math.nan
        while a < npair and (keep_i[a] < pi[k] or (keep_i[a] == pi[k] and keep_j[a] < pj[k])):
            a += 1
        if a < npair and keep_i[a] == pi[k] and keep_j[a] == pj[k]:
            psi[k, 0] = keep_psi[a, 0]
            psi[k, 1] = keep_psi[a, 1]
    return nnew


@njit(cache=True, error_model="numpy")
def set_reach(reach, reach_ref, a):
    for p in range(reach.shape[0]):
        reach[p] = a * reach_ref[p]


#: one RVE's views of the batch arrays (``rve_view``)
RVEView = namedtuple("RVEView", "s v th om rx ry ep reach_ref invm invI pi pj ft")

#: one worker's scratch, cut to an RVE (``worker_view``), and the superellipse scratch
#: of ``relax_rve``: cs (n, 4) cos/sin of the orientations, keep_i, keep_j (cap,),
#: keep_psi (cap, 2) the old pair list and cache of a rebuild, wp (EP_ROWS, cap) the
#: per-pair rows of ``ellipse_pass`` (length 1 for disks)
WarmScratch = namedtuple("WarmScratch", "cs keep_i keep_j keep_psi wp")


@njit(cache=True, inline="always")
def rve_view(r, grains, st, v, om):
    """Views of RVE ``r`` of the grain table and the trial state, with the velocities
    ``v`` (n, 2), ``om`` (n,) of its worker."""
    p0 = grains.poff[r]
    p1 = grains.poff[r + 1]
    c0 = grains.coff[r]
    c1 = grains.coff[r + 1]
    ry_r, ep_r = shape_slices(grains.kind, grains.ry, grains.ep, p0, p1)
    return RVEView(st.s[p0:p1], v, st.th[p0:p1], om,
                   grains.rx[p0:p1], ry_r, ep_r, grains.reach_ref[p0:p1],
                   grains.invm[p0:p1], grains.invI[p0:p1], st.pi[c0:c1], st.pj[c0:c1],
                   st.ft[c0:c1])


@njit(cache=True, inline="always")
def worker_view(w, n, c0, c1, work):
    """Scratch of worker ``w`` (:class:`~dem_kernel.tables.Workspace`) for an RVE of
    ``n`` grains and the trial pair slots ``c0:c1``; the warm-start normals ``psi`` are
    the RVE's own (per trial slot: what the relaxation leaves there, the homogenisation
    of the same update starts from)."""
    cap = c1 - c0
    return (work.f[w, :n], work.tq[w, :n], work.disp[w, :n], work.reach[w, :n],
            work.ti[w, :cap], work.tj[w, :cap], work.tft[w, :cap], work.head[w],
            work.nxt[w, :n], work.mats[w], work.psi[c0:c1], work.pw[w], work.gs[w])


@njit(cache=True, error_model="numpy")
def warm_scratch(kind, n, pi):
    """:data:`WarmScratch` of an RVE (16 B per grain for cos/sin, the only allocation
    that grows with the grains; length 1 for disks)."""
    cs = np.full((n if kind != KIND_DISK else 1, 4), np.nan)
    ncap = pi.shape[0] if kind != KIND_DISK else 1
    return WarmScratch(cs, np.empty(ncap, pi.dtype), np.empty(ncap, pi.dtype),
                       np.empty((ncap, 2)), np.empty((EP_ROWS, ncap)))


@njit(cache=True, error_model="numpy")
def refresh_pairs(kind, g, ws, h, skin, npair, sc):
    """Rebuild the Verlet list of an RVE (``g`` :data:`RVEView`, ``ws`` worker scratch,
    ``sc`` :data:`WarmScratch`; superellipses keep their warm cache); returns the new
    pair count (negative: overflow)."""
    f, tq, disp, reach, tmp_i, tmp_j, tmp_ft, head, nxt, mats, psi, pw, gs = ws
    if kind == KIND_DISK:
        return rebuild_pairs(g.s, reach, h, skin, g.pi, g.pj, g.ft, npair,
                             tmp_i, tmp_j, tmp_ft, head, nxt)
    return rebuild_warm(g.s, reach, h, skin, g.pi, g.pj, g.ft, npair,
                        (tmp_i, tmp_j, tmp_ft), head, nxt, psi,
                        (sc.keep_i, sc.keep_j, sc.keep_psi))


@njit(cache=True, error_model="numpy")
def start_rve(kind, g, ws, h0, a0, skin, npair, sc):
    """Cell, reach, displacements and pair list of an RVE before its first step;
    returns the pair count (negative: overflow)."""
    mats = ws[9]
    h = mats[0]
    mats[6][:, :] = 0.0
    h[:, :] = h0
    inv2_into(h, mats[1])
    set_reach(ws[3], g.reach_ref, a0)
    disp = ws[2]
    for p in range(g.s.shape[0]):
        disp[p] = 0.0
    npair = rebuild_pairs(g.s, ws[3], h, skin, g.pi, g.pj, g.ft, npair, ws[4], ws[5],
                          ws[6], ws[7], ws[8])
    if npair < 0:
        return npair
    if kind != KIND_DISK:
        psi = ws[10]
        for k in range(npair):
            psi[k, 0] = math.nan
    mats[7][:, :] = h
    inv2_into(mats[7], mats[8])
    Fprev_inv = mats[3]
    Fprev_inv[0, 0] = 1.0
    Fprev_inv[0, 1] = 0.0
    Fprev_inv[1, 0] = 0.0
    Fprev_inv[1, 1] = 1.0
    return npair


@njit(cache=True, error_model="numpy")
def ramp_step(step, n_ramp, theta, U, h0, a0, a1, mats, th, reach, reach_ref):
    """Ramp step ``step`` (< n_ramp): cell ``h = F_k h0`` and its inverse, the stretch
    increment ``dU`` (rows 0, 1, 6 of ``mats``), reach and orientations (the rigid spin
    of the step); returns the grain length factor ``a_k``."""
    h = mats[0]
    Fk = mats[2]
    Fprev_inv = mats[3]
    G = mats[4]
    Us = mats[5]
    dU = mats[6]
    frac = (step + 1.0) / n_ramp
    ramp_F(theta, U, frac, Fk)
    # step increment G = F_k F_{k-1}^-1, its stretch drives the affine slip
    for r in range(2):
        for c in range(2):
            G[r, c] = Fk[r, 0] * Fprev_inv[0, c] + Fk[r, 1] * Fprev_inv[1, c]
    dtheta = polar2_into(G, Us)
    dU[0, 0] = Us[0, 0] - 1.0
    dU[0, 1] = Us[0, 1]
    dU[1, 0] = Us[1, 0]
    dU[1, 1] = Us[1, 1] - 1.0
    inv2_into(Fk, Fprev_inv)
    for r in range(2):
        for c in range(2):
            h[r, c] = Fk[r, 0] * h0[0, c] + Fk[r, 1] * h0[1, c]
    inv2_into(h, mats[1])
    a = a0 + frac * (a1 - a0)
    set_reach(reach, reach_ref, a)
    for p in range(th.shape[0]):
        th[p] += dtheta      # particles turn with the rigid spin
    return a


@njit(cache=True, error_model="numpy")
def pairs_stale(mats, dmax, a, a_rb, rmax_ref, skin):
    """Verlet list validity: fluctuations, affine change of the cell since the rebuild
    (``mats[0] mats[8]``), growth of the grains; True when it must be rebuilt."""
    h = mats[0]
    h_rb_inv = mats[8]
    M = mats[9]
    for r in range(2):
        for c in range(2):
            M[r, c] = h[r, 0] * h_rb_inv[0, c] + h[r, 1] * h_rb_inv[1, c]
    defo = math.sqrt((M[0, 0] - 1.0) ** 2 + M[0, 1] ** 2 + M[1, 0] ** 2 + (M[1, 1] - 1.0) ** 2)
    cut = 2.0 * a * rmax_ref + skin
    return 2.0 * dmax + defo * (cut + skin) + 2.0 * abs(a - a_rb) * rmax_ref > skin


@njit(cache=True, inline="always", error_model="numpy")
def fire_adapt(P, dt, dt_c, dt_max, alpha, n_pos):
    """FIRE's step and mixing after a step of power ``P`` = F.v (Guénolé et al. 2020,
    Table 1): after more than 5 steps of positive power the step grows by 1.1 (to
    ``dt_max``) and alpha shrinks by 0.99; a non-positive power halves the step (down to
    ``dt / 50``) and resets alpha to 0.1 (the caller zeroes the velocities). Returns
    (dt_c, alpha, n_pos); shared by the 2D and 3D kernels."""
    if P > 0.0:
        n_pos += 1
        if n_pos > 5:
            dt_c = min(1.1 * dt_c, dt_max)
            alpha *= 0.99
    else:
        n_pos = 0
        dt_c = max(0.5 * dt_c, 0.02 * dt)
        alpha = 0.1
    return dt_c, alpha, n_pos


@njit(cache=True, error_model="numpy")
def fire_step(g, ws, dt, dt_c, dt_max, alpha, n_pos):
    """One FIRE update of an RVE (step ``dt_c`` adapted between ``dt / 50`` and
    ``dt_max``, velocities zeroed when the power turns negative); returns
    (sum |f|, max displacement, dt_c, alpha, n_pos) with the step it used."""
    f, tq, disp = ws[0], ws[1], ws[2]
    sum_f, P, vmv, fmf = fire_sums(g.v, g.om, f, tq, g.invm, g.invI, ws[12])
    dt_c, alpha, n_pos = fire_adapt(P, dt, dt_c, dt_max, alpha, n_pos)
    A, B = fire_coefficients(P, vmv, fmf, dt_c, alpha)
    dmax = fire_move(g.s, g.v, g.th, g.om, g.invm, g.invI, f, tq, ws[9][1], dt_c, A, B,
                     disp)
    return sum_f, dmax, dt_c, alpha, n_pos


@njit(cache=True, error_model="numpy")
def grain_scales(sizes):
    """(largest, mean) of an RVE's grain sizes at the reference temperature: the
    reaches (bounding radii) of 2D grains, the radii of spheres."""
    rmax, rsum = 0.0, 0.0
    for p in range(sizes.shape[0]):
        rsum += sizes[p]
        rmax = max(rmax, sizes[p])
    return rmax, rsum / max(sizes.shape[0], 1)


@njit(cache=True, error_model="numpy")
def step_status(step, n, sum_f, sum_fc, n_c, max_pen, n_ramp, min_steps, ftol, f_gas):
    """Unbalanced-force ratio after a step and the status it gives: (status, ratio).
    A relaxation whose contact forces per grain fall below ``f_gas`` (``gas_tol`` kn
    r_mean) is stress-free, an equilibrium too: a packing that lost its confinement
    (unjammed) is a gas of a few colliding grains whose ratio never falls below
    ``ftol``."""
    if n_c > 0:
        ratio = (sum_f / n) / (sum_fc / n_c)
    else:
        ratio = 0.0 if sum_f == 0.0 else 1.0
    if max_pen > 0.25 or not math.isfinite(ratio):
        return STATUS_UNSTABLE, ratio
    if step + 1 >= n_ramp + min_steps and (ratio < ftol or sum_fc < f_gas * n):
        return STATUS_OK, ratio
    return STATUS_NOT_CONVERGED, ratio


@njit(cache=True, error_model="numpy")
def relax_rve(r, w, grains, st, load, ctl, work):
    """Ramp the load ``load`` of RVE ``r`` onto it and relax it to equilibrium, with the
    scratch of worker ``w`` (the tables of :func:`relax_batch`).

    The ramp always uses the damped leapfrog at ``dt``; after the ramp ``ctl.scheme`` 0
    keeps it, 1 relaxes with FIRE (undamped dynamics with velocity mixing, adaptive step
    between ``dt / 50`` and ``dt_max_factor dt``, velocities zeroed whenever the power
    P = F.v turns negative). The final cell goes to ``st.h[r]``; the superellipse normal
    cache (``work.psi``) is cleared here, kept over rebuilds, left for the homogenisation.

    Returns
    -------
    (status, steps, npair, ratio)
    """
    kind = grains.kind
    n = grains.poff[r + 1] - grains.poff[r]
    v, om = work.v[w, :n], work.om[w, :n]       # every relaxation starts at rest
    v[:, :] = 0.0
    om[:] = 0.0
    g = rve_view(r, grains, st, v, om)
    ws = worker_view(w, n, grains.coff[r], grains.coff[r + 1], work)
    f, tq, disp, reach = ws[0], ws[1], ws[2], ws[3]
    mats = ws[9]
    h, hinv, dU = mats[0], mats[1], mats[6]
    h0 = load.h_start[r]
    n_ramp = load.n_ramp[r]
    dt = grains.dt[r]
    skin = grains.skin[r]
    sc = warm_scratch(kind, n, g.pi)
    a = load.a0[r]
    npair = start_rve(kind, g, ws, h0, a, skin, st.npair[r], sc)
    if npair < 0:
        return npair, 0, 0, 0.0
    a_rb = a
    rmax_ref, rmean_ref = grain_scales(g.reach_ref)
    f_gas = ctl.gas_tol * ctl.kn * rmean_ref      # contact force per grain of a gas
    dmax = 0.0
    ratio = 0.0
    steps = 0
    status = STATUS_NOT_CONVERGED
    # FIRE state (Guénolé et al. 2020, Table 1 defaults)
    dt_c = dt                 # step of the current update
    dt_prev = dt              # step that produced the current velocities/displacements
    alpha = 0.1
    n_pos = 0
    for step in range(ctl.max_steps):
        steps = step + 1
        if step < n_ramp:
            a = ramp_step(step, n_ramp, load.theta[r], load.U[r], h0, load.a0[r],
                          load.a1[r], mats, g.th, reach, g.reach_ref)
        elif step == n_ramp:
            dU[:, :] = 0.0
        if pairs_stale(mats, dmax, a, a_rb, rmax_ref, skin):
            npair = refresh_pairs(kind, g, ws, h, skin, npair, sc)
            if npair < 0:
                return npair, step, 0, ratio
            for p in range(n):
                disp[p] = 0.0
            dmax = 0.0
            mats[7][:, :] = h
            inv2_into(mats[7], mats[8])
            a_rb = a
        sum_fc, n_c, max_pen = compute_forces(kind, g, ws, sc, npair, h, dU, a,
                                              (ctl.kn, ctl.kt, ctl.mu, dt_prev))
        if ctl.scheme == 0 or step < n_ramp:
            sum_f, dmax = leapfrog(g.s, g.v, g.th, g.om, g.invm, g.invI, f, tq, hinv,
                                   ctl.damp, dt, disp, ws[12])
            dt_prev = dt
        else:
            sum_f, dmax, dt_c, alpha, n_pos = fire_step(g, ws, dt, dt_c,
                                                        ctl.dt_max_factor * dt, alpha, n_pos)
            dt_prev = dt_c
        status, ratio = step_status(step, n, sum_f, sum_fc, n_c, max_pen, n_ramp,
                                    ctl.min_steps, ctl.ftol, f_gas)
        if status != STATUS_NOT_CONVERGED:
            break
    st.h[r][:, :] = h
    return status, steps, npair, ratio
