"""Ellipse / superellipse contacts used by the DEM, against brute-force geometry.

The brute force is independent of the closed-form support function: the overlap of the
projections of two densely sampled boundary polygons, minimised over 7200 directions.
"""
import numpy as np
import pytest

from dem_kernel.integrate import contact_disk
from dem_kernel.shapes import area, polar_moment_per_mass, surface_points
from dem_kernel.superellipse import contact_superellipse


def _brute_overlap(thi, ai, bi, ei, l, thj, aj, bj, ej, n_dir=7200, n_pts=6000):
    Pi = surface_points(0.0, 0.0, thi, ai, bi, ei, n_pts)
    Pj = surface_points(l[0], l[1], thj, aj, bj, ej, n_pts)
    psi = np.linspace(0, 2 * np.pi, n_dir, endpoint=False)
    N = np.stack([np.cos(psi), np.sin(psi)], 1)
    g = (Pi @ N.T).max(0) - (Pj @ N.T).min(0)
    k = np.argmin(g)
    return g[k], N[k]


CASES = [  # (l = c_j - c_i, thi, ai, bi, ei, thj, aj, bj, ej)
    ((0.0079, 0.001), 0.0, 5e-3, 5e-3 / 1.5, 1.0, 0.3, 4e-3, 4e-3 / 1.5, 1.0),
    ((0.0045, 0.003), 1.0, 5e-3, 3e-3, 1.0, -0.7, 3e-3, 2e-3, 1.0),
    ((0.0, 0.0061), 0.2, 4e-3, 2.5e-3, 1.0, 1.4, 4.5e-3, 3e-3, 1.0),
    ((0.006, -0.0015), 0.4, 4e-3, 3e-3, 0.6, 2.0, 4e-3, 2.5e-3, 0.6),
]


@pytest.mark.parametrize("case", CASES)
def test_overlap_normal_and_levers(case):
    l, thi, ai, bi, ei, thj, aj, bj, ej = case
    l = np.array(l)
    d, nx, ny, rix, riy, rjx, rjy = contact_superellipse(l[0], l[1], thi, ai, bi, ei,
                                                          thj, aj, bj, ej)
    g, nb = _brute_overlap(thi, ai, bi, ei, l, thj, aj, bj, ej)
    assert g > 0
    assert d == pytest.approx(g, rel=2e-3, abs=2e-8)
    assert np.degrees(np.arccos(np.clip(nx * nb[0] + ny * nb[1], -1, 1))) < 0.5
    assert np.allclose([rix - rjx, riy - rjy], l, atol=1e-14)
    # pushing j out by 1.01 x overlap along n separates the grains
    g2, _ = _brute_overlap(thi, ai, bi, ei, l + 1.01 * d * np.array([nx, ny]), thj, aj, bj, ej)
    assert g2 < 0


def test_random_pairs_contact_detection():
    rng = np.random.default_rng(3)
    hits = 0
    for _ in range(40):
        thi, thj = rng.uniform(0, np.pi, 2)
        l = rng.uniform(-0.011, 0.011, 2)
        d = contact_superellipse(l[0], l[1], thi, 5e-3, 3.3e-3, 1.0, thj, 4e-3, 2.7e-3, 1.0)[0]
        g, _ = _brute_overlap(thi, 5e-3, 3.3e-3, 1.0, l, thj, 4e-3, 2.7e-3, 1.0,
                              n_dir=1440, n_pts=2000)
        if abs(g) > 2e-6:
            assert (d > 0) == (g > 0)
            if g > 0:
                hits += 1
                assert d == pytest.approx(g, rel=5e-3, abs=1e-7)
    assert hits > 3


def test_disk_limit_equals_disk_contact():
    a = contact_superellipse(0.008, 0.003, 0.3, 5e-3, 5e-3, 1.0, -1.0, 4e-3, 4e-3, 1.0)
    b = contact_disk(0.008, 0.003, 5e-3, 4e-3)
    assert np.allclose(a, b, rtol=1e-7, atol=1e-12)


def test_shape_integrals():
    assert area(3.0, 2.0, 1.0) == pytest.approx(np.pi * 6.0)
    assert polar_moment_per_mass(3.0, 2.0, 1.0)[0] == pytest.approx((9 + 4) / 4, rel=1e-14)
    assert polar_moment_per_mass(2.0, 2.0, 1.0)[0] == pytest.approx(2.0, rel=1e-14)   # disk
    P = surface_points(0, 0, 0, 1.0, 1.0, 0.3, 20000)
    x2, y2 = np.roll(P[:, 0], -1), np.roll(P[:, 1], -1)
    assert area(1.0, 1.0, 0.3) == pytest.approx(0.5 * np.sum(P[:, 0] * y2 - x2 * P[:, 1]), rel=1e-4)


def _fan_moment(rx, ry, eps, n=40000):
    """Polar moment per unit mass of a dense boundary polygon (fan of triangles)."""
    P = surface_points(0.0, 0.0, 0.0, rx, ry, eps, n)
    x, y = P[:, 0], P[:, 1]
    x2, y2 = np.roll(x, -1), np.roll(y, -1)
    cross = x * y2 - x2 * y
    J = (cross * (x * x + x * x2 + x2 * x2 + y * y + y * y2 + y2 * y2)).sum() / 12.0
    return J / (0.5 * cross.sum())


def test_polar_moment_closed_form_against_the_boundary_polygon():
    """The Gamma-function closed form of J/m against a 40 000-gon for superellipses
    from nearly rectangular to pointed, and its rectangle limit (a^2 + b^2)/3."""
    rx = np.array([3.0, 1.0, 2.0, 0.5, 1.0])
    ry = np.array([2.0, 1.0, 0.7, 0.5, 3.0])
    eps = np.array([0.3, 0.7, 1.0, 1.4, 1.9])
    closed = polar_moment_per_mass(rx, ry, eps)
    for k in range(rx.size):
        assert closed[k] == pytest.approx(_fan_moment(rx[k], ry[k], eps[k]), rel=1e-6)
    assert polar_moment_per_mass(3.0, 2.0, 1e-3)[0] == pytest.approx(13.0 / 3.0, rel=2e-3)
