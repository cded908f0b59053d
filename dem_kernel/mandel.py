"""Mandel notation of symmetric tensors in 2D and 3D, shared by ``dem_kernel`` and ``fe2dem``.

Components are ordered (xx, yy, xy) in 2D and (xx, yy, zz, yz, xz, xy) in 3D, with a
factor sqrt(2) on the shear terms::

    [s_xx, s_yy, sqrt2 s_xy] = D_mandel @ [e_xx, e_yy, sqrt2 e_xy]

so that a fourth-order tensor with minor symmetries becomes a 3x3 (6x6) matrix whose
products and norms are those of the tensor (``A : B = a . b``). The dimension is read
from the arrays: (..., d, d) tensors, (..., m) vectors with m = 3 (d = 2) or 6 (d = 3).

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
"""

from __future__ import annotations

import numpy as np

SQRT2 = np.sqrt(2.0)

#: (i, j) of the Mandel components, by dimension
MANDEL_INDEX = {2: ((0, 0), (1, 1), (0, 1)),
                3: ((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))}
#: Mandel size by dimension and dimension by Mandel size
MANDEL_SIZE = {2: 3, 3: 6}
_DIM = {3: 2, 6: 3}


def mandel_weights(dim: int) -> np.ndarray:
    """1 on the normal components, sqrt(2) on the shear ones, (m,)."""
    return np.array([1.0 if i == j else SQRT2 for i, j in MANDEL_INDEX[dim]])


def _dim_of_tensor(shape) -> int:
    if len(shape) < 2 or shape[-1] != shape[-2] or shape[-1] not in MANDEL_SIZE:
        raise ValueError(f"expected (..., d, d) tensors with d = 2 or 3, got shape {shape}")
    return shape[-1]


def stress_to_mandel(s: np.ndarray) -> np.ndarray:
    """Symmetric part of tensors (..., d, d) as Mandel vectors (..., 3) or (..., 6)."""
    s = np.asarray(s)
    d = _dim_of_tensor(s.shape)
    w = mandel_weights(d)
    return np.stack([w[a] * 0.5 * (s[..., i, j] + s[..., j, i])
                     for a, (i, j) in enumerate(MANDEL_INDEX[d])], axis=-1)


def mandel_to_stress(v: np.ndarray) -> np.ndarray:
    """Mandel vectors (..., 3) or (..., 6) back to symmetric tensors (..., d, d)."""
    v = np.asarray(v)
    if v.shape[-1] not in _DIM:
        raise ValueError(f"expected Mandel vectors of size 3 or 6, got shape {v.shape}")
    d = _DIM[v.shape[-1]]
    w = mandel_weights(d)
    out = np.empty(v.shape[:-1] + (d, d))
    for a, (i, j) in enumerate(MANDEL_INDEX[d]):
        out[..., i, j] = out[..., j, i] = v[..., a] / w[a]
    return out


def tensor_to_mandel(D: np.ndarray) -> np.ndarray:
    """Minor-symmetrise fourth-order tensors ``D[..., i, j, k, l]`` (d = 2 or 3) and
    return their Mandel matrices (..., m, m); no major symmetrisation (module docstring)."""
    D = np.asarray(D)
    d = _dim_of_tensor(D.shape)
    Ds = 0.25 * (D + D.swapaxes(-4, -3) + D.swapaxes(-2, -1)
                 + D.swapaxes(-4, -3).swapaxes(-2, -1))
    idx, w = MANDEL_INDEX[d], mandel_weights(d)
    M = np.empty(D.shape[:-4] + (len(idx), len(idx)))
    for a, (i, j) in enumerate(idx):
        for b, (k, l) in enumerate(idx):
            M[..., a, b] = w[a] * w[b] * Ds[..., i, j, k, l]
    return M


def tangent_to_mandel(D: np.ndarray) -> np.ndarray:
    """Minor- and major-symmetrised Mandel matrices (..., m, m) of fourth-order tensors:
    the symmetric part of :func:`tensor_to_mandel`."""
    M = tensor_to_mandel(D)
    return 0.5 * (M + M.swapaxes(-1, -2))


__all__ = ["SQRT2", "MANDEL_INDEX", "MANDEL_SIZE", "mandel_weights", "stress_to_mandel", "mandel_to_stress", "tensor_to_mandel",
           "tangent_to_mandel"]
