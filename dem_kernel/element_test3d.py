"""Element tests of a 3D sphere RVE: isotropic elastic constants from small strains.

Uniaxial strain ``eps`` along x, y and z (three RVEs) relaxed to equilibrium give the
constrained modulus ``M = d sigma_aa / d eps_aa = K + 4/3 G`` and
``lambda = d sigma_bb / d eps_aa = K - 2/3 G`` (b != a, mean over the six); then
``K = (M + 2 lambda) / 3``, ``G = (M - lambda) / 2``, ``nu = lambda / (M + lambda)``,
``E = G (3 lambda + 2 G) / (lambda + G)``. Three RVEs in simple shear (xy, yz, xz) give
``G_shear = d sigma_ab / d gamma`` as a check of isotropy.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .batch3d import RVEBatch3D
from .packing import Packing
from .params import DEMParams


@dataclass
class ElementTest3D:
    """Result of :func:`element_test3d` (Pa; the test strain is compressive).

    M, lam : constrained modulus and Lame's first parameter (means over axes)
    K, G, nu, E : bulk and shear moduli, Poisson ratio, Young's modulus
    G_shear : mean d sigma_ab / d gamma of the three simple shears
    M_axes : (3,) d sigma_aa / d eps_aa per axis (anisotropy)
    steps : (6,) DEM steps; converged : all reached ftol
    """

    M: float
    lam: float
    K: float
    G: float
    nu: float
    E: float
    G_shear: float
    M_axes: np.ndarray
    strain: float
    steps: np.ndarray
    converged: bool


def element_test3d(packing: Packing, params: DEMParams | None = None,
                   strain: float = 1e-4) -> ElementTest3D:
    """Uniaxial compressions along x, y, z and simple shears xy, yz, xz of one packing
    (a batch of six RVEs)."""
    if not (strain > 0):
        raise ValueError("strain must be positive (it is applied as a compression)")
    if params is None:
        params = DEMParams(mu=packing.meta.get("mu_test", DEMParams().mu))
    b = RVEBatch3D.from_packing(packing, 6, params)
    s0 = b.committed_response().stress
    g = np.zeros((6, 3, 3))
    shears = ((0, 1), (1, 2), (0, 2))
    for a in range(3):
        g[a, a, a] = -strain
        g[3 + a][shears[a]] = strain
    r = b.apply(g, np.full(6, params.T_ref))
    ds = r.stress - s0
    M_axes = np.array([ds[a, a, a] / -strain for a in range(3)])
    lam = np.mean([ds[a, c, c] / -strain for a in range(3) for c in range(3) if c != a])
    M = float(M_axes.mean())
    K = (M + 2.0 * lam) / 3.0
    G = 0.5 * (M - lam)
    G_shear = np.mean([0.5 * (ds[3 + a][shears[a]] + ds[3 + a][shears[a][::-1]]) / strain
                       for a in range(3)])
    return ElementTest3D(M=M, lam=float(lam), K=float(K), G=float(G),
                         nu=float(lam / (M + lam)), E=float(G * (3 * lam + 2 * G) / (lam + G)),
                         G_shear=float(G_shear), M_axes=M_axes, strain=float(strain),
                         steps=r.steps.copy(), converged=bool(r.converged.all()))
