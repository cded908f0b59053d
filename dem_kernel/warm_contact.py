"""Warm-started superellipse contacts for the DEM time loop.

Between two DEM steps a contact normal turns by a tiny angle, so the common-normal
search of ``superellipse.contact_superellipse`` (sampling the half circle, then
refining) is mostly wasted work. Here each pair keeps one cached unit vector per
relaxation, two floats ``(cx, cy)``:

* a contact caches its unit normal n (``|cx| <= 1``): the next step runs Newton on
  delta'(phi) = 0 from there (delta'' = rho_i + rho_j - delta in closed form), turning n
  by the Newton step dphi (a rotation of the unit vector: no angle, no cos/sin); once
  ``|dphi| < LIN_TOL`` the last step is applied to first order without a new evaluation
  (overlap ``delta + g dphi / 2``, deepest points moved by ``rho dphi`` along the
  tangent): what is left is the error of one more Newton step, O(dphi^2) < 1e-13 rad;
* a separated pair caches a separating axis a (``cx = a_x + SEP_SHIFT``): while
  delta < 0 along it (delta is homogeneous in n: the rounding of the shift does not
  matter), one evaluation proves the pair is still apart;
* ``cx`` NaN: unknown; anything else (Newton not converging in ``NEWTON_MAX`` steps, a
  step above ``STEP_MAX``, non-convex local model) falls back to the full search, which
  caches the contact normal or the separating axis it finds (a pair within the bounding
  circles but apart does not search again at the next step).

Orientations enter as cos/sin of each grain's angle, computed once per DEM step and
grain by the caller (``contact_warm_cs``). For two ellipses (eps = 1) an evaluation is
two square roots and one division (``eval_normal``).

The cache lives in the relaxation's scratch: cleared at the start of every ``apply``,
carried over pair-list rebuilds for the pairs found again (``integrate.rebuild_warm``);
the homogenisation always uses the full search.
"""
from __future__ import annotations

import math

from numba import njit

from .superellipse import _contact_at, _search, _support_local

