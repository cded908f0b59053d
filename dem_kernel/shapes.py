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


def areas(rx, ry, eps):
    """Vectorised ``area`` for arrays (n,)."""
    rx = np.asarray(rx, float)
    ry = np.asarray(ry, float)
    eps = np.broadcast_to(np.asarray(eps, float), rx.shape)
    return np.array([area(a, b, e) for a, b, e in zip(rx, ry, eps)])


def surface_points(x, y, th, rx, ry, eps, n=4000):
    """Dense boundary samples (n, 2) of one superellipse in the world frame."""
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    c, s = np.cos(t), np.sin(t)
    bx = rx * np.sign(c) * np.abs(c) ** eps
    by = ry * np.sign(s) * np.abs(s) ** eps
    C, S = np.cos(th), np.sin(th)
    return np.stack([x + C * bx - S * by, y + S * bx + C * by], axis=1)


def polar_moment_per_mass(rx, ry, eps, n=2048):
    """Polar moment of inertia per unit mass, m^2, of uniform superellipses (n,).

    Fan of triangles from the centre over a dense boundary polygon (exact for ellipses
    up to the polygon error: (rx^2 + ry^2)/4).
    """
    rx = np.atleast_1d(np.asarray(rx, float))
    ry = np.atleast_1d(np.asarray(ry, float))
    eps = np.broadcast_to(np.asarray(eps, float), rx.shape)
    out = np.empty(rx.shape)
    for k in range(rx.size):
        P = surface_points(0.0, 0.0, 0.0, rx[k], ry[k], eps[k], n)
        x, y = P[:, 0], P[:, 1]
        x2, y2 = np.roll(x, -1), np.roll(y, -1)
        cross = x * y2 - x2 * y
        A = 0.5 * cross.sum()
        J = (cross * (x * x + x * x2 + x2 * x2 + y * y + y * y2 + y2 * y2)).sum() / 12.0
        out[k] = J / A
    return out
