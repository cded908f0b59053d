"""Superellipse contact geometry (dem_kernel/superellipse.py) against independent references.

References used here do not go through the kernel's support-function formulas:
closed-form disk contact; a brute force on densely sampled boundaries (parametric and
polar samples, 20000 points per particle) that minimises the projected overlap over
candidate normals (separating-axis / minimum translation distance); the implicit
function and its gradient; and the definition of the penetration depth itself (moving b
by ``overlap * n`` makes the particles touch).
"""
import math
import time

import numpy as np
import pytest
from numba import njit

from dem_kernel import superellipse as se

NB = 20000          # boundary samples per particle for the brute force


# ------------------------------------------------------------------ brute force (independent)

def boundary_samples(x, y, th, rx, ry, eps, n=NB):
    """World boundary points: n/2 from the parametric form, n/2 from the polar form."""
    m = n // 2
    t = np.linspace(0.0, 2 * np.pi, m, endpoint=False)
    c, s = np.cos(t), np.sin(t)
    lx1 = rx * np.sign(c) * np.abs(c) ** eps
    ly1 = ry * np.sign(s) * np.abs(s) ** eps
    p = 2.0 / eps
    psi = np.linspace(0.0, 2 * np.pi, n - m, endpoint=False) + np.pi / (n - m)
    c, s = np.cos(psi), np.sin(psi)
    r = (np.abs(c / rx) ** p + np.abs(s / ry) ** p) ** (-1.0 / p)
    lx = np.concatenate([lx1, r * c])
    ly = np.concatenate([ly1, r * s])
    ct, st = math.cos(th), math.sin(th)
    return np.stack([x + ct * lx - st * ly, y + st * lx + ct * ly], axis=1)


@njit(cache=True)
def _proj_overlap(PA, PB, phis, out):
    for k in range(phis.shape[0]):
        nx = math.cos(phis[k])
        ny = math.sin(phis[k])
        ha = -1e300
        for i in range(PA.shape[0]):
            v = PA[i, 0] * nx + PA[i, 1] * ny
            if v > ha:
                ha = v
        lb = 1e300
        for i in range(PB.shape[0]):
            v = PB[i, 0] * nx + PB[i, 1] * ny
            if v < lb:
                lb = v
        out[k] = ha - lb


def brute_contact(a, b):
    """Penetration depth and normal angle by minimising the sampled projected overlap."""
    PA = boundary_samples(*a)
    PB = boundary_samples(*b)
    phid = math.atan2(b[1] - a[1], b[0] - a[0])
    phis = phid + np.linspace(-0.55 * np.pi, 0.55 * np.pi, 1001)
    for level in range(3):                  # coarse grid, then two zooms (x100 each)
        out = np.empty(phis.size)
        _proj_overlap(PA, PB, phis, out)
        k = int(np.argmin(out))
        step = phis[1] - phis[0]
        best, bphi = out[k], phis[k]
        phis = bphi + np.linspace(-2 * step, 2 * step, 401)
    return best, bphi


# ------------------------------------------------------------------ helpers

def call(a, b):
    return se.contact_branches(*a, *b)


def touching_distance(a, b_shape, u):
    """Centre distance along unit u at which b (th, rx, ry, eps) just touches a (bisection)."""
    lo, hi = 0.0, se.bounding_radius(*a[3:]) + se.bounding_radius(*b_shape[1:])
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        b = (a[0] + mid * u[0], a[1] + mid * u[1]) + tuple(b_shape)
        if call(a, b)[0]:
            lo = mid
        else:
            hi = mid
    return hi


def random_pair(rng, eps_a, eps_b, aspect, rel_overlap):
    """A at a random pose, b along a random direction, pushed in by rel_overlap * size."""
    rya = 1.0
    a = (rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-np.pi, np.pi),
         aspect * rya, rya, eps_a)
    b_shape = (rng.uniform(-np.pi, np.pi), aspect * rng.uniform(0.7, 1.0),
               rng.uniform(0.7, 1.0), eps_b)
    ang = rng.uniform(-np.pi, np.pi)
    u = (math.cos(ang), math.sin(ang))
    dist = touching_distance(a, b_shape, u) - rel_overlap * rya
    b = (a[0] + dist * u[0], a[1] + dist * u[1]) + b_shape
    return a, b


def angle_diff(p, q):
    return abs((p - q + np.pi) % (2 * np.pi) - np.pi)


def implicit_grad(x, y, rx, ry, eps):
    p = 2.0 / eps
    gx = p * np.sign(x) * np.abs(x / rx) ** (p - 1) / rx
    gy = p * np.sign(y) * np.abs(y / ry) ** (p - 1) / ry
    return np.array([gx, gy]) / math.hypot(gx, gy)


