"""Contact geometry of a pair of grains (disks or superellipses) in a periodic cell.

Shared by the force loop (:mod:`dem_kernel.integrate`), homogenisation
(:mod:`dem_kernel.homogenise`) and the stiffness tangent (:mod:`dem_kernel.stiffness`):
the branch vector ``l = x_j - x_i`` (minimum image), the overlap, the contact normal
``n`` (from i to j) and the arms ``r_ic``, ``r_jc`` from the centres to the contact point.
"""
from __future__ import annotations

import math

from numba import njit

from .cell import min_image
from .superellipse import contact_superellipse
from .warm_contact import contact_warm

KIND_DISK = 0
KIND_SUPERELLIPSE = 1


@njit(cache=True, inline="always")
def shape_slices(kind, ry, ep, p0, p1):
    """Second semi-axes and squareness of grains p0:p1 of an RVE (disks store none:
    a length-1 placeholder)."""
    if kind == KIND_SUPERELLIPSE:
        return ry[p0:p1], ep[p0:p1]
    return ry[0:1], ep[0:1]


@njit(cache=True, inline="always", error_model="numpy")
def contact_disk(lx, ly, ri, rj):
    """Disk-disk contact. l: centre of i -> centre of j; ri, rj current radii.

    Returns (overlap, nx, ny, r_ic_x, r_ic_y, r_jc_x, r_jc_y); overlap <= 0: no contact.
    The contact point is the middle of the overlap, so that |r_ic| + |r_jc| = |l|.
    """
    rs = ri + rj
    if lx * lx + ly * ly >= rs * rs:
        return -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    return disk_overlap(lx, ly, ri, rj)


@njit(cache=True, inline="always", error_model="numpy")
def disk_overlap(lx, ly, ri, rj):
    """``contact_disk`` without its test of contact (no branch; the force loop's SIMD
    pass): (overlap, nx, ny, r_ic_x, r_ic_y, r_jc_x, r_jc_y), meaningful where the overlap
    is > 0."""
    d = math.sqrt(lx * lx + ly * ly)
    nx = lx / d
    ny = ly / d
    delta = ri + rj - d
    ai = ri - 0.5 * delta
    aj = rj - 0.5 * delta
    return delta, nx, ny, ai * nx, ai * ny, -aj * nx, -aj * ny


@njit(cache=True, inline="always", error_model="numpy")
def branch(k, pi, pj, s, h):
    """Particles of pair k and their branch vector l = x_j - x_i (minimum image)."""
    i = pi[k]
    j = pj[k]
    lx, ly = min_image(s, i, j, h)
    return i, j, lx, ly


@njit(cache=True, inline="always", error_model="numpy")
def pair_geometry(kind, k, pi, pj, s, th, rx, ry, ep, h, a):
    """Branch vector and contact geometry of pair k (minimum image, full search)."""
    i, j, lx, ly = branch(k, pi, pj, s, h)
    if kind == KIND_DISK:
        delta, nx, ny, rix, riy, rjx, rjy = contact_disk(lx, ly, a * rx[i], a * rx[j])
    else:
        delta, nx, ny, rix, riy, rjx, rjy = contact_superellipse(
            lx, ly, th[i], a * rx[i], a * ry[i], ep[i], th[j], a * rx[j], a * ry[j], ep[j])
    return i, j, lx, ly, delta, nx, ny, rix, riy, rjx, rjy


@njit(cache=True, inline="always", error_model="numpy")
def pair_geometry_seeded(kind, k, pi, pj, s, th, rx, ry, ep, h, a, psi):
    """``pair_geometry`` with the common-normal search of a superellipse pair started
    from its warm-start cache ``psi[k]`` (:mod:`dem_kernel.warm_contact`: the normal or
    separating axis the relaxation left, NaN: none) instead of the full search: the
    same contact to the search's tolerance, at a fraction of its cost. Disks, or an
    empty ``psi`` (no seeds): ``pair_geometry``."""
    if kind == KIND_DISK or psi.shape[0] == 0:
        return pair_geometry(kind, k, pi, pj, s, th, rx, ry, ep, h, a)
    i, j, lx, ly = branch(k, pi, pj, s, h)
    delta, nx, ny, rix, riy, rjx, rjy, _, _ = contact_warm(
        lx, ly, th[i], a * rx[i], a * ry[i], ep[i], th[j], a * rx[j], a * ry[j], ep[j],
        psi[k, 0], psi[k, 1])
    return i, j, lx, ly, delta, nx, ny, rix, riy, rjx, rjy
