"""Element tests on an RVE: small-strain elastic constants of a packing (paper §3.2).

The paper estimates the bulk and shear moduli of its RVE from one-dimensional
compression of a single element: under uniaxial strain ``eps_11`` (``eps_22 = 0``),
``d sigma_11 / d eps_11 = K + G`` and ``d sigma_22 / d eps_11 = K - G`` in 2D, whence
``nu = (K - G) / (K + G)`` and ``E = 2 K (1 - nu)`` (PHYSICS.md §2).  Here the test is
run along x and along y, in compression and in extension, on one batch of four RVE
copies (the four loadings run in parallel), and averaged; nothing is committed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .batch import RVEBatch
from .packing import Packing
from .params import DEMParams


@dataclass
class ElasticConstants:
    """2D small-strain constants [Pa] of an RVE and their spread over the loadings."""

    K: float
    G: float
    nu: float
    E: float
    K_plus_G: np.ndarray   # (4,) one per loading: -x, +x, -y, +y
    K_minus_G: np.ndarray  # (4,)

    def anisotropy(self) -> float:
        """Relative difference of K+G measured along x and along y."""
        kx, ky = self.K_plus_G[:2].mean(), self.K_plus_G[2:].mean()
        return float(abs(kx - ky) / (0.5 * (kx + ky)))


def element_test(packing: Packing, params: DEMParams | None = None,
                 strain: float = 1e-4, temperature: float | None = None) -> ElasticConstants:
    """Run the uniaxial-strain element tests on ``packing`` and return its constants.

    Parameters
    ----------
    packing : Packing
        The consolidated RVE.
    params : DEMParams, optional
        Contact law and solver controls of the test (the test friction).
    strain : float
        Magnitude of the applied uniaxial strain (compression and extension).
    temperature : float, optional
        RVE temperature during the test (default: the reference temperature).
    """
    if not (np.isfinite(strain) and strain > 0):
        raise ValueError(f"element test strain must be a positive number, got {strain!r}")
    batch = RVEBatch.from_packing(packing, 4, params)
    s0 = batch.committed_response().stress
    g = np.zeros((4, 2, 2))
    g[0, 0, 0], g[1, 0, 0] = -strain, strain
    g[2, 1, 1], g[3, 1, 1] = -strain, strain
    T = np.full(4, batch.params.T_ref if temperature is None else float(temperature))
    r = batch.apply(g, T)
    if not np.all(r.converged):
        raise RuntimeError("element test: an RVE did not reach equilibrium; "
                           "raise max_steps or loosen ftol")
    ds = r.stress - s0
    de = np.array([-strain, strain, -strain, strain])
    axial = np.array([ds[0, 0, 0], ds[1, 0, 0], ds[2, 1, 1], ds[3, 1, 1]]) / de
    lateral = np.array([ds[0, 1, 1], ds[1, 1, 1], ds[2, 0, 0], ds[3, 0, 0]]) / de
    KpG, KmG = axial.mean(), lateral.mean()
    K, G = 0.5 * (KpG + KmG), 0.5 * (KpG - KmG)
    nu = KmG / KpG
    return ElasticConstants(K=K, G=G, nu=nu, E=2 * K * (1 - nu), K_plus_G=axial,
                            K_minus_G=lateral)
