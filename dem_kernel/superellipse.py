"""2D superellipse contact geometry as Numba kernels (paper Eq. 23).

A particle has centre ``(x, y)``, orientation ``theta`` (its local x axis is at angle
``theta`` from the global x axis), semi-axes ``rx, ry`` and squareness ``eps``::

    |x/rx|^(2/eps) + |y/ry|^(2/eps) = 1          (local frame)

``eps = 1``: ellipse (``rx = ry``: disk); ``eps < 1``: squarer. Supported and tested:
``0.4 <= eps <= 1``; the formulas hold for ``0 < eps < 2`` (convex shapes) but are not
tested outside the supported range.

Method (common normal, parameterised by the normal angle)
---------------------------------------------------------
With ``p = 2/eps`` the shape is the unit ball of a weighted p-norm, so its support
function is the dual (q-)norm, ``q = p/(p-1) = 2/(2-eps)``; in the local frame, for a
unit normal ``n``::

    h(n) = ((rx|nx|)^q + (ry|ny|)^q)^(1/q)                       (support function)
    s(n) = grad h = (rx sgn(nx) (rx|nx|/h)^(q-1), ry sgn(ny) (ry|ny|/h)^(q-1))
    rho(n) = (q-1) rx^2 ry^2 (rx|nx| ry|ny|)^(q-2) / h^(2q-1)     (radius of curvature)

``s(n)`` is *the* boundary point whose outward normal is ``n`` (closed form, no
iteration). For a pair a, b with ``d = c_b - c_a`` and ``n = (cos phi, sin phi)``, the
overlap of the projections of a and b on ``n`` is::

    delta(phi) = h_a(n) + h_b(n) - n . d

(central symmetry: ``h_b(-n) = h_b(n)``). ``delta(phi) < 0`` for some ``phi`` is a
separating axis; otherwise the penetration depth (minimum translation distance) is
``min_phi delta``. Its stationarity condition
``delta'(phi) = (p_a - p_b) . t = 0`` (``p_a = c_a + s_a(n)``, ``p_b = c_b - s_b(n)``,
``t = (-sin phi, cos phi)``) is exactly the common-normal condition: the outward normals
at ``p_a`` and ``p_b`` are ``n`` and ``-n`` and ``p_a - p_b = delta n``. So the
two-parameter common-normal problem reduces to one unknown, ``phi``, with
``delta'' = rho_a + rho_b - delta`` in closed form:

1. reject with bounding-box circles, then with the separating axis along the centres;
2. sample ``phi`` on the half circle facing b (the global minimum has ``n . d >= 0``:
   ``delta(n) - delta(-n) = -2 n . d``), ``N_SAMPLE`` intervals plus one margin interval
   on each side; any negative sample is a separating axis (exit, no contact);
3. every sample interval where ``delta'`` changes sign from - to + brackets a local
   minimum; each is refined by Newton on ``delta'`` safeguarded by bisection (the
   bracket is kept; ``rtsafe``), converging to ``|dphi| < PHI_TOL``;
4. the result is the smallest ``delta`` evaluated (every evaluation is an upper bound of
   the minimum, so the fall-back is always a sampled value: never NaN).

The contact point is the midpoint of the two deepest points ``(p_a + p_b)/2``; the
branch vectors are ``d_a = point - c_a``, ``d_b = point - c_b``.

Public kernels (``numba.njit(cache=True)``; ``contacts_batch`` is a Python wrapper)
-----------------------------------------------------------------------------------
``implicit, surface_point, surface_normal, surface_point_world, support_point,
support_point_world, bounding_radius, bounding_radii, contact, contact_branches,
contact_superellipse, contacts_batch, contacts_batch_into``. ``contact_superellipse``
takes the branch vector ``l = c_b - c_a`` and returns
``(overlap, nx, ny, d_a, d_b)`` with ``overlap <= 0`` for no contact, the calling
convention of ``integrate.pair_geometry``.

Known limit: on nearly parallel flat faces (small ``eps``) the deepest points, hence the
contact point, are ill-conditioned (e.g. ``eps = 0.4``: a relative rotation of 0.01 rad
moves the contact point by ~0.17 r along the face); overlap and normal stay well
conditioned.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

#: sample intervals on the half circle of normals facing the other particle
N_SAMPLE = 12
#: Newton/bisection stopping tolerance on the normal angle, rad
PHI_TOL = 1e-12
#: iteration cap of one refinement (bisection from pi/N_SAMPLE to PHI_TOL needs ~39)
MAX_ITER = 64
#: stand-in for an infinite radius of curvature (flat point of a squarish shape)
_RHO_BIG = 1e30
_COS_STEP = math.cos(math.pi / N_SAMPLE)
_SIN_STEP = math.sin(math.pi / N_SAMPLE)


# --------------------------------------------------------------------------- surface

@njit(cache=True)
def implicit(x, y, rx, ry, eps):
    """Implicit function ``|x/rx|^(2/eps) + |y/ry|^(2/eps) - 1`` (local frame; <0 inside)."""
    p = 2.0 / eps
    return abs(x / rx) ** p + abs(y / ry) ** p - 1.0


@njit(cache=True)
def surface_point(t, rx, ry, eps):
    """Local boundary point ``(rx sgn(c)|c|^eps, ry sgn(s)|s|^eps)``, ``c, s = cos t, sin t``."""
    c = math.cos(t)
    s = math.sin(t)
    return rx * math.copysign(abs(c) ** eps, c), ry * math.copysign(abs(s) ** eps, s)


@njit(cache=True)
def surface_normal(t, rx, ry, eps):
    """Local unit outward normal at parameter ``t``: ``~ (sgn(c)|c|^(2-eps)/rx, sgn(s)|s|^(2-eps)/ry)``."""
    c = math.cos(t)
    s = math.sin(t)
    nx = math.copysign(abs(c) ** (2.0 - eps), c) / rx
    ny = math.copysign(abs(s) ** (2.0 - eps), s) / ry
    nn = math.sqrt(nx * nx + ny * ny)
    return nx / nn, ny / nn


@njit(cache=True)
def surface_point_world(t, x, y, th, rx, ry, eps):
    """World boundary point and unit outward normal ``(px, py, nx, ny)`` at parameter ``t``."""
    lx, ly = surface_point(t, rx, ry, eps)
    mx, my = surface_normal(t, rx, ry, eps)
    c = math.cos(th)
    s = math.sin(th)
    return (x + c * lx - s * ly, y + s * lx + c * ly, c * mx - s * my, s * mx + c * my)


@njit(cache=True, inline="always", error_model="numpy")
def _support_ellipse(nx, ny, rx, ry):
    """``_support_local`` for eps = 1 (q = 2): one square root and one division."""
    a = rx * nx
    b = ry * ny
    h = math.sqrt(a * a + b * b)
    w = 1.0 / h
    rr = rx * ry * w
    return h, rx * a * w, ry * b * w, rr * rr * w


@njit(cache=True, inline="always", error_model="numpy")
def _support_general(nx, ny, rx, ry, eps):
    """``_support_local`` for any eps in (0, 2): two powers (the direct formulas take three).

    With ``M = max(a, b)``, ``m = min(a, b)`` (``a = rx|nx|``, ``b = ry|ny|``),
    ``r = (m/M)^q`` and ``E = (1 + r)^(-(q-1)/q) = (M/h)^(q-1)``:
    ``h = M (1 + r) E``, the support components are ``r_M E`` and ``r_m (r M/m) E``,
    and ``rho = (q-1) (rx ry)^2 r h / ((1 + r)^2 (a b)^2)``.
    """
    q = 2.0 / (2.0 - eps)
    a = rx * abs(nx)
    b = ry * abs(ny)
    big_a = a >= b
    big = a if big_a else b
    small = b if big_a else a
    if small > 0.0:
        ratio = small / big
        r = ratio ** q
        opr = 1.0 + r
        E = opr ** ((1.0 - q) / q)
        h = big * opr * E
        s_big = E
        s_small = r / ratio * E
        ab = a * b
        rho = (q - 1.0) * (rx * ry) ** 2 * r * h / (opr * opr * ab * ab)
        if rho > _RHO_BIG:
            rho = _RHO_BIG
    else:
        h = big
        s_big = 1.0
        s_small = 0.0
        rho = _RHO_BIG if q < 2.0 else 0.0   # eps > 1: corners, zero radius of curvature
    ux = s_big if big_a else s_small
    uy = s_small if big_a else s_big
    return h, math.copysign(rx * ux, nx), math.copysign(ry * uy, ny), rho


@njit(cache=True, inline="always", error_model="numpy")
def _support_local(nx, ny, rx, ry, eps):
    """Support of the centred shape for a *unit* local normal: ``(h, sx, sy, rho)``."""
    if eps == 1.0:
        return _support_ellipse(nx, ny, rx, ry)
    return _support_general(nx, ny, rx, ry, eps)


@njit(cache=True)
def support_point(nx, ny, rx, ry, eps):
    """Local boundary point whose outward normal is ``(nx, ny)`` (any length > 0).

    Returns ``(sx, sy, h)`` with ``h = max over the shape of n_unit . x`` (support function).
    """
    nn = math.sqrt(nx * nx + ny * ny)
    h, sx, sy, rho = _support_local(nx / nn, ny / nn, rx, ry, eps)
    return sx, sy, h


@njit(cache=True)
def support_point_world(nx, ny, x, y, th, rx, ry, eps):
    """World boundary point of a particle with outward (world) normal ``(nx, ny)``: ``(px, py, h)``.

    ``h`` is the support function of the centred shape (``n_unit . (p - c)``).
    """
    nn = math.sqrt(nx * nx + ny * ny)
    ux = nx / nn
    uy = ny / nn
    c = math.cos(th)
    s = math.sin(th)
    h, sx, sy, rho = _support_local(c * ux + s * uy, -s * ux + c * uy, rx, ry, eps)
    return x + c * sx - s * sy, y + s * sx + c * sy, h


@njit(cache=True)
def bounding_radius(rx, ry, eps):
    """Radius of the circumscribed circle (largest |boundary point|), exact.

    For ``eps >= 1`` it is ``max(rx, ry)``. For ``eps < 1`` the corners stick out:
    ``r^2(u) = rx^2 u^eps + ry^2 (1-u)^eps`` (``u = cos^2 t``) is concave, maximal at
    ``u/(1-u) = (rx/ry)^(2/(1-eps))`` (disk-like square ``rx = ry = r``:
    ``r 2^((1-eps)/2)``, up to ``sqrt(rx^2 + ry^2)`` as ``eps -> 0``). A relative margin
    of 1e-12 is added.
    """
    rmax = max(rx, ry)
    if eps >= 1.0:
        return rmax
    z = 2.0 / (1.0 - eps) * math.log(rx / ry)     # log(u / (1 - u))
    if z >= 0.0:
        e = math.exp(-z)
        u = 1.0 / (1.0 + e)
        v = e / (1.0 + e)
    else:
        e = math.exp(z)
        u = e / (1.0 + e)
        v = 1.0 / (1.0 + e)
    r2 = rx * rx * u ** eps + ry * ry * v ** eps
    r = math.sqrt(r2)
    if r < rmax:
        r = rmax
    return r * (1.0 + 1e-12)


@njit(cache=True)
def bounding_radii(rx, ry, eps):
    """``bounding_radius`` of arrays ``rx, ry, eps`` (n,); ``eps`` may have length 1."""
    n = rx.shape[0]
    out = np.empty(n)
    for i in range(n):
        e = eps[i] if eps.shape[0] > 1 else eps[0]
        out[i] = bounding_radius(rx[i], ry[i], e)
    return out


# --------------------------------------------------------------------------- contact

@njit(cache=True)
def _eval(phi, dx, dy, ca, sa, rxa, rya, epsa, cb, sb, rxb, ryb, epsb):
    """delta(phi), delta'(phi), delta''(phi) of the pair (d = c_b - c_a)."""
    return _eval_unit(math.cos(phi), math.sin(phi), dx, dy, ca, sa, rxa, rya, epsa,
                      cb, sb, rxb, ryb, epsb)