def to_local(pt, part):
    x, y, th = part[:3]
    c, s = math.cos(th), math.sin(th)
    dx, dy = pt[0] - x, pt[1] - y
    return c * dx + s * dy, -s * dx + c * dy


def rot(v, th):
    c, s = math.cos(th), math.sin(th)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


# ------------------------------------------------------------------ surface primitives

@pytest.mark.parametrize("eps", [1.0, 0.7, 0.5, 0.4])
def test_surface_support_and_bounding_radius(eps):
    rx, ry = 1.5, 1.0
    for t in np.linspace(-np.pi, np.pi, 37):
        px, py = se.surface_point(t, rx, ry, eps)
        assert abs(se.implicit(px, py, rx, ry, eps)) < 1e-12
        nx, ny = se.surface_normal(t, rx, ry, eps)
        if abs(px) > 1e-6 and abs(py) > 1e-6:          # gradient defined and finite
            g = implicit_grad(px, py, rx, ry, eps)
            assert abs(nx - g[0]) < 1e-10 and abs(ny - g[1]) < 1e-10
        sx, sy, h = se.support_point(nx, ny, rx, ry, eps)
        assert math.hypot(sx - px, sy - py) < 1e-9
        assert abs(h - (nx * px + ny * py)) < 1e-12
    # support function = max projection of a dense boundary sample
    P = boundary_samples(0.0, 0.0, 0.0, rx, ry, eps)
    for phi in np.linspace(0, 2 * np.pi, 25):
        n = np.array([math.cos(phi), math.sin(phi)])
        h = se.support_point(n[0], n[1], rx, ry, eps)[2]
        assert -1e-12 <= h - (P @ n).max() < 1e-6
    # circumscribed circle
    rb = se.bounding_radius(rx, ry, eps)
    rs = np.hypot(P[:, 0], P[:, 1]).max()
    assert -1e-12 <= rb - rs < 1e-6
    if eps < 1.0:
        assert rb > max(rx, ry) + 1e-3          # corners stick out beyond max(rx, ry)
    assert abs(se.bounding_radius(1.0, 1.0, 0.5) - 2 ** 0.25) < 1e-11
    rr = se.bounding_radii(np.array([rx, 1.0]), np.array([ry, 1.0]), np.array([eps, 0.5]))
    assert rr[0] == rb and rr[1] == se.bounding_radius(1.0, 1.0, 0.5)
    # world transform
    x, y, th = 0.3, -0.2, 0.7
    qx, qy, mx, my = se.surface_point_world(0.4, x, y, th, rx, ry, eps)
    wx, wy, h = se.support_point_world(mx, my, x, y, th, rx, ry, eps)
    assert math.hypot(wx - qx, wy - qy) < 1e-9


# ------------------------------------------------------------------ disks

def test_disks_exact():
    rng = np.random.default_rng(1)
    for _ in range(200):
        ra, rb = rng.uniform(0.5, 2.0, 2)
        xa, ya = rng.uniform(-1, 1, 2)
        ang = rng.uniform(-np.pi, np.pi)
        dist = (ra + rb) * rng.uniform(0.9, 0.99999)
        xb, yb = xa + dist * math.cos(ang), ya + dist * math.sin(ang)
        d = math.hypot(xb - xa, yb - ya)
        ov = ra + rb - d
        n = ((xb - xa) / d, (yb - ya) / d)
        pt = (xa + (ra - ov / 2) * n[0], ya + (ra - ov / 2) * n[1])
        thA, thB = rng.uniform(-np.pi, np.pi, 2)
        r = se.contact(xa, ya, thA, ra, ra, 1.0, xb, yb, thB, rb, rb, 1.0)
        assert r[0]
        assert abs(r[1] - ov) < 1e-12
        assert abs(r[2] - n[0]) < 1e-12 and abs(r[3] - n[1]) < 1e-12
        assert abs(r[4] - pt[0]) < 1e-12 and abs(r[5] - pt[1]) < 1e-12
        # the general common-normal search (no disk shortcut) is exact as well
        g = se._contact_general(xb - xa, yb - ya, math.cos(thA), math.sin(thA), ra, ra, 1.0,
                                math.cos(thB), math.sin(thB), rb, rb, 1.0)
        assert abs(g[0] - ov) < 1e-12
        assert abs(g[1] - n[0]) < 1e-12 and abs(g[2] - n[1]) < 1e-12
        assert abs(xa + g[3] - pt[0]) < 1e-12 and abs(ya + g[4] - pt[1]) < 1e-12
        # separated
        f = 1.0 + rng.uniform(1e-9, 0.5)
        xs, ys = xa + f * (ra + rb) * math.cos(ang), ya + f * (ra + rb) * math.sin(ang)
        assert not se.contact(xa, ya, thA, ra, ra, 1.0, xs, ys, thB, rb, rb, 1.0)[0]


