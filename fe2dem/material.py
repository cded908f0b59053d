"""The one door between the macro and the micro scale: a Gauss-point material.

A Gauss-point material serves *all* Gauss points a process owns, as arrays. The macro
solvers of :mod:`fe2dem` only ever talk to a material through this interface, so the
DEM RVE batch (:class:`fe2dem.dem_material.DEMMaterial`), the analytical thermo-elastic
law (:class:`fe2dem.elastic.ThermoElastic`) and any user object with the same methods
are interchangeable.

Conventions
-----------
* Continuum mechanics: tension positive.
* ``grad_du`` is the displacement-gradient increment since the last commit; its
  symmetric part is the strain increment, its skew part the rigid rotation.
* Tangents are in Mandel notation, components ordered (xx, yy, xy) with a factor
  sqrt(2) on the shear terms: ``[s_xx, s_yy, sqrt(2) s_xy] = D_mandel @ [e_xx, e_yy,
  sqrt(2) e_xy]``.  In this form a symmetric fourth-order tensor becomes a symmetric
  3x3 matrix whose norm is physical.
* Trial/commit: :meth:`GaussPointMaterial.update` always starts from the state of the
  last :meth:`GaussPointMaterial.commit`, however often it is called (Newton
  iterations); only ``commit`` makes a trial state permanent. A material may keep
  internal trial data to make the next update cheaper (``DEMMaterial(warm_start=True)``);
  it then offers an optional ``discard()``, which the Newton solver calls before every
  attempt so that each attempt starts from the committed state.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

SQRT2 = np.sqrt(2.0)


@dataclass
class MaterialResponse:
    """Homogenised response at ``n`` Gauss points.

    Attributes
    ----------
    stress : (n, 2, 2) ndarray
        Cauchy stress [Pa], tension positive (may be slightly non-symmetric for DEM:
        the macro solver uses its symmetric part).
    tangent : (n, 3, 3) ndarray
        Consistent (or user-chosen) tangent in Mandel form [Pa].
    conductivity : (n, 2, 2) ndarray
        Thermal conductivity tensor [W/(m K)].
    heat_capacity : (n,) ndarray
        Volumetric heat capacity rho*c [J/(m^3 K)].
    """

    stress: np.ndarray
    tangent: np.ndarray
    conductivity: np.ndarray
    heat_capacity: np.ndarray

    def copy(self) -> "MaterialResponse":
        return MaterialResponse(self.stress.copy(), self.tangent.copy(),
                                self.conductivity.copy(), self.heat_capacity.copy())


@runtime_checkable
class GaussPointMaterial(Protocol):
    """What the macro solvers need from a material (see module docstring)."""

    n_points: int

    def committed(self) -> MaterialResponse:
        """Response of the last committed state (used for the initial stress and the
        conductivity of the next heat solve)."""

    def update(self, grad_du: np.ndarray, temperature: np.ndarray,
               active: np.ndarray | None = None) -> MaterialResponse:
        """Trial response for ``grad_du`` (n, 2, 2) and ``temperature`` (n,) applied to
        the committed state. ``active`` (n,) bool marks points that must really be
        recomputed; the others may return their committed response."""

    def commit(self) -> None:
        """Accept the last trial state."""

    def outputs(self) -> dict[str, np.ndarray]:
        """Named per-point fields of the committed state, e.g. ``void_ratio`` (n,)."""


def tensor_to_mandel(D: np.ndarray) -> np.ndarray:
    """Minor-symmetrise fourth-order tensors ``D[..., i, j, k, l]`` (2D) and return
    their Mandel matrices (..., 3, 3)."""
    D = np.asarray(D)
    Ds = 0.25 * (D + D.swapaxes(-4, -3) + D.swapaxes(-2, -1)
                 + D.swapaxes(-4, -3).swapaxes(-2, -1))
    idx = [(0, 0), (1, 1), (0, 1)]
    w = np.array([1.0, 1.0, SQRT2])
    M = np.empty(D.shape[:-4] + (3, 3))
    for a, (i, j) in enumerate(idx):
        for b, (k, l) in enumerate(idx):
            M[..., a, b] = w[a] * w[b] * Ds[..., i, j, k, l]
    return M


def stress_to_mandel(s: np.ndarray) -> np.ndarray:
    """Symmetric part of 2D stresses (..., 2, 2) as Mandel vectors (..., 3)."""
    s = np.asarray(s)
    return np.stack([s[..., 0, 0], s[..., 1, 1],
                     SQRT2 * 0.5 * (s[..., 0, 1] + s[..., 1, 0])], axis=-1)


def mandel_to_stress(v: np.ndarray) -> np.ndarray:
    """Mandel vectors (..., 3) back to symmetric tensors (..., 2, 2)."""
    v = np.asarray(v)
    out = np.empty(v.shape[:-1] + (2, 2))
    out[..., 0, 0] = v[..., 0]
    out[..., 1, 1] = v[..., 1]
    out[..., 0, 1] = out[..., 1, 0] = v[..., 2] / SQRT2
    return out
