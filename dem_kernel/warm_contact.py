"""Warm-started superellipse contacts for the DEM time loop.

Between two DEM steps a contact normal turns by a tiny angle, so the common-normal
search of ``superellipse.contact_superellipse`` (sampling the half circle, then
refining) is mostly wasted work. Here each pair keeps one cached unit vector per
relaxation:

* a contact caches its unit normal n: the next step runs Newton on
  delta'(phi) = 0 from there (delta'' = rho_i + rho_j - delta in closed form), turning n
  by the Newton step dphi (a rotation of the unit vector: no angle, no cos/sin); once
  ``|dphi| < LIN_TOL`` the last step is applied to first order without a new evaluation
  (overlap ``delta + g dphi / 2``, deepest points moved by ``rho dphi`` along the
  tangent): the error left is that of one more Newton step, O(dphi^2) ~ 1e-14 rad;
* a separated pair caches a separating axis (encoded + SEP_OFFSET): while delta < 0
  along it, one evaluation proves the pair is still apart;
* anything else (no cache, Newton not converging in ``NEWTON_MAX`` steps, a step above
  ``STEP_MAX``, non-convex local model) falls back to the full search.

A unit vector (c, s) is stored as one float, its half-angle tangent
``s / (1 + c)`` in [-1, 1] for ``c >= 0``, and ``4 + t`` with t that of ``-n`` for
``c < 0`` (``encode_normal`` / ``decode_normal``: rational, exact to round-off, no
drift of |n| from step to step). Orientations enter as cos/sin of each grain's angle,
computed once per DEM step and grain by the caller (``contact_warm_cs``).

The cache lives in the worker's scratch and is cleared at each pair-list rebuild and at
the start of every ``apply``, so a tracked local minimum cannot drift away from the
global one for long; the homogenisation always uses the full search.
"""
from __future__ import annotations

import math

from numba import njit

from .superellipse import _contact_rel, _support_local