@njit(cache=True, inline="always")
def _eval_unit(nx, ny, dx, dy, ca, sa, rxa, rya, epsa, cb, sb, rxb, ryb, epsb):
    """``_eval`` at the unit normal ``(nx, ny)``."""
    # local normals (R^T n); local tangent of (lx, ly) is (-ly, lx)
    lax = ca * nx + sa * ny
    lay = -sa * nx + ca * ny
    lbx = cb * nx + sb * ny
    lby = -sb * nx + cb * ny
    ha, sxa, sya, rhoa = _support_local(lax, lay, rxa, rya, epsa)
    hb, sxb, syb, rhob = _support_local(lbx, lby, rxb, ryb, epsb)
    delta = ha + hb - (nx * dx + ny * dy)
    g = (-lay * sxa + lax * sya) + (-lby * sxb + lbx * syb) - (-ny * dx + nx * dy)
    return delta, g, rhoa + rhob - delta


@njit(cache=True)
def _refine(lo, hi, glo, ghi, dx, dy, shape_a, shape_b):
    """Local minimum of delta in [lo, hi] with delta'(lo) < 0 <= delta'(hi) (rtsafe);
    ``shape_a``, ``shape_b`` are the grains' ``(cos, sin, rx, ry, eps)``.

    Newton on delta' with the sign-change bracket kept, bisection when a Newton step
    leaves the bracket or does not halve |delta'|. Returns ``(delta, phi)`` at the last
    iterate (the root of delta', a local minimum of delta).
    """
    ca, sa, rxa, rya, epsa = shape_a
    cb, sb, rxb, ryb, epsb = shape_b
    x = lo - glo * (hi - lo) / (ghi - glo)      # regula-falsi start
    if not (lo < x < hi):
        x = 0.5 * (lo + hi)
    dxold = hi - lo
    dxs = dxold
    f = 0.0
    for it in range(MAX_ITER):
        f, g, gp = _eval(x, dx, dy, ca, sa, rxa, rya, epsa, cb, sb, rxb, ryb, epsb)
        if g == 0.0 or abs(dxs) < PHI_TOL or it == MAX_ITER - 1:
            break
        if g < 0.0:
            lo = x
        else:
            hi = x
        if (((x - hi) * gp - g) * ((x - lo) * gp - g) > 0.0
                or abs(2.0 * g) > abs(dxold * gp)):
            dxold = dxs
            dxs = 0.5 * (hi - lo)
            x = lo + dxs
        else:
            dxold = dxs
            dxs = g / gp
            x = x - dxs
        if hi - lo < PHI_TOL:
            x = 0.5 * (lo + hi)
            dxs = 0.0
    return f, x