# ------------------------------------------------------------------ brute force comparison

CASES = [(1.0, 1.0), (0.7, 0.7), (0.5, 0.5), (1.0, 0.5), (0.4, 0.7)]


@pytest.mark.parametrize("eps_a,eps_b", CASES)
def test_against_brute_force(eps_a, eps_b):
    rng = np.random.default_rng(int(100 * eps_a + 10 * eps_b))
    rel = [1e-4, 1e-3, 3e-3, 1e-2, 1e-2, 3e-2, 0.1]
    errs, nerrs = [], []
    for k in range(14):
        a, b = random_pair(rng, eps_a, eps_b, 1.5, rel[k % len(rel)])
        r = call(a, b)
        ov_bf, phi_bf = brute_contact(a, b)
        assert r[0] and ov_bf > 0
        errs.append(abs(r[1] - ov_bf))
        nerrs.append(angle_diff(math.atan2(r[3], r[2]), phi_bf))
    # sampling resolution: boundary spacing ~ 2.5 * 2 pi / NB ~ 8e-4 -> support error
    # ~ spacing^2 * curvature; normal error ~ sqrt(support error / delta'')
    assert max(errs) < 2e-6, errs
    assert max(nerrs) < 3e-3, nerrs
    print(f"\neps {eps_a}/{eps_b}: max |overlap - brute| = {max(errs):.1e}, "
          f"max normal angle diff = {max(nerrs):.1e} rad")


@pytest.mark.parametrize("eps_a,eps_b", CASES)
def test_common_normal_and_minimum_translation(eps_a, eps_b):
    """Deepest points on the boundaries with normals n / -n; moving b by overlap*n touches."""
    rng = np.random.default_rng(7 + int(10 * eps_a))
    for k in range(40):
        a, b = random_pair(rng, eps_a, eps_b, rng.uniform(1.0, 2.0), 10 ** rng.uniform(-4, -1))
        ok, ov, nx, ny, cx, cy, dax, day, dbx, dby = call(a, b)
        assert ok and ov > 0
        n = np.array([nx, ny])
        assert abs(n @ n - 1) < 1e-14
        # branch vectors
        assert abs(cx - a[0] - dax) < 1e-14 and abs(cy - a[1] - day) < 1e-14
        assert abs(cx - b[0] - dbx) < 1e-14 and abs(cy - b[1] - dby) < 1e-14
        # deepest points p_a = c + ov/2 n, p_b = c - ov/2 n lie on the boundaries
        pa = np.array([cx, cy]) + 0.5 * ov * n
        pb = np.array([cx, cy]) - 0.5 * ov * n
        la = to_local(pa, a)
        lb = to_local(pb, b)
        assert abs(se.implicit(*la, *a[3:])) < 1e-9
        assert abs(se.implicit(*lb, *b[3:])) < 1e-9
        # outward normals there are n and -n (where the gradient is well conditioned)
        if min(abs(la[0]), abs(la[1])) > 1e-3:
            assert np.abs(rot(implicit_grad(*la, *a[3:]), a[2]) - n).max() < 1e-7
        if min(abs(lb[0]), abs(lb[1])) > 1e-3:
            assert np.abs(rot(implicit_grad(*lb, *b[3:]), b[2]) + n).max() < 1e-7
        # minimum translation: b moved by ov*n just touches a, a bit more separates
        size = min(a[4], b[4])
        bt = (b[0] + ov * nx, b[1] + ov * ny) + b[2:]
        rt = call(a, bt)
        assert (not rt[0]) or rt[1] < 1e-9 * size
        bs = (b[0] + (ov + 1e-7) * nx, b[1] + (ov + 1e-7) * ny) + b[2:]
        assert not call(a, bs)[0]
        bi = (b[0] + 0.5 * ov * nx, b[1] + 0.5 * ov * ny) + b[2:]
        ri = call(a, bi)
        assert ri[0] and abs(ri[1] - 0.5 * ov) < 1e-9 * size + 1e-6 * ov


# ------------------------------------------------------------------ symmetry / invariance

