"""Warm-started superellipse contacts for the DEM time loop.

Between two DEM steps a contact normal turns by a tiny angle, so the common-normal
search of ``superellipse.contact_superellipse`` (sampling the half circle, then
refining) is mostly wasted work. Here each pair keeps one cached unit vector per
relaxation, two floats ``(cx, cy)``:

* a contact caches its unit normal n (``|cx| <= 1``): the next step runs Newton on
  delta'(phi) = 0 from there (delta'' = rho_i + rho_j - delta in closed form), turning n
  by the Newton step (a rotation of the unit vector: no angle, no cos/sin); once a step
  x0 is below ``LIN_TOL`` (``LIN_TOL_ELLIPSE`` for two ellipses) it is applied by
  ``finish`` from the Taylor expansion at n, without a new evaluation: second order for
  ellipses (``d rho / d phi`` in closed form; error O(x0^3) < 1e-14 rad), first order
  otherwise (error O(x0^2) ~ 1e-14 rad);
* a separated pair caches a separating axis a (``cx = a_x + SEP_SHIFT``), moved towards
  the deepest one when it is found (``_polish``): while delta < 0 along it (delta is
  homogeneous in n: the rounding of the shift does not matter), one evaluation proves
  the pair is still apart; when it stops separating, Newton starts from it (on the
  separating arc delta has a single minimum, so the axis is next to the new contact
  normal);
* ``cx`` NaN: unknown; anything else (Newton not converging in ``NEWTON_MAX`` steps, a
  step above ``STEP_MAX``, non-convex local model) falls back to the full search, which
  caches the contact normal or the separating axis it finds.

Orientations enter as cos/sin of each grain's angle, kept once per DEM step and grain
by the caller (``contact_warm_cs``). For two ellipses (eps = 1) an evaluation is two
square roots and one division (``eval_normal``).

The cache is kept per trial pair slot (``Workspace.psi``): cleared at the start of
every relaxation, carried over pair-list rebuilds for the pairs found again
(``integrate.rebuild_warm``); the homogenisation of the trial an ``apply`` has just
relaxed starts from it too (``geometry.pair_geometry_seeded``: 3-7x cheaper than the
full search of every pair), any other homogenisation (a loaded or restored state)
runs the full search.
"""
from __future__ import annotations

import math

from numba import njit

from .superellipse import _contact_at, _search, _support_local

