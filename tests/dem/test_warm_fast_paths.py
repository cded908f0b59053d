"""Fast paths of the ellipse / superellipse contacts in the DEM force loop.

* the eps = 1 support (one square root, one division per pair) against the general-eps
  formulas and, through the contact, against the brute force on random orientations and
  aspect ratios;
* the unit-vector warm start (Newton from a cached normal, last step to first order)
  against the cold common-normal search;
* separating axes: polished towards the deepest one, and Newton from a failing axis;
* the vectorised pass over ellipse pairs against the scalar warm contact;
* the force loop with the cache carried between steps and over pair-list rebuilds
  against the same loop with a cold search for every pair.
"""
import math

import numpy as np
import pytest

from dem_kernel import DEMParams, Packing, RVEBatch, packing_path
from dem_kernel.integrate import (DISK_ROWS, KIND_SUPERELLIPSE, RVEView, WarmScratch,
                                  compute_forces, rebuild_warm)
from dem_kernel.superellipse import (_support_ellipse, _support_general, contact_superellipse)
from dem_kernel.warm_contact import (EP_ROWS, SEP_SHIFT, _ellipse_pair, contact_warm_cs,
                                     ellipse_pass, ellipse_pass_newton, eval_normal,
                                     rotate)

from test_ellipse_contact_brute import _brute_overlap


def _random_pair(rng, eps):
    """Random orientations, sizes, aspect ratios 1..3 and centre offset of a pair."""
    ai, aj = rng.uniform(2.5e-3, 5e-3, 2)
    asp_i, asp_j = rng.uniform(1.0, 3.0, 2)
    thi, thj = rng.uniform(0, 2 * np.pi, 2)
    l = rng.uniform(-0.009, 0.009, 2)
    return l, thi, ai, ai / asp_i, eps, thj, aj, aj / asp_j, eps


def _cs(l, thi, ai, bi, ei, thj, aj, bj, ej):
    """Arguments of ``contact_warm_cs`` (orientations as cos/sin), without the cache."""
    return (l[0], l[1], math.cos(thi), math.sin(thi), ai, bi, ei,
            math.cos(thj), math.sin(thj), aj, bj, ej)


def _normal_error(a, b):
    return abs(a[1] * b[2] - a[2] * b[1]) + max(0.0, -(a[1] * b[1] + a[2] * b[2]))


def test_ellipse_support_equals_general_formulas():
    rng = np.random.default_rng(5)
    for _ in range(500):
        rx, ry = rng.uniform(1e-3, 6e-3, 2)
        ph = rng.uniform(0, 2 * np.pi)
        nx, ny = math.cos(ph), math.sin(ph)
        fast = _support_ellipse(nx, ny, rx, ry)
        gen = _support_general(nx, ny, rx, ry, 1.0)
        assert np.allclose(fast, gen, rtol=1e-12, atol=1e-18)
        nb = rng.uniform(0, 2 * np.pi)
        pair = _ellipse_pair(nx, ny, rx, ry, math.cos(nb), math.sin(nb), ry, rx)
        other = _support_ellipse(math.cos(nb), math.sin(nb), ry, rx)
        assert np.allclose(pair[:4], fast, rtol=1e-13, atol=0)
        assert np.allclose(pair[5:9], other, rtol=1e-13, atol=0)
        assert pair[4] * fast[0] == pytest.approx(1.0, rel=1e-14)          # 1 / h
        assert pair[9] * other[0] == pytest.approx(1.0, rel=1e-14)


def test_general_support_matches_implicit_surface():
    """The two-power support point lies on the surface, with outward normal n."""
    rng = np.random.default_rng(6)
    for eps in (0.4, 0.7, 1.3):
        p = 2.0 / eps
        for _ in range(200):
            rx, ry = rng.uniform(1e-3, 6e-3, 2)
            ph = rng.uniform(0, 2 * np.pi)
            nx, ny = math.cos(ph), math.sin(ph)
            h, sx, sy, rho = _support_general(nx, ny, rx, ry, eps)
            assert abs(sx / rx) ** p + abs(sy / ry) ** p == pytest.approx(1.0, abs=1e-12)
            assert nx * sx + ny * sy == pytest.approx(h, rel=1e-12)
            gx = math.copysign(abs(sx / rx) ** (p - 1) / rx, sx)     # implicit gradient
            gy = math.copysign(abs(sy / ry) ** (p - 1) / ry, sy)
            assert abs(gx * ny - gy * nx) < 1e-9 * math.hypot(gx, gy)
            assert rho > 0