@pytest.mark.parametrize("eps_a,eps_b", CASES)
def test_swap_symmetry_and_rigid_motion(eps_a, eps_b):
    rng = np.random.default_rng(3 + int(10 * eps_b))
    for k in range(30):
        a, b = random_pair(rng, eps_a, eps_b, 1.5, 10 ** rng.uniform(-4, -1))
        r = call(a, b)
        s = call(b, a)
        assert r[0] and s[0]
        scale = r[1] + 1e-3
        assert abs(r[1] - s[1]) < 1e-10 * scale
        assert abs(r[2] + s[2]) < 1e-8 and abs(r[3] + s[3]) < 1e-8
        assert abs(r[4] - s[4]) < 1e-8 and abs(r[5] - s[5]) < 1e-8
        # rigid motion of both particles: rotation about a random point plus translation
        al = rng.uniform(-np.pi, np.pi)
        o = rng.uniform(-2, 2, 2)
        tr = rng.uniform(-5, 5, 2)

        def move(p):
            c = rot(np.array(p[:2]) - o, al) + o + tr
            return (c[0], c[1], p[2] + al) + p[3:]
        m = call(move(a), move(b))
        assert m[0]
        assert abs(m[1] - r[1]) < 1e-10 * scale
        assert np.abs(np.array(m[2:4]) - rot(r[2:4], al)).max() < 1e-8
        pt = rot(np.array(r[4:6]) - o, al) + o + tr
        assert np.abs(np.array(m[4:6]) - pt).max() < 1e-8


# ------------------------------------------------------------------ separated / tangent

@pytest.mark.parametrize("eps_a,eps_b", CASES)
def test_separated_and_tangent(eps_a, eps_b):
    rng = np.random.default_rng(11 + int(10 * eps_a))
    for k in range(40):
        a = (rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-np.pi, np.pi),
             1.5, 1.0, eps_a)
        thb, rxb, ryb = rng.uniform(-np.pi, np.pi), rng.uniform(0.7, 2.0), rng.uniform(0.7, 1.0)
        phi = rng.uniform(-np.pi, np.pi)
        n = np.array([math.cos(phi), math.sin(phi)])
        # tangent: b's point with normal -n placed on a's point with normal n
        pax, pay, _ = se.support_point_world(n[0], n[1], a[0], a[1], a[2], *a[3:])
        sbx, sby, _ = se.support_point_world(-n[0], -n[1], 0.0, 0.0, thb, rxb, ryb, eps_b)
        cb = np.array([pax - sbx, pay - sby])
        b = (cb[0], cb[1], thb, rxb, ryb, eps_b)
        r = call(a, b)
        assert (not r[0]) or r[1] < 1e-10
        # pushed in by 1e-6 along n: the same contact normal and overlap ~1e-6
        bi = (cb[0] - 1e-6 * n[0], cb[1] - 1e-6 * n[1]) + b[2:]
        ri = call(a, bi)
        assert ri[0] and abs(ri[1] - 1e-6) < 1e-9
        assert abs(ri[2] - n[0]) < 1e-6 and abs(ri[3] - n[1]) < 1e-6
        # separated by a gap along n (bounding circles still overlap for small gaps)
        gap = 10 ** rng.uniform(-8, 0)
        bs = (cb[0] + gap * n[0], cb[1] + gap * n[1]) + b[2:]
        rs = call(a, bs)
        assert not rs[0] and rs[1] == 0.0
        assert np.isfinite(rs[2:]).all()
    # far apart: bounding circles
    assert not se.contact(0, 0, 0, 1.5, 1, 0.5, 10, 0, 0, 1.5, 1, 0.5)[0]
    # squarish face to face with a small gap: the bounding circles overlap by ~0.38
    assert 2.001 < 2 * se.bounding_radius(1.0, 1.0, 0.5) - 0.3
    assert not se.contact(0, 0, 0, 1, 1, 0.5, 2.001, 0.3, 0, 1, 1, 0.5)[0]
    assert se.contact(0, 0, 0, 1, 1, 0.5, 1.999, 0.3, 0, 1, 1, 0.5)[0]


def test_coincident_centres_never_nan():
    r = se.contact(0, 0, 0.3, 1.5, 1.0, 0.5, 0, 0, 1.1, 1.2, 0.9, 0.7)
    assert r[0] and np.isfinite(r[1:]).all()
    # the penetration depth of concentric shapes is the smallest sum of support values
    phis = np.linspace(0, np.pi, 20001)
    hs = [se.support_point_world(math.cos(p), math.sin(p), 0, 0, 0.3, 1.5, 1.0, 0.5)[2]
          + se.support_point_world(math.cos(p), math.sin(p), 0, 0, 1.1, 1.2, 0.9, 0.7)[2]
          for p in phis]
    assert abs(r[1] - min(hs)) < 1e-6