#: the cached x component of a separating axis is stored shifted by this
SEP_SHIFT = 4.0
NEWTON_MAX = 8
#: last Newton steps (rad) below these are applied by ``finish`` (no new evaluation):
#: superellipses (first order, error ~ x0^2), two ellipses (second order, ~ x0^3)
LIN_TOL = 1e-7
LIN_TOL_ELLIPSE = 1e-5
#: a larger Newton step leaves the warm start to the full search
STEP_MAX = 0.2
_NONE = (-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


#: below this angle ``rotate`` uses its Taylor polynomials (error < 1e-20)
TAYLOR_STEP = 1e-3


@njit(cache=True, inline="always", error_model="numpy")
def rotate_small(nx, ny, x):
    """``(nx, ny)`` turned by the angle x, ``|x| < TAYLOR_STEP``: cos and sin by their
    Taylor polynomials (branch-free, for the SIMD passes too)."""
    x2 = x * x
    c = 1.0 - x2 * (0.5 - x2 * (1.0 / 24.0))
    s = x * (1.0 - x2 * (1.0 / 6.0 - x2 * (1.0 / 120.0)))
    return c * nx - s * ny, s * nx + c * ny


@njit(cache=True, inline="always", error_model="numpy")
def rotate(nx, ny, x):
    """``(nx, ny)`` turned by the angle x (``rotate_small`` for |x| < TAYLOR_STEP, else
    cos/sin)."""
    if abs(x) < TAYLOR_STEP:
        return rotate_small(nx, ny, x)
    c = math.cos(x)
    s = math.sin(x)
    return c * nx - s * ny, s * nx + c * ny


@njit(cache=True, inline="always", error_model="numpy")
def _ellipse_pair(lax, lay, rxa, rya, lbx, lby, rxb, ryb):
    """``_support_ellipse`` of two ellipses with one division, ``1 / (h_a h_b)``, and
    the reciprocals ``1/h_a, 1/h_b``: ``(ha, sxa, sya, rhoa, wa, hb, sxb, syb, rhob, wb)``.
    """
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
    return (ha, rxa * a1 * wa, rya * b1 * wa, ra * ra * wa, wa,
            hb, rxb * a2 * wb, ryb * b2 * wb, rb * rb * wb, wb)


@njit(cache=True, inline="always", error_model="numpy")
def eval_normal(nx, ny, lx, ly, ca, sa, rxa, rya, ea, cb, sb, rxb, ryb, eb):
    """delta, delta', delta'' at the unit world normal n, and the local support data.

    Returns ``(delta, g, gp, sxa, sya, rhoa, sxb, syb, rhob, rpa, rpb)`` (``s`` in the
    grains' own frames; l = c_b - c_a; orientations as cos/sin); ``rp = d rho / d phi``
    for two ellipses (``-3 rho h' / h``, ``h' = t . s``), 0 (not computed) otherwise.
    """
    lax = ca * nx + sa * ny
    lay = -sa * nx + ca * ny
    lbx = cb * nx + sb * ny
    lby = -sb * nx + cb * ny
    if ea == 1.0 and eb == 1.0:
        ha, sxa, sya, rhoa, wa, hb, sxb, syb, rhob, wb = _ellipse_pair(
            lax, lay, rxa, rya, lbx, lby, rxb, ryb)
    else:
        ha, sxa, sya, rhoa = _support_local(lax, lay, rxa, rya, ea)
        hb, sxb, syb, rhob = _support_local(lbx, lby, rxb, ryb, eb)
        wa = 0.0
        wb = 0.0
    ga = -lay * sxa + lax * sya
    gb = -lby * sxb + lbx * syb
    delta = ha + hb - (nx * lx + ny * ly)
    g = ga + gb - (-ny * lx + nx * ly)
    return (delta, g, rhoa + rhob - delta, sxa, sya, rhoa, sxb, syb, rhob,
            -3.0 * rhoa * ga * wa, -3.0 * rhob * gb * wb)


@njit(cache=True, inline="always", error_model="numpy")
def finish(nx, ny, x0, w, e, lx, ly, ca, sa, cb, sb):
    """Outputs after the last Newton step from n (``x0 = -g/gp``), from the expansion
    at n, to second order (``w = 1 / gp``); ``e`` is the ``eval_normal`` tuple at n.

    With ``g3 = rpa + rpb - g`` (the third derivative of delta) the root of delta' is
    ``x = x0 - g3 x0^2 / (2 gp)``; delta(phi + x) is its Taylor polynomial to x^3; each
    deepest point moves by ``(rho x + rho' x^2/2) t - rho x^2/2 n``. The error left is
    O(x0^3) (``rp = 0``, not computed: O(x0^2)). Returns
    ``(delta, nx, ny, r_ic_x, r_ic_y, r_jc_x, r_jc_y)`` (contact_superellipse's order).
    """
    delta = e[0]
    g = e[1]
    gp = e[2]
    sxa = e[3]
    sya = e[4]
    rhoa = e[5]
    rpa = e[9]
    sxb = e[6]
    syb = e[7]
    rhob = e[8]
    rpb = e[10]
    g3 = rpa + rpb - g
    x = x0 - 0.5 * g3 * x0 * x0 * w
    x2 = x * x
    d = delta + x * (g + x * (0.5 * gp + x * (g3 * (1.0 / 6.0))))
    ta = rhoa * x + 0.5 * rpa * x2                 # along t = (-ny, nx)
    tb = rhob * x + 0.5 * rpb * x2
    na = 0.5 * rhoa * x2                           # along -n
    nb = 0.5 * rhob * x2
    pax = ca * sxa - sa * sya - ta * ny - na * nx  # deepest point of a (from c_a)
    pay = sa * sxa + ca * sya + ta * nx - na * ny
    pbx = lx - (cb * sxb - sb * syb) + tb * ny + nb * nx   # deepest point of b
    pby = ly - (sb * sxb + cb * syb) - tb * nx + nb * ny
    cx = 0.5 * (pax + pbx)
    cy = 0.5 * (pay + pby)
    c = 1.0 - 0.5 * x2                             # |x| < 1e-5: cos x, sin x to 1e-21
    sn = x * (1.0 - x2 * (1.0 / 6.0))
    return d, c * nx - sn * ny, sn * nx + c * ny, cx, cy, cx - lx, cy - ly


@njit(cache=True, inline="always", error_model="numpy")
def finish1(nx, ny, x, e, lx, ly, ca, sa, cb, sb):
    """``finish`` to first order (``|x| < LIN_TOL``: error O(x^2) < 1e-14 rad), cheaper:
    ``delta + g x / 2``, deepest points moved by ``rho x`` along the tangent (``e`` the
    ``eval_normal`` tuple at n)."""
    delta = e[0]
    g = e[1]
    sxa = e[3]
    sya = e[4]
    rhoa = e[5]
    sxb = e[6]
    syb = e[7]
    rhob = e[8]
    tx = -ny * x
    ty = nx * x
    pax = ca * sxa - sa * sya + rhoa * tx          # deepest point of a (from c_a)
    pay = sa * sxa + ca * sya + rhoa * ty
    pbx = lx - (cb * sxb - sb * syb) - rhob * tx   # deepest point of b (from c_a)
    pby = ly - (sb * sxb + cb * syb) - rhob * ty
    cx = 0.5 * (pax + pbx)
    cy = 0.5 * (pay + pby)
    c = 1.0 - 0.5 * x * x                          # cos x, sin x to 1e-22
    return delta + 0.5 * g * x, c * nx - x * ny, x * nx + c * ny, cx, cy, cx - lx, cy - ly


@njit(cache=True, inline="always", error_model="numpy")
def _lin_tol(ei, ej):
    """The largest last step ``finish`` applies: two ellipses (rho' known) or not."""
    return LIN_TOL_ELLIPSE if (ei == 1.0 and ej == 1.0) else LIN_TOL


@njit(cache=True, error_model="numpy")
def _polish(lx, ly, ca, sa, rxi, ryi, ei, cb, sb, rxj, ryj, ej, nx, ny):
    """A separating axis n moved by Newton towards the deepest one (the minimum of delta,
    minus the gap), so that it stays separating while the pair stays apart and, when the
    pair comes into contact, Newton from it finds the new contact normal. Every iterate
    kept has delta < 0. Returns the cache ``(nx + SEP_SHIFT, ny)``."""
    for it in range(NEWTON_MAX):
        r = eval_normal(nx, ny, lx, ly, ca, sa, rxi, ryi, ei, cb, sb, rxj, ryj, ej)
        d = r[0]
        gp = r[2]
        if not gp > 0.0:
            break
        x = -r[1] / gp
        if abs(x) < LIN_TOL or abs(x) > STEP_MAX:
            break
        mx, my = rotate(nx, ny, x)
        if not eval_normal(mx, my, lx, ly, ca, sa, rxi, ryi, ei, cb, sb, rxj, ryj, ej)[0] < d:
            break
        nx = mx
        ny = my
    return nx + SEP_SHIFT, ny


@njit(cache=True, inline="always", error_model="numpy")
def _finish_or_apart(nx, ny, x, w, e, lx, ly, ca, sa, cb, sb):
    """``finish`` (``finish1`` for ``|x| < LIN_TOL``) of the evaluation ``e`` (an
    ``eval_normal`` tuple) with the new cache: the normal for a contact, the (deepest)
    axis for a pair just apart."""
    if abs(x) < LIN_TOL:
        r = finish1(nx, ny, x, e, lx, ly, ca, sa, cb, sb)
    else:
        r = finish(nx, ny, x, w, e, lx, ly, ca, sa, cb, sb)
    if r[0] > 0.0:
        return r + (r[1], r[2])
    return _NONE + (r[1] + SEP_SHIFT, r[2])


@njit(cache=True, error_model="numpy")
def _newton(lx, ly, ca, sa, rxi, ryi, ei, cb, sb, rxj, ryj, ej, nx, ny):
    """Newton from the unit normal n. Returns ``(code, outputs..., cx, cy)``:
    code 1 contact / separated (outputs and cache final), 0 failed (full search)."""
    tol = _lin_tol(ei, ej)
    size = tol * (rxi + ryi + rxj + ryj)
    for it in range(NEWTON_MAX):
        e = eval_normal(nx, ny, lx, ly, ca, sa, rxi, ryi, ei, cb, sb, rxj, ryj, ej)
        if e[0] < 0.0:                                # a separating axis: apart
            return (1,) + _NONE + _polish(lx, ly, ca, sa, rxi, ryi, ei, cb, sb, rxj, ryj,
                                          ej, nx, ny)
        if not e[2] > 0.0:
            break
        w = 1.0 / e[2]
        x = -e[1] * w
        ax = abs(x)
        if ax < tol and (e[5] + e[8]) * ax < size:
            return (1,) + _finish_or_apart(nx, ny, x, w, e, lx, ly, ca, sa, cb, sb)
        if ax > STEP_MAX:
            break
        nx, ny = rotate(nx, ny, x)
    return (0,) + _NONE + (math.nan, 0.0)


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
    ``contact_superellipse``. The common cases (a separating axis that still separates,
    a contact whose first Newton step is applied by ``finish``: one evaluation) are in
    line; the rest goes to ``_newton`` (from the turned normal) and ``_full``.
    """
    if cx == cx:                                      # not NaN
        sep = cx > 2.0
        nx = cx - SEP_SHIFT if sep else cx
        ny = cy
        e = eval_normal(nx, ny, lx, ly, ca, sa, rxi, ryi, ei, cb, sb, rxj, ryj, ej)
        if e[0] < 0.0:
            return _NONE + (nx + SEP_SHIFT, ny)
        if not sep and e[2] > 0.0:
            tol = _lin_tol(ei, ej)
            w = 1.0 / e[2]
            x = -e[1] * w
            ax = abs(x)
            if ax < tol and (e[5] + e[8]) * ax < tol * (rxi + ryi + rxj + ryj):
                return _finish_or_apart(nx, ny, x, w, e, lx, ly, ca, sa, cb, sb)
            if ax < STEP_MAX:                         # Newton goes on from n turned by x
                nx, ny = rotate(nx, ny, x)
        r = _newton(lx, ly, ca, sa, rxi, ryi, ei, cb, sb, rxj, ryj, ej, nx, ny)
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


#: rows of the per-pair scratch of ``ellipse_pass`` (gathered inputs, then outputs)
EP_ROWS = 20


@njit(cache=True, error_model="numpy")      # no fastmath: see integrate.warm_prepare
def ellipse_pass(w, m):
    """The common cases of ``contact_warm_cs`` for the first m pairs at once, two
    ellipses each, in a loop without branches (the compiler vectorises it).

    ``w`` (EP_ROWS, >= m): rows 0-11 hold per pair ``lx, ly, cx, cy, ca, sa, cb, sb,
    rxa, rya, rxb, ryb`` (gathered by the caller); rows 12-19 receive ``overlap, nx, ny,
    r_ic_x, r_ic_y, new_cx, new_cy, done``. ``done`` is 1 where the result is final (an
    evaluation at the cached vector shows the pair apart; or a contact whose first
    Newton step is below ``LIN_TOL``, applied by ``finish1``, or below
    ``LIN_TOL_ELLIPSE``, applied by ``finish`` as ``contact_warm_cs`` does) and 0 where
    ``contact_warm_cs`` must run (no cache, larger steps, ...); the final results are
    those of ``contact_warm_cs`` (same formulas). Mid-relaxation most steps of a
    contact normal lie between the two tolerances: with ``finish`` here the pass
    settles 81-93 % of the pairs instead of 29-46 % (docs/performance.md).
    """
    for k in range(m):
        lx = w[0, k]
        ly = w[1, k]
        cx = w[2, k]
        sep = cx > 2.0
        nx = cx - SEP_SHIFT if sep else cx
        ny = w[3, k]
        ca = w[4, k]
        sa = w[5, k]
        cb = w[6, k]
        sb = w[7, k]
        e = eval_normal(nx, ny, lx, ly, ca, sa, w[8, k], w[9, k], 1.0,
                        cb, sb, w[10, k], w[11, k], 1.0)
        x = -e[1] / e[2]
        ax = abs(x)
        rs = w[8, k] + w[9, k] + w[10, k] + w[11, k]
        first = e[2] > 0.0 and ax < LIN_TOL and (e[5] + e[8]) * ax < LIN_TOL * rs
        # steps up to LIN_TOL_ELLIPSE: contact_warm_cs's second-order finish, its formulas
        wi = 1.0 / e[2]
        x2 = -e[1] * wi
        ax2 = abs(x2)
        second = (e[2] > 0.0 and ax2 < LIN_TOL_ELLIPSE and ax2 >= LIN_TOL
                  and (e[5] + e[8]) * ax2 < LIN_TOL_ELLIPSE * rs)
        ok = first or second
        r1 = finish1(nx, ny, x, e, lx, ly, ca, sa, cb, sb)
        r2 = finish(nx, ny, x2, wi, e, lx, ly, ca, sa, cb, sb)
        r = r1 if first else r2
        apart = e[0] < 0.0
        contact = ok and not (sep or apart)
        hit = contact and r[0] > 0.0
        w[12, k] = r[0] if hit else -1.0
        w[13, k] = r[1]
        w[14, k] = r[2]
        w[15, k] = r[3]
        w[16, k] = r[4]
        w[17, k] = nx + SEP_SHIFT if apart else (r[1] if hit else r[1] + SEP_SHIFT)
        w[18, k] = ny if apart else r[2]
        w[19, k] = 1.0 if (apart or contact) else 0.0


@njit(cache=True, error_model="numpy")      # no fastmath: see integrate.warm_prepare
def ellipse_pass_newton(w, m):
    """The next common case of ``contact_warm_cs`` for the pairs :func:`ellipse_pass`
    left (``done`` = 0), two ellipses each, branch-free: a cached contact normal whose
    Newton step x is below ``TAYLOR_STEP``: ``contact_warm_cs`` turns n by x
    (``rotate_small``) and ``_newton`` evaluates there; where that second
    step is final (the tests of ``_newton``) its result is that of ``contact_warm_cs``,
    the same formulas. Rows as :func:`ellipse_pass`; the rest stays ``done`` = 0. Run
    while a relaxation moves the grains (early steps, a heating ramp), when the first
    pass leaves many pairs."""
    for k in range(m):
        lx = w[0, k]
        ly = w[1, k]
        cx = w[2, k]
        sep = cx > 2.0
        nx = cx
        ny = w[3, k]
        ca = w[4, k]
        sa = w[5, k]
        cb = w[6, k]
        sb = w[7, k]
        rs = w[8, k] + w[9, k] + w[10, k] + w[11, k]
        e = eval_normal(nx, ny, lx, ly, ca, sa, w[8, k], w[9, k], 1.0,
                        cb, sb, w[10, k], w[11, k], 1.0)
        x = -e[1] * (1.0 / e[2])
        mx, my = rotate_small(nx, ny, x)              # rotate(n, x) for |x| < TAYLOR_STEP
        f = eval_normal(mx, my, lx, ly, ca, sa, w[8, k], w[9, k], 1.0,
                        cb, sb, w[10, k], w[11, k], 1.0)
        wi = 1.0 / f[2]
        y = -f[1] * wi
        ay = abs(y)
        ax = abs(x)
        at_n = ax < LIN_TOL_ELLIPSE and (e[5] + e[8]) * ax < LIN_TOL_ELLIPSE * rs
        final = (e[0] >= 0.0 and e[2] > 0.0 and not at_n and ax < TAYLOR_STEP and f[0] >= 0.0
                 and f[2] > 0.0 and ay < LIN_TOL_ELLIPSE
                 and (f[5] + f[8]) * ay < LIN_TOL_ELLIPSE * rs)
        r1 = finish1(mx, my, y, f, lx, ly, ca, sa, cb, sb)
        r2 = finish(mx, my, y, wi, f, lx, ly, ca, sa, cb, sb)
        r = r1 if ay < LIN_TOL else r2
        take = w[19, k] == 0.0 and not sep and final
        hit = r[0] > 0.0
        w[12, k] = (r[0] if hit else -1.0) if take else w[12, k]
        w[13, k] = r[1] if take else w[13, k]
        w[14, k] = r[2] if take else w[14, k]
        w[15, k] = r[3] if take else w[15, k]
        w[16, k] = r[4] if take else w[16, k]
        w[17, k] = (r[1] if hit else r[1] + SEP_SHIFT) if take else w[17, k]
        w[18, k] = r[2] if take else w[18, k]
        w[19, k] = 1.0 if take else w[19, k]
