"""Homogenised response of RVEs: Love stress (Eq. 17), stiffness (Eq. 18), conductivity
(Eq. 13 rebuilt), heat capacity, void ratio, coordination, fabrics.

Conventions (docs/physics.md §2): tension positive. For a contact between p = i and q = j
(i < j) with branch vector ``l = x_j - x_i`` and ``f`` the force on i from j,
``sigma_ab = (1/V) sum_c f_a l_b``; a compressed packing has negative mean stress.
``V = cell area * z_p``.
"""
from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from .geometry import pair_geometry_seeded, shape_slices
from .state import rve_arrays

#: outputs of :func:`homogenise_batch`, first axis n_rve: stress, tangent, cond
#: (conductivity), heatcap (heat capacity), fabric, ofabric (orientation fabric), void
#: (void ratio), coord (coordination)
Outputs = namedtuple("Outputs", "stress tangent cond heatcap fabric ofabric void coord")

#: a contact with |f_t| >= mu f_n (1 - SLIP_TOL) counts as sliding (k_t = 0 in Eq. 18);
#: the margin keeps the tangent from flickering when a relaxation step moves a contact
#: that sits on the Coulomb limit by round-off amounts
SLIP_TOL = 1e-3


@njit(cache=True, inline="always")
def add_contact(sums, fv, l, nv, Rc):
    """Add one contact to the (stress, tangent, cond, fabric) sums: Eq. 17 (force on i
    from j ``fv``, branch vector ``l``), Eq. 13 (resistance ``Rc``) and the normal
    fabric (``nv``); 2D or 3D by the length of the tuples. Eq. 18 is the caller's."""
    stress, _, cond, fabric = sums
    d = len(l)
    for p in range(d):
        for q in range(d):
            stress[p, q] += fv[p] * l[q]                      # Eq. 17
            cond[p, q] += l[p] * l[q] / Rc                    # Eq. 13
            fabric[p, q] += nv[p] * nv[q]


@njit(cache=True, error_model="numpy")
def contact_sums(grains, st, r, a, law, seeds, stress, tangent, cond, fabric):
    """Sums over the touching contacts of RVE ``r`` (Eq. 17, 18, 13 and the normal
    fabric, not yet divided by V or the contact count) into the zeroed outputs; returns
    the number of touching contacts. ``seeds``: the warm-start normals of the state's
    pair slots (superellipses, :func:`~dem_kernel.geometry.pair_geometry_seeded`), or
    an empty (0, 2) array: the full search.

    Two passes: the contact geometry of every pair (the superellipse search in its own
    loop), then the sums over the touching contacts in pair order. Fused, the sums cost
    up to 4x as much (the same bits: the search's code in the loop body slowed the
    whole loop; a 400-disk RVE's homogenisation 33 -> 21 us, docs/performance.md)."""
    kind = grains.kind
    ry, ep = shape_slices(kind, grains.ry, grains.ep, grains.poff[r], grains.poff[r + 1])
    s, th, rx, pi, pj, ft, h = rve_arrays(grains, st, r)
    psi = seeds[grains.coff[r]:grains.coff[r + 1]] if seeds.shape[0] > 0 else seeds
    C = np.empty((7, st.npair[r]))      # per touching contact: l, n, fn, fs, R_c
    n_c = 0
    for k in range(st.npair[r]):
        i, j, lx, ly, delta, nx, ny, rix, riy, rjx, rjy = pair_geometry_seeded(
            kind, k, pi, pj, s, th, rx, ry, ep, h, a, psi)
        if delta <= 0.0:
            continue
        C[0, n_c] = lx
        C[1, n_c] = ly
        C[2, n_c] = nx
        C[3, n_c] = ny
        C[4, n_c] = law.kn * delta
        C[5, n_c] = ft[k]
        # Eq. 13 (rebuilt): R_c = eta (|d_pc| + |d_qc|)
        C[6, n_c] = law.eta * (math.sqrt(rix * rix + riy * riy) + math.sqrt(rjx * rjx + rjy * rjy))
        n_c += 1
    for c in range(n_c):
        add_contact_2d((stress, tangent, cond, fabric), C[:, c], law)
    return n_c


