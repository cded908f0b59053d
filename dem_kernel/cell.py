"""Periodic cell kinematics: polar decomposition, load ramps, binning geometry.

The cell matrix ``h`` (2, 2) has the cell vectors as columns; a particle at fractional
coordinates ``s`` in [0, 1)^2 sits at ``x = h s``. A homogeneous displacement-gradient
increment ``L`` maps ``h -> (I + L) h``; particles with fixed ``s`` follow the affine
field exactly, their own (fluctuating) motion is integrated in Cartesian velocity and
mapped back with ``h^-1``.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy")
def polar2(F):
    """Polar decomposition F = R(theta) U of a 2x2 matrix with det F > 0.

    Returns
    -------
    theta : float
        Rotation angle of R, rad.
    U : ndarray (2, 2)
        Symmetric right stretch.
    """
    theta = math.atan2(F[1, 0] - F[0, 1], F[0, 0] + F[1, 1])
    c = math.cos(theta)
    s = math.sin(theta)
    U = np.empty((2, 2))
    # U = R^T F
    U[0, 0] = c * F[0, 0] + s * F[1, 0]
    U[0, 1] = c * F[0, 1] + s * F[1, 1]
    U[1, 0] = -s * F[0, 0] + c * F[1, 0]
    U[1, 1] = -s * F[0, 1] + c * F[1, 1]
    sym = 0.5 * (U[0, 1] + U[1, 0])
    U[0, 1] = sym
    U[1, 0] = sym
    return theta, U


@njit(cache=True, error_model="numpy")
def polar2_into(F, U):
    """Allocation-free ``polar2``: writes U, returns theta."""
    theta = math.atan2(F[1, 0] - F[0, 1], F[0, 0] + F[1, 1])
    c = math.cos(theta)
    s = math.sin(theta)
    u00 = c * F[0, 0] + s * F[1, 0]
    u01 = c * F[0, 1] + s * F[1, 1]
    u10 = -s * F[0, 0] + c * F[1, 0]
    u11 = -s * F[0, 1] + c * F[1, 1]
    U[0, 0] = u00
    U[1, 1] = u11
    U[0, 1] = 0.5 * (u01 + u10)
    U[1, 0] = U[0, 1]
    return theta


@njit(cache=True, error_model="numpy")
def ramp_F(theta, U, frac, out):
    """Gradual load: F(frac) = R(frac*theta) (I + frac (U - I)), written into ``out``.

    Interpolating rotation and stretch separately keeps a rigid rotation rigid at every
    sub-step (a linear ramp of ``L`` would squeeze the cell by ~theta^2/8 midway).
    """
    c = math.cos(frac * theta)
    s = math.sin(frac * theta)
    a00 = 1.0 + frac * (U[0, 0] - 1.0)
    a01 = frac * U[0, 1]
    a10 = frac * U[1, 0]
    a11 = 1.0 + frac * (U[1, 1] - 1.0)
    out[0, 0] = c * a00 - s * a10
    out[0, 1] = c * a01 - s * a11
    out[1, 0] = s * a00 + c * a10
    out[1, 1] = s * a01 + c * a11


@njit(cache=True, error_model="numpy")
def inv2_into(A, out):
    """Inverse of a 2x2 matrix into ``out``; returns det A."""
    det = A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
    out[0, 0] = A[1, 1] / det
    out[0, 1] = -A[0, 1] / det
    out[1, 0] = -A[1, 0] / det
    out[1, 1] = A[0, 0] / det
    return det


@njit(cache=True, error_model="numpy")
def perpendicular_widths(h):
    """Widths of the cell across each pair of opposite faces, m.

    Returns (w0, w1): w0 is the distance between the faces spanned by the second cell
    vector (the extent along fractional coordinate 0), w1 likewise.
    """
    det = abs(h[0, 0] * h[1, 1] - h[0, 1] * h[1, 0])
    l0 = math.hypot(h[0, 0], h[1, 0])
    l1 = math.hypot(h[0, 1], h[1, 1])
    return det / l1, det / l0


def check_cell(h: np.ndarray, dim: int = 2) -> None:
    """Raise ``ValueError`` if ``h`` (..., dim, dim) is not a valid, positively oriented
    cell (``dim`` 2 or 3)."""
    h = np.asarray(h, dtype=float)
    if h.shape[-2:] != (dim, dim):
        name = "3D cell matrix" if dim == 3 else "cell matrix"
        raise ValueError(f"{name} must have shape (..., {dim}, {dim}), got {h.shape}")
    if not np.all(np.isfinite(h)):
        raise ValueError("cell matrix contains NaN or inf")
    if np.any(np.linalg.det(h) <= 0):
        raise ValueError("cell matrix must have a positive determinant")


@njit(cache=True, inline="always", error_model="numpy")
def min_image(s, i, j, h):
    """Branch vector x_j - x_i of grains i, j at fractional positions ``s`` in the
    periodic cell ``h`` (minimum image; exact for sheared cells within the cut-off)."""
    return image(s[j, 0] - s[i, 0], s[j, 1] - s[i, 1], h[0, 0], h[0, 1], h[1, 0], h[1, 1])


@njit(cache=True, inline="always", error_model="numpy")
def image(ds0, ds1, h00, h01, h10, h11):
    """Minimum image ``h (ds - round(ds))`` of a fractional branch ``ds`` in the cell
    with entries ``h00 .. h11`` (row by row)."""
    ds0 -= math.floor(ds0 + 0.5)
    ds1 -= math.floor(ds1 + 0.5)
    return h00 * ds0 + h01 * ds1, h10 * ds0 + h11 * ds1