def test_ellipse_warm_path_against_brute_force():
    rng = np.random.default_rng(7)
    hits = 0
    while hits < 12:
        l, thi, ai, bi, ei, thj, aj, bj, ej = _random_pair(rng, 1.0)
        cold = contact_superellipse(l[0], l[1], thi, ai, bi, ei, thj, aj, bj, ej)
        if not cold[0] > 0:
            continue
        ph = math.atan2(cold[2], cold[1]) + 1e-4
        warm = contact_warm_cs(*_cs(l, thi, ai, bi, ei, thj, aj, bj, ej),
                               math.cos(ph), math.sin(ph))
        g, nb = _brute_overlap(thi, ai, bi, ei, l, thj, aj, bj, ej, n_dir=3600, n_pts=4000)
        assert warm[0] == pytest.approx(g, rel=5e-3, abs=1e-7)
        assert math.degrees(math.acos(min(1.0, warm[1] * nb[0] + warm[2] * nb[1]))) < 0.5
        hits += 1


@pytest.mark.parametrize("eps", [1.0, 0.7, 0.4])
@pytest.mark.parametrize("start", [1e-9, 1e-7, 1e-5, 1e-2])
def test_unit_vector_warm_start_equals_cold_search(eps, start):
    rng = np.random.default_rng(int(1e3 * eps) + int(-math.log10(start)))
    n = 0
    while n < 60:
        pair = _random_pair(rng, eps)
        l, thi, ai, bi, ei, thj, aj, bj, ej = pair
        cold = contact_superellipse(l[0], l[1], thi, ai, bi, ei, thj, aj, bj, ej)
        if not cold[0] > 0:
            continue
        n += 1
        ph = math.atan2(cold[2], cold[1]) + start * rng.choice([-1.0, 1.0])
        warm = contact_warm_cs(*_cs(*pair), math.cos(ph), math.sin(ph))
        assert _normal_error(warm, cold) < 1e-10
        assert warm[0] == pytest.approx(cold[0], rel=1e-9)
        size = ai + bi + aj + bj
        assert np.allclose(warm[3:7], cold[3:7], rtol=0, atol=1e-9 * size)
        assert warm[7:] == pytest.approx(warm[1:3], abs=0)        # caches its normal
        assert math.hypot(*warm[7:]) == pytest.approx(1.0, abs=1e-14)


def test_rotate_small_and_large_angles():
    for x in (1e-12, 1e-6, 3e-4, 9.99e-4, 1e-3, 0.1, 0.2):
        nx, ny = rotate(0.6, 0.8, x)
        assert nx == pytest.approx(0.6 * math.cos(x) - 0.8 * math.sin(x), abs=2e-16)
        assert ny == pytest.approx(0.8 * math.cos(x) + 0.6 * math.sin(x), abs=2e-16)


@pytest.mark.parametrize("eps", [1.0, 0.7])
def test_separating_axis_polished_then_contact_by_newton(eps):
    """A pair approaching along its centre line: apart, the cached axis (the deepest one
    when the full search found it) proves it; the step it touches, Newton from that axis
    gives the cold search's contact, and so on while it stays in contact."""
    thi, ai, bi, thj, aj, bj = 0.3, 5e-3, 3e-3, 1.9, 4e-3, 2.2e-3
    u = np.array([math.cos(0.7), math.sin(0.7)])
    cache = (math.nan, 0.0)
    touched = False
    first = True
    for dist in np.linspace(0.0095, 0.0070, 200):
        l = dist * u
        args = _cs(l, thi, ai, bi, eps, thj, aj, bj, eps)
        cold = contact_superellipse(l[0], l[1], thi, ai, bi, eps, thj, aj, bj, eps)
        warm = contact_warm_cs(*args, *cache)
        assert (warm[0] > 0) == (cold[0] > 0)
        if cold[0] > 0:
            assert _normal_error(warm, cold) < 1e-10
            assert warm[0] == pytest.approx(cold[0], rel=1e-9, abs=1e-15)
            touched = True
        else:
            assert warm[7] > 2.0                                    # a separating axis
            ax = (warm[7] - SEP_SHIFT, warm[8])
            d, g, gp = eval_normal(*ax, *args)[:3]
            assert d < 0
            if first:                           # found by the full search, polished
                assert abs(g / gp) < 1e-6
        first = False
        cache = warm[7:]
    assert touched