@njit(cache=True)
def _contact_rel(dx, dy, ca, sa, rxa, rya, epsa, cb, sb, rxb, ryb, epsb):
    """Contact of b (centre offset d = c_b - c_a) with a; orientations as cos/sin.

    Returns ``(delta, nx, ny, dax, day, dbx, dby)``: overlap, unit normal a -> b, branch
    vectors point - c_a and point - c_b. ``delta = -1`` and zeros when not in contact.
    """
    d2 = dx * dx + dy * dy
    # cheap reject: the bounding box circle sqrt(rx^2 + ry^2) contains any eps <= 2 shape
    rab = math.sqrt(rxa * rxa + rya * rya) + math.sqrt(rxb * rxb + ryb * ryb)
    if d2 >= rab * rab:
        return -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    # disk-disk: exact closed form
    if rxa == rya and rxb == ryb and epsa == 1.0 and epsb == 1.0:
        rs = rxa + rxb
        if d2 >= rs * rs:
            return -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        dist = math.sqrt(d2)
        if dist > 0.0:
            nx = dx / dist
            ny = dy / dist
        else:
            nx = 1.0
            ny = 0.0
        delta = rs - dist
        ai = rxa - 0.5 * delta
        aj = rxb - 0.5 * delta
        return delta, nx, ny, ai * nx, ai * ny, -aj * nx, -aj * ny
    return _contact_general(dx, dy, ca, sa, rxa, rya, epsa, cb, sb, rxb, ryb, epsb)


