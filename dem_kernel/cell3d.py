"""Periodic 3D cell kinematics: polar decomposition, rotations, load ramps, widths.

The cell matrix ``h`` (3, 3) has the cell vectors as columns; a sphere at fractional
coordinates ``s`` in [0, 1)^3 sits at ``x = h s``. A displacement-gradient increment
``L`` maps ``h -> (I + L) h``; the 3D counterpart of :mod:`dem_kernel.cell`.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .cell import check_cell


@njit(cache=True, error_model="numpy")
def inv3_into(A, out):
    """Inverse of a 3x3 matrix into ``out``; returns det A."""
    c00 = A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1]
    c01 = A[1, 2] * A[2, 0] - A[1, 0] * A[2, 2]
    c02 = A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0]
    det = A[0, 0] * c00 + A[0, 1] * c01 + A[0, 2] * c02
    out[0, 0] = c00 / det
    out[1, 0] = c01 / det
    out[2, 0] = c02 / det
    out[0, 1] = (A[0, 2] * A[2, 1] - A[0, 1] * A[2, 2]) / det
    out[1, 1] = (A[0, 0] * A[2, 2] - A[0, 2] * A[2, 0]) / det
    out[2, 1] = (A[0, 1] * A[2, 0] - A[0, 0] * A[2, 1]) / det
    out[0, 2] = (A[0, 1] * A[1, 2] - A[0, 2] * A[1, 1]) / det
    out[1, 2] = (A[0, 2] * A[1, 0] - A[0, 0] * A[1, 2]) / det
    out[2, 2] = (A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]) / det
    return det


@njit(cache=True, error_model="numpy")
def det3(A):
    return (A[0, 0] * (A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1])
            - A[0, 1] * (A[1, 0] * A[2, 2] - A[1, 2] * A[2, 0])
            + A[0, 2] * (A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0]))


@njit(cache=True, error_model="numpy")
def matmul3_into(A, B, out):
    """out = A B (3x3; ``out`` must not alias A or B)."""
    for r in range(3):
        for c in range(3):
            out[r, c] = A[r, 0] * B[0, c] + A[r, 1] * B[1, c] + A[r, 2] * B[2, c]


@njit(cache=True, error_model="numpy")
def polar3_into(F, R, U, tmp):
    """Polar decomposition F = R U of a 3x3 matrix with det F > 0 (Higham's Newton
    iteration R <- (R + R^-T) / 2, quadratic convergence; a load step's F is near a
    rotation, a few iterations). Writes R and the symmetric U = R^T F; ``tmp`` (2, 3, 3)
    scratch."""
    R[:, :] = F
    Ri = tmp[0]
    for it in range(60):
        inv3_into(R, Ri)
        err = 0.0
        for a in range(3):
            for b in range(3):
                new = 0.5 * (R[a, b] + Ri[b, a])
                err = max(err, abs(new - R[a, b]))
                tmp[1, a, b] = new
        R[:, :] = tmp[1]
        if err < 1e-15:
            break
    for a in range(3):
        for b in range(3):
            U[a, b] = R[0, a] * F[0, b] + R[1, a] * F[1, b] + R[2, a] * F[2, b]
    for a in range(3):
        for b in range(a + 1, 3):
            m = 0.5 * (U[a, b] + U[b, a])
            U[a, b] = m
            U[b, a] = m


@njit(cache=True, error_model="numpy")
def rotation_matrix(w0, w1, w2, out):
    """Rotation matrix of the rotation vector w (Rodrigues) into ``out``."""
    th = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    if th < 1e-8:                       # series: sin(th)/th, (1-cos th)/th^2
        s = 1.0 - th * th / 6.0
        c = 0.5 - th * th / 24.0
    else:
        s = math.sin(th) / th
        c = (1.0 - math.cos(th)) / (th * th)
    out[0, 0] = 1.0 - c * (w1 * w1 + w2 * w2)
    out[1, 1] = 1.0 - c * (w0 * w0 + w2 * w2)
    out[2, 2] = 1.0 - c * (w0 * w0 + w1 * w1)
    out[0, 1] = -s * w2 + c * w0 * w1
    out[1, 0] = s * w2 + c * w0 * w1
    out[0, 2] = s * w1 + c * w0 * w2
    out[2, 0] = -s * w1 + c * w0 * w2
    out[1, 2] = -s * w0 + c * w1 * w2
    out[2, 1] = s * w0 + c * w1 * w2


def rotation_vector(R: np.ndarray) -> np.ndarray:
    """Rotation vectors (..., 3) of rotation matrices (..., 3, 3) (angles in [0, pi])."""
    R = np.asarray(R, dtype=float)
    tr = np.clip(0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0), -1.0, 1.0)
    th = np.arccos(tr)
    ax = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0],
                   R[..., 1, 0] - R[..., 0, 1]], -1)
    sn = np.sin(th)
    with np.errstate(invalid="ignore", divide="ignore"):
        fac = np.where(th < 1e-8, 0.5 + th ** 2 / 12.0, 0.5 * th / np.where(sn == 0, 1, sn))
    w = fac[..., None] * ax
    near_pi = th > np.pi - 1e-6            # axis from the symmetric part R + I
    if np.any(near_pi):
        B = 0.5 * (R[near_pi] + np.eye(3))
        k = np.argmax(np.diagonal(B, axis1=-2, axis2=-1), -1)
        col = np.take_along_axis(B, k[:, None, None].repeat(3, 1), 2)[..., 0]
        axis = col / np.linalg.norm(col, axis=-1, keepdims=True)
        w[near_pi] = axis * th[near_pi][:, None]
    return w


def polar3(F: np.ndarray):
    """Polar decomposition F = R U of matrices (..., 3, 3) with det F > 0 (SVD);
    returns (R, U)."""
    W, S, Vt = np.linalg.svd(F)
    R = W @ Vt
    U = np.swapaxes(Vt, -1, -2) @ (S[..., None] * Vt)
    return R, 0.5 * (U + np.swapaxes(U, -1, -2))


@njit(cache=True, error_model="numpy")
def ramp_F3(w, U, frac, Rk, out):
    """Gradual load F(frac) = R(frac w) (I + frac (U - I)) into ``out`` (``Rk`` (3, 3)
    scratch): rotation and stretch interpolated separately, so a rigid rotation stays
    rigid at every sub-step (as :func:`dem_kernel.cell.ramp_F`)."""
    rotation_matrix(frac * w[0], frac * w[1], frac * w[2], Rk)
    for r in range(3):
        for c in range(3):
            acc = 0.0
            for m in range(3):
                a = frac * U[m, c]
                if m == c:
                    a += 1.0 - frac
                acc += Rk[r, m] * a
            out[r, c] = acc


@njit(cache=True, error_model="numpy")
def perpendicular_widths3(h):
    """Widths of the cell across each pair of opposite faces, m: w_a = V / |h_b x h_c|."""
    V = abs(det3(h))
    out = np.empty(3)
    for a in range(3):
        b = (a + 1) % 3
        c = (a + 2) % 3
        x = h[1, b] * h[2, c] - h[2, b] * h[1, c]
        y = h[2, b] * h[0, c] - h[0, b] * h[2, c]
        z = h[0, b] * h[1, c] - h[1, b] * h[0, c]
        out[a] = V / math.sqrt(x * x + y * y + z * z)
    return out


def check_cell3(h: np.ndarray) -> None:
    """Raise ``ValueError`` if ``h`` (..., 3, 3) is not a valid, positively oriented cell."""
    check_cell(h, 3)


@njit(cache=True, inline="always")
def cell_scalars(h):
    """The nine entries of a 3x3 matrix, row by row, as a tuple."""
    return (h[0, 0], h[0, 1], h[0, 2], h[1, 0], h[1, 1], h[1, 2], h[2, 0], h[2, 1], h[2, 2])


@njit(cache=True, inline="always", error_model="numpy")
def branch3(s, i, j, hm):
    """Branch vector x_j - x_i (minimum image) with the cell as :func:`cell_scalars`."""
    return image3(s[j, 0] - s[i, 0], s[j, 1] - s[i, 1], s[j, 2] - s[i, 2], hm)


@njit(cache=True, inline="always", error_model="numpy")
def image3(d0, d1, d2, hm):
    """Minimum image ``h (d - round(d))`` of a fractional branch ``d`` (the cell as
    :func:`cell_scalars`)."""
    d0 -= math.floor(d0 + 0.5)
    d1 -= math.floor(d1 + 0.5)
    d2 -= math.floor(d2 + 0.5)
    return (hm[0] * d0 + hm[1] * d1 + hm[2] * d2, hm[3] * d0 + hm[4] * d1 + hm[5] * d2,
            hm[6] * d0 + hm[7] * d1 + hm[8] * d2)


@njit(cache=True, inline="always", error_model="numpy")
def min_image3(s, i, j, h):
    """Branch vector x_j - x_i of spheres i, j (minimum image in the periodic cell h)."""
    return branch3(s, i, j, cell_scalars(h))
