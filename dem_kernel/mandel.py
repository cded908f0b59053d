"""Mandel notation of 2D symmetric tensors, shared by ``dem_kernel`` and ``fe2dem``.

Components are ordered (xx, yy, xy) with a factor sqrt(2) on the shear terms::

    [s_xx, s_yy, sqrt2 s_xy] = D_mandel @ [e_xx, e_yy, sqrt2 e_xy]

so that a fourth-order tensor with minor symmetries becomes a 3x3 matrix whose products
and norms are those of the tensor (``A : B = a . b``).

Symmetrisation
--------------
:func:`tensor_to_mandel` minor-symmetrises, ``D_(ij)(kl)``, and nothing else: the
result is exactly the linear map ``sym(eps) -> sym(sigma)`` of the tensor, whether or
not it is major-symmetric. This is what the macro Newton solver assembles (the DEM's
Eq. 18 stiffness is not exactly major-symmetric: its non-symmetric part is that of the
stress term, and dropping it would change the Jacobian). :func:`tangent_to_mandel`
also takes the major-symmetric part (``(M + M^T)/2``), for uses that need a symmetric
matrix (the stress servo of the packing generators, a symmetric energy norm). The two
agree for a major-symmetric tensor (tests/dem/test_mandel.py).

3D
--
Tensors of shape (..., 3, 3) / (..., 3, 3, 3, 3) map to 6-vectors / 6x6 matrices in
the order (xx, yy, zz, yz, xz, xy), sqrt(2) on the shear terms; every function below
dispatches on the last axis (2D results are unchanged).
"""

from __future__ import annotations

import numpy as np

SQRT2 = np.sqrt(2.0)

#: (i, j) of the Mandel components
_IDX = ((0, 0), (1, 1), (0, 1))
_W = np.array([1.0, 1.0, SQRT2])
_IDX3 = ((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))
_W3 = np.array([1.0, 1.0, 1.0, SQRT2, SQRT2, SQRT2])


def _stress_to_mandel3(s):
    return np.stack([_W3[a] * 0.5 * (s[..., i, j] + s[..., j, i])
                     for a, (i, j) in enumerate(_IDX3)], axis=-1)


def _mandel_to_stress3(v):
    out = np.empty(v.shape[:-1] + (3, 3))
    for a, (i, j) in enumerate(_IDX3):
        out[..., i, j] = out[..., j, i] = v[..., a] / _W3[a]
    return out


def _tensor_to_mandel3(D):
    Ds = 0.25 * (D + D.swapaxes(-4, -3) + D.swapaxes(-2, -1)
                 + D.swapaxes(-4, -3).swapaxes(-2, -1))
    M = np.empty(D.shape[:-4] + (6, 6))
    for a, (i, j) in enumerate(_IDX3):
        for b, (k, l) in enumerate(_IDX3):
            M[..., a, b] = _W3[a] * _W3[b] * Ds[..., i, j, k, l]
    return M


def stress_to_mandel(s: np.ndarray) -> np.ndarray:
    """Symmetric part of 2D tensors (..., 2, 2) as Mandel vectors (..., 3)."""
    s = np.asarray(s)
    if s.shape[-1] == 3:
        return _stress_to_mandel3(s)
    return np.stack([s[..., 0, 0], s[..., 1, 1],
                     SQRT2 * 0.5 * (s[..., 0, 1] + s[..., 1, 0])], axis=-1)


def mandel_to_stress(v: np.ndarray) -> np.ndarray:
    """Mandel vectors (..., 3) back to symmetric tensors (..., 2, 2)."""
    v = np.asarray(v)
    if v.shape[-1] == 6:
        return _mandel_to_stress3(v)
    out = np.empty(v.shape[:-1] + (2, 2))
    out[..., 0, 0] = v[..., 0]
    out[..., 1, 1] = v[..., 1]
    out[..., 0, 1] = out[..., 1, 0] = v[..., 2] / SQRT2
    return out


def tensor_to_mandel(D: np.ndarray) -> np.ndarray:
    """Minor-symmetrise fourth-order tensors ``D[..., i, j, k, l]`` (2D) and return their
    Mandel matrices (..., 3, 3); no major symmetrisation (module docstring)."""
    D = np.asarray(D)
    if D.shape[-1] == 3:
        return _tensor_to_mandel3(D)
    Ds = 0.25 * (D + D.swapaxes(-4, -3) + D.swapaxes(-2, -1)
                 + D.swapaxes(-4, -3).swapaxes(-2, -1))
    M = np.empty(D.shape[:-4] + (3, 3))
    for a, (i, j) in enumerate(_IDX):
        for b, (k, l) in enumerate(_IDX):
            M[..., a, b] = _W[a] * _W[b] * Ds[..., i, j, k, l]
    return M


def tangent_to_mandel(D: np.ndarray) -> np.ndarray:
    """Minor- and major-symmetrised Mandel matrices (..., 3, 3) of fourth-order tensors:
    the symmetric part of :func:`tensor_to_mandel`."""
    M = tensor_to_mandel(D)
    return 0.5 * (M + M.swapaxes(-1, -2))


__all__ = ["SQRT2", "stress_to_mandel", "mandel_to_stress", "tensor_to_mandel",
           "tangent_to_mandel"]