@pytest.mark.parametrize("eps", [1.0, 0.7])
def test_force_loop_warm_equals_cold(eps):
    """20 small random moves of the shipped 400-ellipse packing (eps = 0.7: the same
    grains made squarer): forces with the cache carried from step to step (and over a
    pair-list rebuild) equal forces from a cold search of every pair."""
    p = Packing.load(packing_path("ellipses_random_400_20kPa.h5"))
    p.eps = np.full(p.n, eps)
    b = RVEBatch.from_packing(p, 1, DEMParams(mu=0.5))
    t = b.trial
    n, npair = p.n, int(t.npair[0])
    s, th, h = t.s.copy(), t.th.copy(), t.h[0].copy()
    cap = t.pi.shape[0]
    pi, pj = t.pi.copy(), t.pj.copy()
    reach = b.reach_ref.copy()
    psi = np.full((cap, 2), np.nan)
    ft = np.zeros(cap)
    rng = np.random.default_rng(9)
    v, om = np.zeros((n, 2)), np.zeros(n)
    dU = np.zeros((2, 2))

    def forces(psi_):
        f, tq, cs = np.zeros((n, 2)), np.zeros(n), np.full((n, 4), np.nan)
        g = RVEView(s, v, th, om, b.rx, b.ry, b.ep, reach, None, None, pi, pj, ft.copy())
        ws = (f, tq, None, reach, None, None, None, None, None, None, psi_,
              np.zeros((DISK_ROWS, 8)))
        sc = WarmScratch(cs, None, None, None, np.zeros((EP_ROWS, cap)))
        out = compute_forces(KIND_SUPERELLIPSE, g, ws, sc, npair, h, dU, 1.0,
                             (1e6, 1e6, 0.5, 1e-5))
        return f, tq, out

    forces(psi)
    warm_sum = 0
    for step in range(20):
        s[:] = (s + rng.normal(0, 2e-6, s.shape)) % 1.0
        th += rng.normal(0, 2e-4, n)
        if step == 10:                      # a rebuild in the middle carries the cache
            tmp_i, tmp_j = np.zeros(cap, np.int32), np.zeros(cap, np.int32)
            keep = (np.zeros(cap, np.int32), np.zeros(cap, np.int32), np.zeros((cap, 2)))
            npair = rebuild_warm(s, reach, h, b.skin[0], pi, pj, ft, npair,
                                 (tmp_i, tmp_j, np.zeros(cap)), np.zeros(64 * 64, np.int32),
                                 np.zeros(n, np.int32), psi, keep)
            assert npair > 0 and np.isfinite(psi[:npair, 0]).mean() > 0.8
        warm_sum += np.isfinite(psi[:npair, 0]).sum()
        fw, tw, ow = forces(psi)
        fc, tc, oc = forces(np.full((cap, 2), np.nan))
        assert ow[1] == oc[1]                                         # touching contacts
        scale = np.abs(fc).max()
        assert np.allclose(fw, fc, rtol=0, atol=1e-9 * scale)
        assert np.allclose(tw, tc, rtol=0, atol=1e-9 * scale * 5e-3)
    assert warm_sum > 0.8 * 20 * npair


def _pass_rows(rng, turns, n=200):
    """Inputs of the SIMD ellipse passes for ``n`` random ellipse pairs, each cached
    with its cold-search normal turned by one of ``turns`` (a separated pair: a random
    separating axis), and ``contact_warm_cs``'s results from the same caches. Returns
    (w, those results, the turn of each pair)."""
    rows, ref, turn = [], [], []
    while len(rows) < n:
        l, thi, ai, bi, ei, thj, aj, bj, ej = pair = _random_pair(rng, 1.0)
        cold = contact_superellipse(l[0], l[1], thi, ai, bi, ei, thj, aj, bj, ej)
        ph = (math.atan2(cold[2], cold[1]) if cold[0] > 0 else rng.uniform(0, 2 * np.pi))
        turn.append(rng.choice(turns) if cold[0] > 0 else 0.0)
        ph += turn[-1]
        cache = (math.cos(ph) + (SEP_SHIFT if cold[0] <= 0 else 0.0), math.sin(ph))
        args = _cs(*pair)
        rows.append([l[0], l[1], *cache, *args[2:4], ai, bi, *args[7:9], aj, bj])
        ref.append(contact_warm_cs(*args, *cache))
    w = np.zeros((EP_ROWS, n))
    w[:12] = np.array(rows).T[[0, 1, 2, 3, 4, 5, 8, 9, 6, 7, 10, 11]]
    return w, ref, np.array(turn)


