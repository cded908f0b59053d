"""Element tests of an RVE: 2D elastic constants from small uniaxial strains (paper Fig. 8).

Uniaxial strain ``eps`` along x (and, separately, along y) from the packing's state,
relaxed to equilibrium:

    K + G = d sigma_11 / d eps_11        K - G = d sigma_22 / d eps_11

then ``nu = (K - G) / (K + G)`` and ``E = 2 K (1 - nu)`` (2D, docs/physics.md §2). A third RVE
in simple shear gives ``G_shear = d sigma_12 / d gamma`` as a check of isotropy.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .batch import RVEBatch
from .packing import Packing
from .params import DEMParams


@dataclass
class ElementTest:
    """Result of ``element_test`` (Pa, tension positive; the test strain is compressive).

    Attributes
    ----------
    KpG_x, KmG_x : d s11/d e11 and d s22/d e11 of the test along x
    KpG_y, KmG_y : d s22/d e22 and d s11/d e22 of the test along y
    K, G, nu, E  : 2D bulk and shear moduli, Poisson ratio, Young's modulus (x/y mean)
    G_shear      : d s12 / d gamma in simple shear
    strain       : magnitude of the test strain
    steps        : (3,) or (5,) DEM steps of the x, y and shear (and extension) tests
    converged    : all three relaxations reached ftol
    """

    KpG_x: float
    KmG_x: float
    KpG_y: float
    KmG_y: float
    K: float
    G: float
    nu: float
    E: float
    G_shear: float
    strain: float
    steps: np.ndarray
    converged: bool

    def anisotropy(self) -> float:
        """Relative x/y difference of K + G: |KpG_x - KpG_y| / mean."""
        return float(abs(self.KpG_x - self.KpG_y) / (0.5 * (self.KpG_x + self.KpG_y)))


def element_test(packing: Packing, params: DEMParams | None = None, strain: float = 1e-4,
                 temperature: float | None = None, symmetric: bool = False) -> ElementTest:
    """Run the x, y and shear element tests on one packing (a batch of three RVEs).

    Parameters
    ----------
    packing : Packing
    params : DEMParams, optional (defaults; friction: ``packing.meta["mu_test"]`` if set)
    strain : float
        Magnitude of the uniaxial compression (and of the shear strain gamma).
    temperature : float, optional
        RVE temperature during the test (default T_ref: no thermal load).
    symmetric : bool
        Also test in uniaxial extension and average the compression and extension
        moduli: the secant constants of a loading that is not one-signed (a granular
        packing is stiffer in compression than in extension once the strain is past its
        elastic range).
    """
    if not (strain > 0):
        raise ValueError("strain must be positive (it is applied as a compression)")
    if params is None:
        params = DEMParams(mu=packing.meta.get("mu_test", DEMParams().mu))
    n = 5 if symmetric else 3
    b = RVEBatch.from_packing(packing, n, params)
    s0 = b.committed_response().stress
    g = np.zeros((n, 2, 2))
    g[0, 0, 0] = -strain
    g[1, 1, 1] = -strain
    g[2, 0, 1] = strain                          # simple shear, gamma = strain
    if symmetric:
        g[3, 0, 0] = g[4, 1, 1] = strain         # uniaxial extension along x and y
    T = np.full(n, params.T_ref if temperature is None else float(temperature))
    with b.timers("tangent", absorb=True):       # its DEM steps are the tangent's
        r = b.apply(g, T)
    ds = r.stress - s0
    KpG_x = ds[0, 0, 0] / -strain
    KmG_x = ds[0, 1, 1] / -strain
    KpG_y = ds[1, 1, 1] / -strain
    KmG_y = ds[1, 0, 0] / -strain
    if symmetric:
        KpG_x = 0.5 * (KpG_x + ds[3, 0, 0] / strain)
        KmG_x = 0.5 * (KmG_x + ds[3, 1, 1] / strain)
        KpG_y = 0.5 * (KpG_y + ds[4, 1, 1] / strain)
        KmG_y = 0.5 * (KmG_y + ds[4, 0, 0] / strain)
    KpG = 0.5 * (KpG_x + KpG_y)
    KmG = 0.5 * (KmG_x + KmG_y)
    K = 0.5 * (KpG + KmG)
    G = 0.5 * (KpG - KmG)
    nu = KmG / KpG
    E = 2.0 * K * (1.0 - nu)
    G_shear = 0.5 * (ds[2, 0, 1] + ds[2, 1, 0]) / strain
    return ElementTest(KpG_x=float(KpG_x), KmG_x=float(KmG_x), KpG_y=float(KpG_y),
                       KmG_y=float(KmG_y), K=float(K), G=float(G), nu=float(nu), E=float(E),
                       G_shear=float(G_shear), strain=float(strain), steps=r.steps.copy(),
                       converged=bool(r.converged.all()))