@njit(cache=True)
def _search(dx, dy, ca, sa, rxa, rya, epsa, cb, sb, rxb, ryb, epsb):
    """The common-normal search (steps 2-4 of the module doc): ``(delta, phi)``.

    ``delta > 0``: the penetration depth and its normal angle; ``delta < 0``: ``phi`` is
    a separating axis (the first one met); ``delta == 0``: touching.
    """
    d2 = dx * dx + dy * dy
    phid = math.atan2(dy, dx) if d2 > 0.0 else 0.0
    # separating axis along the centre line
    best, g0, gp0 = _eval(phid, dx, dy, ca, sa, rxa, rya, epsa, cb, sb, rxb, ryb, epsb)
    if best < 0.0:
        return best, phid
    bphi = phid
    rbest = 1e300
    rphi = phid
    tie = 1e-13 * (rxa + rya + rxb + ryb)
    step = math.pi / N_SAMPLE
    phi0 = phid - 0.5 * math.pi - step
    ux = math.cos(phi0)
    uy = math.sin(phi0)
    pprev = phi0
    gprev = 0.0                     # no bracket before the first sample
    for i in range(N_SAMPLE + 3):
        phi = phi0 + i * step
        if i > 0:
            # the samples' normals by rotation (rounding ~1e-15: they only bracket minima)
            t = _COS_STEP * ux - _SIN_STEP * uy
            uy = _SIN_STEP * ux + _COS_STEP * uy
            ux = t
        f, g, gp = _eval_unit(ux, uy, dx, dy, ca, sa, rxa, rya, epsa,
                              cb, sb, rxb, ryb, epsb)
        if f < 0.0:
            return f, phi
        if f < best:
            best = f
            bphi = phi
        if gprev < 0.0 and g >= 0.0:
            fr, pr = _refine(pprev, phi, gprev, g, dx, dy, (ca, sa, rxa, rya, epsa),
                             (cb, sb, rxb, ryb, epsb))
            if fr < rbest:
                rbest = fr
                rphi = pr
        pprev = phi
        gprev = g
    # a refined minimum beats the samples unless they are lower by more than rounding
    # (selecting by value alone would lose the precision of phi)
    if rbest <= best + tie:
        best = rbest
        bphi = rphi
    return best, bphi