def test_ellipse_pass_equals_scalar_warm_contact():
    """The vectorised pass gives ``contact_warm_cs``'s results wherever it is final."""
    w, ref, turn = _pass_rows(np.random.default_rng(13), [1e-9, 1e-6, 0.0])
    ellipse_pass(w, w.shape[1])
    done = w[19] == 1.0
    assert 0.3 < done.mean() < 1.0
    for k in np.flatnonzero(done):
        r = ref[k]
        assert (w[12, k] > 0) == (r[0] > 0)
        assert np.allclose(w[17:19, k], r[7:], rtol=0, atol=1e-15)
        if r[0] > 0:
            assert np.allclose(w[12:17, k], r[:5], rtol=1e-12, atol=1e-18)
    # normals cached 1e-6 rad off (a mid-relaxation step, between LIN_TOL and
    # LIN_TOL_ELLIPSE): the pass applies the second-order finish, bit for bit
    mid = np.flatnonzero(turn == 1e-6)
    assert len(mid) > 10 and done[mid].mean() > 0.9
    for k in mid[done[mid]]:
        assert ref[k][0] > 0 and np.array_equal(w[12:17, k], ref[k][:5])
        assert np.array_equal(w[17:19, k], ref[k][7:])


def test_second_ellipse_pass_equals_scalar_warm_contact():
    """Normals cached 1e-4 rad off (grains on the move): the first pass leaves them,
    the two-evaluation pass settles them with ``contact_warm_cs``'s results bit for
    bit; what it leaves (separated, larger steps) keeps done = 0."""
    w, ref, turn = _pass_rows(np.random.default_rng(17), [1e-4, -3e-4, 0.05])
    ellipse_pass(w, w.shape[1])
    turn = np.abs(turn)
    moved = np.flatnonzero((turn > 0) & (turn < 1e-3))
    assert len(moved) > 20 and not np.any(w[19, moved] == 1.0)
    first = w.copy()
    ellipse_pass_newton(w, w.shape[1])
    assert np.array_equal(w[:, first[19] == 1.0], first[:, first[19] == 1.0])   # kept
    assert w[19, moved].mean() > 0.9
    assert not np.any(w[19, turn == 0.05] == 1.0)                  # a large step: scalar
    for k in moved[w[19, moved] == 1.0]:
        assert np.array_equal(w[12:17, k], ref[k][:5]) and np.array_equal(w[17:19, k], ref[k][7:])


@pytest.mark.parametrize("eps", [1.0, 0.7])
def test_homogenisation_from_the_relaxation_normals_equals_the_full_search(eps):
    """An update homogenises its trial from the normals its relaxation left
    (``contact_sums`` with seeds): stress, tangent, conductivity and fabric equal those
    of the full common-normal search of every pair of the same state, to round-off."""
    p = Packing.load(packing_path("ellipses_random_400_20kPa.h5"))
    p.eps = np.full(p.n, eps)
    b = RVEBatch.from_packing(p, 3, DEMParams(mu=0.5, ftol=1e-3))
    rng = np.random.default_rng(4)
    g = rng.normal(scale=2e-4, size=(3, 2, 2))
    r = b.apply(0.5 * (g + g.swapaxes(1, 2)), np.array([0.0, 5.0, -5.0]))
    assert np.all(r.steps > 10)
    rves = np.arange(3)
    seeds = b._relax_seeds()
    assert seeds.shape[0] == b.coff[-1]
    cached = [np.isfinite(seeds[b.coff[k]:b.coff[k] + b.trial.npair[k], 0]).mean()
              for k in rves]
    assert min(cached) > 0.9                    # the relaxation left its normals there
    resp = {k: np.zeros_like(v) for k, v in b._resp_t.items()}
    out = {k: np.zeros_like(v) for k, v in b._out_t.items()}
    b._homogenise(rves, b.trial, resp, out, seeded=False)
    scale = np.abs(resp["stress"]).max()
    assert np.allclose(r.stress, resp["stress"], rtol=0, atol=1e-9 * scale)
    assert np.allclose(r.tangent, resp["tangent"], rtol=1e-9, atol=0)
    assert np.allclose(r.conductivity, resp["conductivity"], rtol=1e-9, atol=0)
    assert np.array_equal(b._out_t["coordination"], out["coordination"])
    assert np.allclose(b._out_t["fabric"], out["fabric"], rtol=0, atol=1e-12)
