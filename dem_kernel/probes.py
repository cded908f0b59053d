"""Tangent probes of an ``RVEBatch``: the relaxed tangent by finite strain perturbations
and the stiffness-matrix tangent (:mod:`dem_kernel.stiffness`).

``BatchProbes`` is a mixin of :class:`dem_kernel.batch.RVEBatch`; it uses the batch's
``apply``, ``n_rve``, ``committed`` and ``_resp_c`` / ``_dirty`` (committed stress,
pending trial flags).
"""
from __future__ import annotations

import numpy as np

from . import stiffness


class BatchProbes:
    """Tangent probes of a batch (methods of ``RVEBatch``)."""

    def relaxed_tangent(self, strain: float = 1e-5, active=None,
                        central: bool = False) -> np.ndarray:
        """Tangent of the relaxed (non-affine) response by finite strain perturbations.

        Eq. 18 is the affine (upper-bound) stiffness; a disordered, nearly frictionless
        packing relaxes to a response several times softer in shear, which slows a macro
        Newton method down. This probes the committed state with three symmetric strain
        increments (six with ``central``), relaxing each to equilibrium.

        Parameters
        ----------
        strain : float
            Perturbation size (compression first for the normal modes).
        active : (n,) bool, optional
            RVEs to probe (others return zeros).
        central : bool
            Average loading with the opposite perturbation (smoother, twice the cost).

        Returns
        -------
        ndarray (n, 2, 2, 2, 2)
            ``D_ijkl`` with minor symmetry in (k, l), Pa.

        Notes
        -----
        Uses ``apply`` internally: any pending trial state is discarded (nothing is left
        to ``commit``). Costs 3 (6) relaxations of the batch.
        """
        n = self.n_rve
        act = np.ones(n, bool) if active is None else np.asarray(active, bool)
        T = self.committed.T.copy()
        s0 = self._resp_c["stress"]
        D = np.zeros((n, 2, 2, 2, 2))
        modes = [((0, 0),), ((1, 1),), ((0, 1), (1, 0))]
        signs = (-1.0, 1.0) if central else (-1.0,)
        for m, comps in enumerate(modes):
            acc = np.zeros((n, 2, 2))
            for sg in signs:
                g = np.zeros((n, 2, 2))
                for (a, b) in comps:
                    g[:, a, b] = sg * strain
                r = self.apply(g, T, active=act)
                acc += (r.stress - s0) / (sg * strain)
            acc /= len(signs)
            if m < 2:
                D[:, :, :, m, m] = acc
            else:
                D[:, :, :, 0, 1] = D[:, :, :, 1, 0] = 0.5 * acc
        self._dirty[:] = False
        D[~act] = 0.0
        return D

    def stiffness_tangent(self, active=None, trial: bool = False,
                          geometric: bool = True) -> np.ndarray:
        """Relaxed consistent tangent from each RVE's own stiffness matrix
        (:mod:`dem_kernel.stiffness`): ``D = S_eps + S_q H^-1 Xi`` at the current contact
        state (sticking contacts kn and kt, sliding ones kn and the cone, rattlers
        removed), no DEM steps. Disks only.

        Parameters
        ----------
        active : (n,) bool, optional
            RVEs to compute (others return zeros).
        trial : bool
            At the trial state of the RVEs computed by the last ``apply`` (the others at
            their committed state); default the committed states.
        geometric : bool
            Include the initial-stress terms (default).

        Returns
        -------
        ndarray (n, 2, 2, 2, 2)
            ``D_ijkl``, Pa, minor symmetry in (k, l). Diagnostics (status, dofs, band per
            RVE) in ``self.stiffness_info``.
        """
        n = self.n_rve
        act = np.ones(n, bool) if active is None else np.asarray(active, bool).reshape(n)
        have = np.zeros(n, bool)
        if trial and geometric:       # computed by the last implicit update
            have, D_have = self._implicit_tangents(act)
        with self.timers("tangent"):
            D, self.stiffness_info = stiffness.stiffness_tangent(self, act & ~have, trial,
                                                                 geometric)
        if have.any():
            D[have] = stiffness.modes_to_tensor(D_have)
        return D