@njit(cache=True, inline="always")
def add_contact_2d(sums, c, law):
    """One touching disk / superellipse contact ``c`` = (l, n, fn, fs, R_c) into the
    (stress, tangent, cond, fabric) sums: Eqs. 17, 13, the fabric and Eq. 18."""
    stress, tangent, cond, fabric = sums
    lx, ly, nx, ny, fn, fs, Rc = c[0], c[1], c[2], c[3], c[4], c[5], c[6]
    tx = -ny
    ty = nx
    l = (lx, ly)
    nv = (nx, ny)
    tv = (tx, ty)
    fv = (-(fn * nx + fs * tx), -(fn * ny + fs * ty))     # force on i from j
    stick = abs(fs) < law.mu * fn * (1.0 - SLIP_TOL)
    add_contact(sums, fv, l, nv, Rc)
    kn = law.kn
    kt = law.kt
    for p in range(2):
        for q in range(2):
            for r_ in range(2):
                for t in range(2):                            # Eq. 18
                    val = kn * nv[p] * l[q] * nv[r_] * l[t]
                    if stick:
                        val += kt * tv[p] * l[q] * tv[r_] * l[t]
                    tangent[p, q, r_, t] += val


@njit(cache=True, inline="always")
def zero_sums(sums):
    """Zero the (stress, tangent, cond, fabric) sums of one RVE."""
    stress, tangent, cond, fabric = sums
    stress[...] = 0.0
    tangent[...] = 0.0
    cond[...] = 0.0
    fabric[...] = 0.0


@njit(cache=True, inline="always")
def per_volume(sums, V, n_c):
    """Divide the sums of Eqs. 17, 18, 13 by the RVE volume ``V`` and the normal
    fabric by the contact count ``n_c`` (any dimension)."""
    stress, tangent, cond, fabric = sums
    d = stress.shape[0]
    for p in range(d):
        for q in range(d):
            stress[p, q] /= V
            cond[p, q] /= V
            if n_c > 0:
                fabric[p, q] /= n_c
            for r_ in range(d):
                for t in range(d):
                    tangent[p, q, r_, t] /= V


@njit(cache=True, error_model="numpy")
def homogenise_rve(grains, st, r, a, law, seeds, out):
    """Homogenise RVE ``r`` of the batch (:class:`~dem_kernel.tables.GrainTable`
    ``grains``, :class:`~dem_kernel.tables.StateArrays` ``st``, grain length factor
    ``a``, :class:`~dem_kernel.tables.ContactLaw` ``law``, warm-start normals ``seeds``
    of :func:`contact_sums`) into row ``r`` of the :class:`Outputs` ``out``."""
    n = grains.poff[r + 1] - grains.poff[r]
    th = st.th[grains.poff[r]:grains.poff[r + 1]]
    h = st.h[r]
    stress = out.stress[r]
    tangent = out.tangent[r]
    cond = out.cond[r]
    fabric = out.fabric[r]
    ofabric = out.ofabric[r]
    area = h[0, 0] * h[1, 1] - h[0, 1] * h[1, 0]
    V = area * grains.z_p[r]
    sums = (stress, tangent, cond, fabric)
    zero_sums(sums)
    ofabric[:, :] = 0.0
    n_c = contact_sums(grains, st, r, a, law, seeds, stress, tangent, cond, fabric)
    per_volume(sums, V, n_c)
    for p in range(n):
        c = math.cos(th[p])
        sn = math.sin(th[p])
        ofabric[0, 0] += c * c / n
        ofabric[0, 1] += c * sn / n
        ofabric[1, 1] += sn * sn / n
    ofabric[1, 0] = ofabric[0, 1]
    solid_area_ref = grains.solid_area_ref[r]
    solid = a * a * solid_area_ref
    out.heatcap[r] = law.rho_c * solid_area_ref / area   # mass is conserved: reference area
    out.void[r] = area / solid - 1.0
    out.coord[r] = 2.0 * n_c / n
