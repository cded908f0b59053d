"""Homogenised response of RVEs: Love stress (Eq. 17), stiffness (Eq. 18), conductivity
(Eq. 13 rebuilt), heat capacity, void ratio, coordination, fabrics.

Conventions (docs/physics.md §2): tension positive. For a contact between p = i and q = j
(i < j) with branch vector ``l = x_j - x_i`` and ``f`` the force on i from j,
``sigma_ab = (1/V) sum_c f_a l_b``; a compressed packing has negative mean stress.
``V = cell area * z_p``.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .integrate import pair_geometry, shape_slices

#: a contact with |f_t| >= mu f_n (1 - SLIP_TOL) counts as sliding (k_t = 0 in Eq. 18);
#: the margin keeps the tangent from flickering when a relaxation step moves a contact
#: that sits on the Coulomb limit by round-off amounts
SLIP_TOL = 1e-3


@njit(cache=True, error_model="numpy")
def homogenise_rve(kind, s, th, rx, ry, ep, pi, pj, ft, npair, h, a, kn, kt, mu, z_p, eta,
                   solid_area_ref, rho_c, stress, tangent, cond, fabric, ofabric):
    """Homogenise one RVE into the given output arrays; returns
    (heat_capacity, void_ratio, coordination, n_contacts)."""
    n = s.shape[0]
    area = h[0, 0] * h[1, 1] - h[0, 1] * h[1, 0]
    V = area * z_p
    stress[:, :] = 0.0
    tangent[:, :, :, :] = 0.0
    cond[:, :] = 0.0
    fabric[:, :] = 0.0
    ofabric[:, :] = 0.0
    n_c = 0
    for k in range(npair):
        i, j, lx, ly, delta, nx, ny, rix, riy, rjx, rjy = pair_geometry(
            kind, k, pi, pj, s, th, rx, ry, ep, h, a)
        if delta <= 0.0:
            continue
        n_c += 1
        tx = -ny
        ty = nx
        fn = kn * delta
        fs = ft[k]
        l = (lx, ly)
        nv = (nx, ny)
        tv = (tx, ty)
        # force on i from j
        fv = (-(fn * nx + fs * tx), -(fn * ny + fs * ty))
        stick = abs(fs) < mu * fn * (1.0 - SLIP_TOL)
        # Eq. 13 (rebuilt): R_c = eta (|d_pc| + |d_qc|)
        Rc = eta * (math.sqrt(rix * rix + riy * riy) + math.sqrt(rjx * rjx + rjy * rjy))
        for p in range(2):
            for q in range(2):
                stress[p, q] += fv[p] * l[q]                      # Eq. 17
                cond[p, q] += l[p] * l[q] / Rc                    # Eq. 13
                fabric[p, q] += nv[p] * nv[q]
                for r in range(2):
                    for t in range(2):                            # Eq. 18
                        val = kn * nv[p] * l[q] * nv[r] * l[t]
                        if stick:
                            val += kt * tv[p] * l[q] * tv[r] * l[t]
                        tangent[p, q, r, t] += val
    for p in range(2):
        for q in range(2):
            stress[p, q] /= V
            cond[p, q] /= V
            if n_c > 0:
                fabric[p, q] /= n_c
            for r in range(2):
                for t in range(2):
                    tangent[p, q, r, t] /= V
    for p in range(n):
        c = math.cos(th[p])
        sn = math.sin(th[p])
        ofabric[0, 0] += c * c / n
        ofabric[0, 1] += c * sn / n
        ofabric[1, 1] += sn * sn / n
    ofabric[1, 0] = ofabric[0, 1]
    solid = a * a * solid_area_ref
    heat_capacity = rho_c * solid_area_ref / area   # mass is conserved: reference area
    void_ratio = area / solid - 1.0
    coordination = 2.0 * n_c / n
    return heat_capacity, void_ratio, coordination, n_c


@njit(cache=True, parallel=True, error_model="numpy")
def homogenise_batch(rve_list, kind, poff, coff, s, th, rx, ry, ep, pi, pj, ft, npair, h, a,
                     kn, kt, mu, z_p, eta, solid_area_ref, rho_c,
                     stress, tangent, cond, heatcap, fabric, ofabric, void, coord):
    """Homogenise the RVEs in ``rve_list`` (prange over RVEs)."""
    for q in prange(rve_list.shape[0]):
        r = rve_list[q]
        p0 = poff[r]
        p1 = poff[r + 1]
        c0 = coff[r]
        c1 = coff[r + 1]
        ry_r, ep_r = shape_slices(kind, ry, ep, p0, p1)
        hc, e, z, nc = homogenise_rve(
            kind, s[p0:p1], th[p0:p1], rx[p0:p1], ry_r,
            ep_r, pi[c0:c1], pj[c0:c1], ft[c0:c1], npair[r], h[r], a[r],
            kn, kt, mu, z_p[r], eta, solid_area_ref[r], rho_c,
            stress[r], tangent[r], cond[r], fabric[r], ofabric[r])
        heatcap[r] = hc
        void[r] = e
        coord[r] = z