SEP_OFFSET = 100.0
NEWTON_MAX = 8
#: Newton steps (rad) below this are applied to first order, without a new evaluation
LIN_TOL = 1e-7
#: a larger Newton step leaves the warm start to the full search
STEP_MAX = 0.2
_NONE = (-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@njit(cache=True, inline="always", error_model="numpy")
def encode_normal(nx, ny):
    """One float for the unit vector ``(nx, ny)`` (half-angle tangent, see module doc)."""
    if nx >= 0.0:
        return ny / (1.0 + nx)
    return 4.0 + ny / (nx - 1.0)


@njit(cache=True, inline="always", error_model="numpy")
def decode_normal(t):
    """Unit vector ``(nx, ny)`` of ``encode_normal``'s float ``t``."""
    neg = t > 2.0
    if neg:
        t -= 4.0
    t2 = t * t
    w = 1.0 / (1.0 + t2)
    c = (1.0 - t2) * w
    s = 2.0 * t * w
    if neg:
        return -c, -s
    return c, s


@njit(cache=True, inline="always", error_model="numpy")
def rotate(nx, ny, x):
    """``(nx, ny)`` turned by the angle x (Taylor to 1e-20 for |x| < 1e-3, else cos/sin)."""
    if abs(x) < 1e-3:
        x2 = x * x
        c = 1.0 - x2 * (0.5 - x2 * (1.0 / 24.0))
        s = x * (1.0 - x2 * (1.0 / 6.0 - x2 * (1.0 / 120.0)))
    else:
        c = math.cos(x)
        s = math.sin(x)
    return c * nx - s * ny, s * nx + c * ny


@njit(cache=True, inline="always", error_model="numpy")
def eval_normal(nx, ny, lx, ly, ca, sa, rxa, rya, ea, cb, sb, rxb, ryb, eb):
    """delta, delta', delta'' at the unit world normal n, and the local support data.

    Returns ``(delta, g, gp, sxa, sya, rhoa, sxb, syb, rhob)`` (``s`` in the grains' own
    frames; l = c_b - c_a; orientations as cos/sin).
    """
    lax = ca * nx + sa * ny
    lay = -sa * nx + ca * ny
    lbx = cb * nx + sb * ny
    lby = -sb * nx + cb * ny
    ha, sxa, sya, rhoa = _support_local(lax, lay, rxa, rya, ea)
    hb, sxb, syb, rhob = _support_local(lbx, lby, rxb, ryb, eb)
    delta = ha + hb - (nx * lx + ny * ly)
    g = (-lay * sxa + lax * sya) + (-lby * sxb + lbx * syb) - (-ny * lx + nx * ly)
    return delta, g, rhoa + rhob - delta, sxa, sya, rhoa, sxb, syb, rhob


@njit(cache=True, inline="always", error_model="numpy")
def finish(nx, ny, x, delta, g, lx, ly, ca, sa, sxa, sya, rhoa, cb, sb, sxb, syb, rhob):
    """Outputs after the last Newton step x from n, to first order in x.

    ``delta(phi + x) = delta + g x + gp x^2 / 2 = delta + g x / 2`` (x = -g/gp); each
    deepest point moves along the tangent t by ``rho x``. Returns
    ``(delta, nx, ny, r_ic_x, r_ic_y, r_jc_x, r_jc_y)`` (contact_superellipse's order).
    """
    tx = -ny * x
    ty = nx * x
    pax = ca * sxa - sa * sya + rhoa * tx          # deepest point of a (from c_a)
    pay = sa * sxa + ca * sya + rhoa * ty
    pbx = lx - (cb * sxb - sb * syb) - rhob * tx   # deepest point of b (from c_a)
    pby = ly - (sb * sxb + cb * syb) - rhob * ty
    cx = 0.5 * (pax + pbx)
    cy = 0.5 * (pay + pby)
    mx, my = rotate(nx, ny, x)
    return delta + 0.5 * g * x, mx, my, cx, cy, cx - lx, cy - ly


@njit(cache=True, error_model="numpy")
def _newton(lx, ly, ca, sa, rxi, ryi, ei, cb, sb, rxj, ryj, ej, nx, ny):
    """Newton from the unit normal n. Returns ``(code, outputs..., cache)``:
    code 1 contact / separated (outputs final), 0 failed (full search needed)."""
    size = rxi + ryi + rxj + ryj
    for it in range(NEWTON_MAX):
        d, g, gp, sxa, sya, rhoa, sxb, syb, rhob = eval_normal(
            nx, ny, lx, ly, ca, sa, rxi, ryi, ei, cb, sb, rxj, ryj, ej)
        if d < 0.0:                                   # a separating axis: apart
            return (1,) + _NONE + (encode_normal(nx, ny) + SEP_OFFSET,)
        if not gp > 0.0:
            break
        x = -g / gp
        ax = abs(x)
        if ax < LIN_TOL and (rhoa + rhob) * ax < LIN_TOL * size:
            r = finish(nx, ny, x, d, g, lx, ly, ca, sa, sxa, sya, rhoa, cb, sb, sxb, syb,
                       rhob)
            if r[0] > 0.0:
                return (1,) + r + (encode_normal(r[1], r[2]),)
            return (1,) + _NONE + (encode_normal(r[1], r[2]) + SEP_OFFSET,)
        if ax > STEP_MAX:
            break
        nx, ny = rotate(nx, ny, x)
    return (0,) + _NONE + (math.nan,)


@njit(cache=True, error_model="numpy")
def contact_warm_cs(lx, ly, ca, sa, rxi, ryi, ei, cb, sb, rxj, ryj, ej, cache):
    """Contact of superellipses i, j (l = c_j - c_i), orientations as cos/sin, using and
    updating the cached unit vector ``cache`` (NaN: unknown; see the module doc).

    No bounding-circle test here (the caller has one). Returns ``(overlap, nx, ny,
    r_ic_x, r_ic_y, r_jc_x, r_jc_y, new_cache)`` with the conventions of
    ``contact_superellipse``.
    """
    if cache == cache:                                # not NaN
        if cache > 0.5 * SEP_OFFSET:
            nx, ny = decode_normal(cache - SEP_OFFSET)
            d, g, gp, sxa, sya, rhoa, sxb, syb, rhob = eval_normal(
                nx, ny, lx, ly, ca, sa, rxi, ryi, ei, cb, sb, rxj, ryj, ej)
            if d < 0.0:
                return _NONE + (cache,)
        else:
            nx, ny = decode_normal(cache)
            r = _newton(lx, ly, ca, sa, rxi, ryi, ei, cb, sb, rxj, ryj, ej, nx, ny)
            if r[0] == 1:
                return r[1:]
    d, nx, ny, rix, riy, rjx, rjy = _contact_rel(lx, ly, ca, sa, rxi, ryi, ei,
                                                 cb, sb, rxj, ryj, ej)
    if d > 0.0:
        return d, nx, ny, rix, riy, rjx, rjy, encode_normal(nx, ny)
    dist = math.sqrt(lx * lx + ly * ly)
    if dist > 0.0:
        ux = lx / dist
        uy = ly / dist
        f = eval_normal(ux, uy, lx, ly, ca, sa, rxi, ryi, ei, cb, sb, rxj, ryj, ej)[0]
        if f < 0.0:
            return _NONE + (encode_normal(ux, uy) + SEP_OFFSET,)
    return _NONE + (math.nan,)


@njit(cache=True, error_model="numpy")
def contact_warm(lx, ly, thi, rxi, ryi, ei, thj, rxj, ryj, ej, cache):
    """``contact_warm_cs`` from orientation angles, behind the bounding-box reject.

    Returns ``(overlap, nx, ny, r_ic_x, r_ic_y, r_jc_x, r_jc_y, new_cache)``; ``cache``
    is NaN when unknown.
    """
    rab = math.sqrt(rxi * rxi + ryi * ryi) + math.sqrt(rxj * rxj + ryj * ryj)
    if lx * lx + ly * ly >= rab * rab:
        return _NONE + (math.nan,)
    return contact_warm_cs(lx, ly, math.cos(thi), math.sin(thi), rxi, ryi, ei,
                           math.cos(thj), math.sin(thj), rxj, ryj, ej, cache)