#: the cached x component of a separating axis is stored shifted by this
SEP_SHIFT = 4.0
NEWTON_MAX = 8
#: Newton steps (rad) below this are applied to first order, without a new evaluation
LIN_TOL = 1e-7
#: a larger Newton step leaves the warm start to the full search
STEP_MAX = 0.2
_NONE = (-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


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
def _ellipse_pair(lax, lay, rxa, rya, lbx, lby, rxb, ryb):
    """``_support_ellipse`` of two ellipses with one division, ``1 / (h_a h_b)``."""
    a1 = rxa * lax
    b1 = rya * lay
    a2 = rxb * lbx
    b2 = ryb * lby
    ha = math.sqrt(a1 * a1 + b1 * b1)
    hb = math.sqrt(a2 * a2 + b2 * b2)
    w = 1.0 / (ha * hb)
    wa = hb * w
    wb = ha * w
    ra = rxa * rya * wa
    rb = rxb * ryb * wb
    return (ha, rxa * a1 * wa, rya * b1 * wa, ra * ra * wa,
            hb, rxb * a2 * wb, ryb * b2 * wb, rb * rb * wb)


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
    if ea == 1.0 and eb == 1.0:
        ha, sxa, sya, rhoa, hb, sxb, syb, rhob = _ellipse_pair(lax, lay, rxa, rya,
                                                               lbx, lby, rxb, ryb)
    else:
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
    c = 1.0 - 0.5 * x * x                          # |x| < LIN_TOL: cos x, sin x to 1e-22
    return delta + 0.5 * g * x, c * nx - x * ny, x * nx + c * ny, cx, cy, cx - lx, cy - ly


@njit(cache=True, error_model="numpy")
def _newton(lx, ly, ca, sa, rxi, ryi, ei, cb, sb, rxj, ryj, ej, nx, ny):
    """Newton from the unit normal n. Returns ``(code, outputs..., cx, cy)``:
    code 1 contact / separated (outputs and cache final), 0 failed (full search)."""
    size = rxi + ryi + rxj + ryj
    for it in range(NEWTON_MAX):
        d, g, gp, sxa, sya, rhoa, sxb, syb, rhob = eval_normal(
            nx, ny, lx, ly, ca, sa, rxi, ryi, ei, cb, sb, rxj, ryj, ej)
        if d < 0.0:                                   # a separating axis: apart
            return (1,) + _NONE + _polish(lx, ly, ca, sa, rxi, ryi, ei, cb, sb, rxj, ryj,
                                          ej, nx, ny)
        if not gp > 0.0:
            break
        x = -g / gp
        ax = abs(x)
        if ax < LIN_TOL and (rhoa + rhob) * ax < LIN_TOL * size:
            r = finish(nx, ny, x, d, g, lx, ly, ca, sa, sxa, sya, rhoa, cb, sb, sxb, syb,
                       rhob)
            if r[0] > 0.0:
                return (1,) + r + (r[1], r[2])
            return (1,) + _NONE + (r[1] + SEP_SHIFT, r[2])
        if ax > STEP_MAX:
            break
        nx, ny = rotate(nx, ny, x)
    return (0,) + _NONE + (math.nan, 0.0)


@njit(cache=True, error_model="numpy")
def _polish(lx, ly, ca, sa, rxi, ryi, ei, cb, sb, rxj, ryj, ej, nx, ny):
    """A separating axis n moved by Newton towards the deepest one (the minimum of delta,
    minus the gap), so that it stays separating while the pair stays apart and, when the
    pair comes into contact, Newton from it finds the new contact normal. Every iterate
    kept has delta < 0."""
    for it in range(NEWTON_MAX):
        d, g, gp, sxa, sya, rhoa, sxb, syb, rhob = eval_normal(
            nx, ny, lx, ly, ca, sa, rxi, ryi, ei, cb, sb, rxj, ryj, ej)
        if not gp > 0.0:
            break
        x = -g / gp
        if abs(x) < LIN_TOL or abs(x) > STEP_MAX:
            break
        mx, my = rotate(nx, ny, x)
        if not eval_normal(mx, my, lx, ly, ca, sa, rxi, ryi, ei, cb, sb, rxj, ryj, ej)[0] < d:
            break
        nx = mx
        ny = my
    return nx + SEP_SHIFT, ny


@njit(cache=True, error_model="numpy")
def _full(lx, ly, ca, sa, rxi, ryi, ei, cb, sb, rxj, ryj, ej):
    """The full search, with the cache it leaves (normal, separating axis or NaN)."""
    best, phi = _search(lx, ly, ca, sa, rxi, ryi, ei, cb, sb, rxj, ryj, ej)
    if best > 0.0:
        r = _contact_at(phi, best, lx, ly, ca, sa, rxi, ryi, ei, cb, sb, rxj, ryj, ej)
        return r + (r[1], r[2])
    if best < 0.0:          # the search's separating axis, polished
        return _NONE + _polish(lx, ly, ca, sa, rxi, ryi, ei, cb, sb, rxj, ryj, ej,
                               math.cos(phi), math.sin(phi))
    return _NONE + (math.nan, 0.0)


@njit(cache=True, inline="always", error_model="numpy")
def contact_warm_cs(lx, ly, ca, sa, rxi, ryi, ei, cb, sb, rxj, ryj, ej, cx, cy):
    """Contact of superellipses i, j (l = c_j - c_i), orientations as cos/sin, using and
    updating the cached unit vector ``(cx, cy)`` (see the module doc; cx NaN: unknown).

    No bounding-circle test here (the caller has one). Returns ``(overlap, nx, ny,
    r_ic_x, r_ic_y, r_jc_x, r_jc_y, new_cx, new_cy)`` with the conventions of
    ``contact_superellipse``. The common case (one evaluation: a separating axis that
    still separates, or a Newton step below ``LIN_TOL``) is straight-line code; the
    rest goes to ``_newton`` and ``_full``.
    """
    if cx == cx:                                      # not NaN
        sep = cx > 2.0
        nx = cx - SEP_SHIFT if sep else cx
        d, g, gp, sxa, sya, rhoa, sxb, syb, rhob = eval_normal(
            nx, cy, lx, ly, ca, sa, rxi, ryi, ei, cb, sb, rxj, ryj, ej)
        if d < 0.0:
            return _NONE + (nx + SEP_SHIFT, cy)
        if sep:                 # the axis no longer separates: Newton from it
            r = _newton(lx, ly, ca, sa, rxi, ryi, ei, cb, sb, rxj, ryj, ej, nx, cy)
            if r[0] == 1:
                return r[1:]
        else:
            x = -g / gp
            ax = abs(x)
            if (gp > 0.0 and ax < LIN_TOL
                    and (rhoa + rhob) * ax < LIN_TOL * (rxi + ryi + rxj + ryj)):
                r = finish(nx, cy, x, d, g, lx, ly, ca, sa, sxa, sya, rhoa, cb, sb, sxb,
                           syb, rhob)
                if r[0] > 0.0:
                    return r + (r[1], r[2])
                return _NONE + (r[1] + SEP_SHIFT, r[2])
            r = _newton(lx, ly, ca, sa, rxi, ryi, ei, cb, sb, rxj, ryj, ej, nx, cy)
            if r[0] == 1:
                return r[1:]
    return _full(lx, ly, ca, sa, rxi, ryi, ei, cb, sb, rxj, ryj, ej)


@njit(cache=True, error_model="numpy")
def contact_warm(lx, ly, thi, rxi, ryi, ei, thj, rxj, ryj, ej, cx, cy):
    """``contact_warm_cs`` from orientation angles, behind the bounding-box reject.

    Returns ``(overlap, nx, ny, r_ic_x, r_ic_y, r_jc_x, r_jc_y, new_cx, new_cy)``;
    ``cx`` NaN: no cache.
    """
    rab = math.sqrt(rxi * rxi + ryi * ryi) + math.sqrt(rxj * rxj + ryj * ryj)
    if lx * lx + ly * ly >= rab * rab:
        return _NONE + (math.nan, 0.0)
    return contact_warm_cs(lx, ly, math.cos(thi), math.sin(thi), rxi, ryi, ei,
                           math.cos(thj), math.sin(thj), rxj, ryj, ej, cx, cy)
