"""Warm-started superellipse contacts for the DEM time loop.

Between two DEM steps a contact normal turns by a tiny angle, so the common-normal
search of ``superellipse.contact_superellipse`` (sampling the half circle, then
refining) is mostly wasted work. Here each pair keeps one cached angle per relaxation:

* a contact caches its normal angle psi: the next step runs a few Newton iterations on
  delta'(psi) = 0 from there (delta'' = rho_i + rho_j - delta in closed form);
* a separated pair caches a separating axis (stored as psi + SEP_OFFSET): while
  delta(psi) < 0 along it, one evaluation proves the pair is still apart;
* anything else (no cache, Newton not converging in ``NEWTON_MAX`` steps, non-convex
  local model) falls back to the full search.

The cache lives in the worker's scratch and is cleared at each pair-list rebuild and at
the start of every ``apply``, so a tracked local minimum cannot drift away from the
global one for long; the homogenisation always uses the full search.
"""
from __future__ import annotations

import math

from numba import njit

from .superellipse import _eval, _support_local, contact_superellipse

SEP_OFFSET = 100.0
NEWTON_MAX = 8
NEWTON_TOL = 1e-11


@njit(cache=True, error_model="numpy")
def _outputs(phi, lx, ly, ca, sa, rxi, ryi, ei, cb, sb, rxj, ryj, ej):
    nx = math.cos(phi)
    ny = math.sin(phi)
    hi, sxi, syi, _ = _support_local(ca * nx + sa * ny, -sa * nx + ca * ny, rxi, ryi, ei)
    hj, sxj, syj, _ = _support_local(cb * nx + sb * ny, -sb * nx + cb * ny, rxj, ryj, ej)
    delta = hi + hj - (nx * lx + ny * ly)
    pix = ca * sxi - sa * syi            # deepest point of i (from centre i)
    piy = sa * sxi + ca * syi
    pjx = lx - (cb * sxj - sb * syj)     # deepest point of j (from centre i)
    pjy = ly - (sb * sxj + cb * syj)
    cx = 0.5 * (pix + pjx)
    cy = 0.5 * (piy + pjy)
    return delta, nx, ny, cx, cy, cx - lx, cy - ly


@njit(cache=True, error_model="numpy")
def contact_warm(lx, ly, thi, rxi, ryi, ei, thj, rxj, ryj, ej, cache):
    """Contact of superellipses i, j (l = c_j - c_i) using/updating a cached angle.

    Returns ``(overlap, nx, ny, r_ic_x, r_ic_y, r_jc_x, r_jc_y, new_cache)`` with the
    conventions of ``contact_superellipse``; ``cache`` is NaN when unknown.
    """
    rab = math.sqrt(rxi * rxi + ryi * ryi) + math.sqrt(rxj * rxj + ryj * ryj)
    if lx * lx + ly * ly >= rab * rab:
        return -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, math.nan
    ca = math.cos(thi)
    sa = math.sin(thi)
    cb = math.cos(thj)
    sb = math.sin(thj)
    if cache == cache:                               # not NaN
        if cache > 0.5 * SEP_OFFSET:
            phi = cache - SEP_OFFSET
            f, g, gp = _eval(phi, lx, ly, ca, sa, rxi, ryi, ei, cb, sb, rxj, ryj, ej)
            if f < 0.0:
                return -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, cache
        else:
            phi = cache
            ok = False
            for it in range(NEWTON_MAX):
                f, g, gp = _eval(phi, lx, ly, ca, sa, rxi, ryi, ei, cb, sb, rxj, ryj, ej)
                if f < 0.0:                          # a separating axis: apart
                    return -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, phi + SEP_OFFSET
                if gp <= 0.0:
                    break
                dphi = -g / gp
                if abs(dphi) > 0.2:
                    break
                phi += dphi
                if abs(dphi) < NEWTON_TOL:
                    ok = True
                    break
            if ok:
                d, nx, ny, rix, riy, rjx, rjy = _outputs(phi, lx, ly, ca, sa, rxi, ryi, ei,
                                                         cb, sb, rxj, ryj, ej)
                if d > 0.0:
                    return d, nx, ny, rix, riy, rjx, rjy, phi
                return -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, phi + SEP_OFFSET
    d, nx, ny, rix, riy, rjx, rjy = contact_superellipse(lx, ly, thi, rxi, ryi, ei,
                                                         thj, rxj, ryj, ej)
    if d > 0.0:
        return d, nx, ny, rix, riy, rjx, rjy, math.atan2(ny, nx)
    phid = math.atan2(ly, lx)
    f, g, gp = _eval(phid, lx, ly, ca, sa, rxi, ryi, ei, cb, sb, rxj, ryj, ej)
    if f < 0.0:
        return -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, phid + SEP_OFFSET
    return -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, math.nan
