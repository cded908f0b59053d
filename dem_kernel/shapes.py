"""Shape integrals of grains: area, polar moment of inertia, bounding radius, samples.

Superellipse of Eq. 23, ``|x/rx|^(2/eps) + |y/ry|^(2/eps) = 1`` (eps = 1: ellipse).
"""
from __future__ import annotations

import math

import numpy as np


def area(rx, ry, eps):
    """Area of a superellipse, m^2: ``4 rx ry Gamma(1 + eps/2)^2 / Gamma(1 + eps)``."""
    g = math.gamma
    return 4.0 * np.asarray(rx, float) * np.asarray(ry, float) * g(1.0 + eps / 2.0) ** 2 / g(1.0 + eps)


def _per_eps(eps, shape, factor):
    """``factor(e)`` for every grain's squareness, one evaluation per distinct value."""
    eps = np.broadcast_to(np.asarray(eps, float), shape)
    uniq, inv = np.unique(eps, return_inverse=True)
    return np.array([factor(e) for e in uniq])[inv.reshape(shape)]


def areas(rx, ry, eps):
    """``area`` for arrays (n,), one pair of Gamma evaluations per distinct eps."""
    rx = np.asarray(rx, float)
    ry = np.asarray(ry, float)
    g = math.gamma
    return 4.0 * rx * ry * _per_eps(eps, rx.shape, lambda e: g(1.0 + e / 2.0) ** 2) \
        / _per_eps(eps, rx.shape, lambda e: g(1.0 + e))


def surface_points(x, y, th, rx, ry, eps, n=4000):
    """Dense boundary samples (n, 2) of one superellipse in the world frame."""
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    c, s = np.cos(t), np.sin(t)
    bx = rx * np.sign(c) * np.abs(c) ** eps
    by = ry * np.sign(s) * np.abs(s) ** eps
    C, S = np.cos(th), np.sin(th)
    return np.stack([x + C * bx - S * by, y + S * bx + C * by], axis=1)


def polar_moment_per_mass(rx, ry, eps):
    """Polar moment of inertia per unit mass about the centre, m^2, of uniform
    superellipses (n,), in closed form.

    With ``p = 2 / eps`` the Dirichlet integrals over a quadrant,
    ``int x^(a-1) y^(b-1) dA = rx^a ry^b Gamma(a/p) Gamma(b/p) / (p^2 Gamma(1 + (a+b)/p))``,
    give the area (a = b = 1) and the second moments (a = 3, b = 1 and its mirror), so

        J / m = (rx^2 + ry^2) Gamma(3 eps/2) Gamma(1 + eps) / (Gamma(eps/2) Gamma(1 + 2 eps))

    ((rx^2 + ry^2) / 4 for ellipses, eps = 1). One Gamma evaluation per distinct eps.
    """
    rx = np.atleast_1d(np.asarray(rx, float))
    ry = np.atleast_1d(np.asarray(ry, float))
    g = math.gamma
    return (rx * rx + ry * ry) * _per_eps(
        eps, rx.shape, lambda e: g(1.5 * e) * g(1.0 + e) / (g(0.5 * e) * g(1.0 + 2.0 * e)))
