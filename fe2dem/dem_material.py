"""DEM RVEs as a Gauss-point material (paper §2.2–2.3.2).

:class:`DEMMaterial` wraps a :class:`dem_kernel.RVEBatch` — one periodic RVE per Gauss
point — behind the :class:`fe2dem.material.GaussPointMaterial` door. The batch does all
the work over all RVEs at once (Numba, parallel over RVEs); this adapter only converts
the DEM's full fourth-order stiffness (Eq. 18) to the Mandel matrices the macro solver
assembles, and keeps the trial/commit discipline of the batch.
"""

from __future__ import annotations

import numpy as np

from .material import MaterialResponse, tensor_to_mandel


class DEMMaterial:
    """Gauss-point material backed by a batch of DEM RVEs.

    Parameters
    ----------
    batch : dem_kernel.RVEBatch
        One RVE per Gauss point, in the order of the macro quadrature arrays.

    Notes
    -----
    ``update`` hands the batch the whole increment since the last commit; the batch
    always restarts from its committed state (PHYSICS.md §2, Newton trial states).
    """

    def __init__(self, batch):
        self.batch = batch
        self.n_points = int(batch.n_rve)
        self.last_steps = np.zeros(self.n_points, dtype=np.int64)
        self.total_steps = 0

    @staticmethod
    def _convert(r) -> MaterialResponse:
        return MaterialResponse(
            stress=np.asarray(r.stress, dtype=float),
            tangent=tensor_to_mandel(r.tangent),  # Eq. 18, minor-symmetrised
            conductivity=np.asarray(r.conductivity, dtype=float),  # Eq. 13 (PHYSICS.md §1)
            heat_capacity=np.asarray(r.heat_capacity, dtype=float),
        )

    def committed(self) -> MaterialResponse:
        return self._convert(self.batch.committed_response())

    def update(self, grad_du, temperature, active=None) -> MaterialResponse:
        grad_du = np.ascontiguousarray(grad_du, dtype=float).reshape(self.n_points, 2, 2)
        temperature = np.ascontiguousarray(temperature, dtype=float).reshape(self.n_points)
        r = self.batch.apply(grad_du, temperature, active=active)
        self.last_steps = np.asarray(r.steps)
        self.total_steps += int(np.sum(r.steps))
        return self._convert(r)

    def commit(self) -> None:
        self.batch.commit()

    def outputs(self) -> dict[str, np.ndarray]:
        return dict(self.batch.outputs())