# ------------------------------------------------------------------ batch

def make_batch(rng, m, eps_choices=(1.0, 0.7, 0.5), aspect=1.5, disks=False):
    n = 2 * m
    x = np.zeros(n)
    y = np.zeros(n)
    th = rng.uniform(-np.pi, np.pi, n)
    ry = rng.uniform(0.8, 1.0, n)
    rx = ry.copy() if disks else aspect * ry
    eps = np.ones(n) if disks else rng.choice(eps_choices, n)
    pairs = np.stack([np.arange(0, n, 2), np.arange(1, n, 2)], axis=1)
    shift = np.zeros((m, 2))
    for k in range(m):
        i, j = pairs[k]
        ang = rng.uniform(-np.pi, np.pi)
        u = (math.cos(ang), math.sin(ang))
        a = (x[i], y[i], th[i], rx[i], ry[i], eps[i])
        # particle j stored at a wrapped position: the periodic shift restores it
        dist = touching_distance(a, (th[j], rx[j], ry[j], eps[j]), u)
        dist -= rng.uniform(-0.01, 0.02) * ry[i]
        shift[k] = rng.integers(-1, 2, 2) * 10.0
        x[j] = x[i] + dist * u[0] - shift[k, 0]
        y[j] = y[i] + dist * u[1] - shift[k, 1]
    return pairs, x, y, th, rx, ry, eps, shift


def test_batch_equals_scalar():
    rng = np.random.default_rng(5)
    pairs, x, y, th, rx, ry, eps, shift = make_batch(rng, 300)
    ov, nrm, pt, ba, bb = se.contacts_batch(pairs, x, y, th, rx, ry, eps, shift)
    assert np.isfinite(ov).all() and np.isfinite(nrm).all() and np.isfinite(pt).all()
    ncon = 0
    for k, (i, j) in enumerate(pairs):
        r = se.contact_branches(x[i], y[i], th[i], rx[i], ry[i], eps[i],
                                x[j] + shift[k, 0], y[j] + shift[k, 1], th[j], rx[j], ry[j],
                                eps[j])
        ncon += r[0]
        assert ov[k] == r[1]
        assert (nrm[k, 0], nrm[k, 1], pt[k, 0], pt[k, 1]) == r[2:6]
        assert (ba[k, 0], ba[k, 1], bb[k, 0], bb[k, 1]) == r[6:10]
        # the DEM entry point (branch vector l = c_b - c_a) agrees
        l = (x[j] + shift[k, 0] - x[i], y[j] + shift[k, 1] - y[i])
        d = se.contact_superellipse(l[0], l[1], th[i], rx[i], ry[i], eps[i],
                                    th[j], rx[j], ry[j], eps[j])
        if r[0]:
            assert d[0] == r[1] and d[1:3] == r[2:4] and d[3:7] == r[6:10]
        else:
            assert d[0] <= 0.0
    assert 0 < ncon < len(pairs)
    # into-variant with a single eps shared by all particles
    m = len(pairs)
    out = [np.empty(m), np.empty((m, 2)), np.empty((m, 2)), np.empty((m, 2)), np.empty((m, 2))]
    e1 = np.array([0.7])
    nc = se.contacts_batch_into(pairs, x, y, th, rx, ry, e1, shift, *out)
    ref = se.contacts_batch(pairs, x, y, th, rx, ry, np.full(x.size, 0.7), shift)
    assert nc == int((ref[0] > 0).sum())
    for o, q in zip(out, ref):
        assert np.array_equal(o, q)


@pytest.mark.parametrize("label,kw", [("disk", dict(disks=True)),
                                      ("ellipse 1.5", dict(eps_choices=(1.0,))),
                                      ("superellipse 0.5", dict(eps_choices=(0.5,)))])
def test_timing_print(label, kw):
    rng = np.random.default_rng(9)
    base = make_batch(rng, 200, **kw)
    rep = 100
    pairs = np.tile(base[0], (rep, 1))
    shift = np.tile(base[7], (rep, 1))
    args = base[1:7]
    se.contacts_batch(pairs[:10], *args, shift[:10])
    t0 = time.perf_counter()
    ov = se.contacts_batch(pairs, *args, shift)[0]
    dt = time.perf_counter() - t0
    assert (ov > 0).any()
    print(f"\n{label}: {len(pairs) / dt:.3g} contacts/s (batch, {len(pairs)} pairs, "
          f"{(ov > 0).mean():.0%} touching)")