@njit(cache=True)
def _contact_at(phi, delta, dx, dy, ca, sa, rxa, rya, epsa, cb, sb, rxb, ryb, epsb):
    """Outputs ``(delta, nx, ny, dax, day, dbx, dby)`` of a contact of normal angle phi."""
    nx = math.cos(phi)
    ny = math.sin(phi)
    ha, sxa, sya, rhoa = _support_local(ca * nx + sa * ny, -sa * nx + ca * ny, rxa, rya, epsa)
    hb, sxb, syb, rhob = _support_local(cb * nx + sb * ny, -sb * nx + cb * ny, rxb, ryb, epsb)
    # deepest points relative to c_a: p_a = s_a(n), p_b = d - s_b(n)
    pax = ca * sxa - sa * sya
    pay = sa * sxa + ca * sya
    pbx = dx - (cb * sxb - sb * syb)
    pby = dy - (sb * sxb + cb * syb)
    dax = 0.5 * (pax + pbx)
    day = 0.5 * (pay + pby)
    return delta, nx, ny, dax, day, dax - dx, day - dy


@njit(cache=True)
def _contact_general(dx, dy, ca, sa, rxa, rya, epsa, cb, sb, rxb, ryb, epsb):
    """``_contact_rel`` without the reject and disk shortcuts (the common-normal search)."""
    best, bphi = _search(dx, dy, ca, sa, rxa, rya, epsa, cb, sb, rxb, ryb, epsb)
    if not best > 0.0:      # touching (or a separating axis between samples)
        return -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    return _contact_at(bphi, best, dx, dy, ca, sa, rxa, rya, epsa, cb, sb, rxb, ryb, epsb)


@njit(cache=True)
def contact_superellipse(lx, ly, tha, rxa, rya, epsa, thb, rxb, ryb, epsb):
    """Contact from the branch vector ``l = c_b - c_a`` (the DEM's calling convention).

    Returns ``(overlap, nx, ny, dax, day, dbx, dby)``: ``overlap <= 0`` (-1) means no
    contact (then the rest is 0); ``n`` unit, from a to b; ``d_a = point - c_a``,
    ``d_b = point - c_b`` (branch vectors to the contact point).
    """
    return _contact_rel(lx, ly, math.cos(tha), math.sin(tha), rxa, rya, epsa,
                        math.cos(thb), math.sin(thb), rxb, ryb, epsb)


@njit(cache=True)
def contact_branches(xa, ya, tha, rxa, rya, epsa, xb, yb, thb, rxb, ryb, epsb):
    """Like ``contact`` plus branch vectors:
    ``(in_contact, overlap, nx, ny, cx, cy, dax, day, dbx, dby)``."""
    dx = xb - xa
    dy = yb - ya
    delta, nx, ny, dax, day, dbx, dby = _contact_rel(
        dx, dy, math.cos(tha), math.sin(tha), rxa, rya, epsa,
        math.cos(thb), math.sin(thb), rxb, ryb, epsb)
    if delta > 0.0:
        return True, delta, nx, ny, xa + dax, ya + day, dax, day, dbx, dby
    # no contact: normal along the centres, point between the centres
    dist = math.sqrt(dx * dx + dy * dy)
    if dist > 0.0:
        ux = dx / dist
        uy = dy / dist
    else:
        ux = 1.0
        uy = 0.0
    return (False, 0.0, ux, uy, xa + 0.5 * dx, ya + 0.5 * dy,
            0.5 * dx, 0.5 * dy, -0.5 * dx, -0.5 * dy)


@njit(cache=True)
def contact(xa, ya, tha, rxa, rya, epsa, xb, yb, thb, rxb, ryb, epsb):
    """Contact of particles a and b: ``(in_contact, overlap, nx, ny, cx, cy)``.

    ``overlap >= 0`` is the penetration depth (minimum translation distance) along the
    unit normal ``n`` (from a to b); ``(cx, cy)`` is the midpoint of the two deepest
    points. Not in contact: ``(False, 0, unit centre line, midpoint of the centres)``.
    """
    r = contact_branches(xa, ya, tha, rxa, rya, epsa, xb, yb, thb, rxb, ryb, epsb)
    return r[0], r[1], r[2], r[3], r[4], r[5]


@njit(cache=True, parallel=True)
def contacts_batch_into(pairs, x, y, th, rx, ry, eps, shift,
                        overlap, normal, point, branch_a, branch_b):
    """Batched contacts written into preallocated outputs (no allocation).

    pairs (m, 2) int: particle indices (a, b); x, y, th, rx, ry, eps (n,) (``eps`` may
    have length 1); shift (m, 2): periodic image shift added to the centre of b.
    Outputs: overlap (m,) (0 when not in contact), normal (m, 2) (a -> b; centre line
    when not in contact), point (m, 2) world contact point, branch_a / branch_b (m, 2)
    ``point - c_a`` and ``point - (c_b + shift)``. Returns the number of contacts.
    """
    m = pairs.shape[0]
    single_eps = eps.shape[0] == 1
    ncon = 0
    for k in prange(m):
        i = pairs[k, 0]
        j = pairs[k, 1]
        ei = eps[0] if single_eps else eps[i]
        ej = eps[0] if single_eps else eps[j]
        r = contact_branches(x[i], y[i], th[i], rx[i], ry[i], ei,
                             x[j] + shift[k, 0], y[j] + shift[k, 1], th[j], rx[j], ry[j], ej)
        overlap[k] = r[1]
        normal[k, 0] = r[2]
        normal[k, 1] = r[3]
        point[k, 0] = r[4]
        point[k, 1] = r[5]
        branch_a[k, 0] = r[6]
        branch_a[k, 1] = r[7]
        branch_b[k, 0] = r[8]
        branch_b[k, 1] = r[9]
        if r[0]:
            ncon += 1
    return ncon


def contacts_batch(pairs, x, y, th, rx, ry, eps, shift):
    """Batched contacts: ``(overlap (m,), normal (m, 2), point (m, 2), branch_a, branch_b)``.

    Python wrapper: allocates the outputs and calls the parallel kernel
    ``contacts_batch_into`` (call that one from jitted code). Not itself jitted: a cached
    njit function calling a cached ``parallel=True`` one segfaults on cache load in
    numba 0.61 when the callee was not loaded first.
    """
    pairs = np.ascontiguousarray(pairs)
    m = pairs.shape[0]
    overlap = np.empty(m)
    normal = np.empty((m, 2))
    point = np.empty((m, 2))
    branch_a = np.empty((m, 2))
    branch_b = np.empty((m, 2))
    contacts_batch_into(pairs, x, y, th, rx, ry, eps, np.asarray(shift, dtype=np.float64),
                        overlap, normal, point, branch_a, branch_b)
    return overlap, normal, point, branch_a, branch_b
