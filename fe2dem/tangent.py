"""Tangent operators handed to Newton's Jacobian, chosen by the user.

``make_tangent(choice, material)`` returns a callable
``tangent(response, grad_du, temperature) -> (n, m, m)`` (Mandel, m = 3 in 2D, 6 in 3D):

* ``"material"``: the material's own tangent (Eq. 18 for the DEM: its stiffness tensor);
* ``"initial"``: the first tangent seen, frozen (modified Newton);
* ``"fd"``: finite differences of the material's stress, m extra ``material.update``
  calls per evaluation (perturbing each Mandel strain component by ``h``), then the
  base state again so that the trial state is the unperturbed one;
* :class:`ScaledTangent`: a fixed matrix (the element-test tangent) scaled at each point
  by how much of its contact stiffness the RVE has left (RVEs that lose their contacts);
* a callable ``f(grad_du, temperature) -> (n, m, m)`` or a fixed (m, m) / (n, m, m) array.
"""

from __future__ import annotations

import numpy as np

from .material import MANDEL_INDEX, MANDEL_SIZE, mandel_to_stress, stress_to_mandel


def unit_strains(dim: int) -> np.ndarray:
    """Symmetric unit strains of the Mandel components, (m, d, d): in 2D (xx, yy,
    sqrt2 xy) -> e_xy = 1/sqrt2."""
    return mandel_to_stress(np.eye(MANDEL_SIZE[dim]))


class MaterialTangent:
    def __call__(self, response, grad_du, temperature):
        return response.tangent


class InitialTangent:
    def __init__(self):
        self.frozen = None

    def __call__(self, response, grad_du, temperature):
        if self.frozen is None:
            self.frozen = np.array(response.tangent, copy=True)
        return self.frozen


class FiniteDifferenceTangent:
    def __init__(self, material, h: float = 1e-7):
        self.material, self.h = material, float(h)

    def __call__(self, response, grad_du, temperature):
        base = stress_to_mandel(response.stress)
        m = base.shape[-1]
        E = unit_strains(grad_du.shape[-1])
        D = np.empty(base.shape[:-1] + (m, m))
        for a in range(m):
            r = self.material.update(grad_du + self.h * E[a], temperature)
            D[..., :, a] = (stress_to_mandel(r.stress) - base) / self.h
        self.material.update(grad_du, temperature)   # trial state = base state again
        return 0.5 * (D + D.swapaxes(-1, -2))


class ScaledTangent:
    """A fixed tangent ``D`` (Mandel; e.g. the element-test matrix of an RVE's relaxed
    response) scaled at each point by the share of contact stiffness its RVE has left:
    ``D_q = D min(1, max(floor, tr D18_q / tr D18_ref))``, with ``D18_q`` the point's own
    Eq. 18 (affine) stiffness in the current iterate and ``D18_ref`` that of the packing
    ``D`` was measured on.

    A fixed tangent does not see an RVE that loses its contacts: a frictional packing
    at constant volume whose grains shrink on cooling (the paper's constant-volume
    columns at 5 beta0 from their third cycle) goes from 20 kPa to none, and a point
    with no contact carries no stress at any strain until its grains touch again.
    Newton's correction, spread by the stiff fixed tangent, then hardly compresses it,
    and the residual stays where it is. The Eq. 18 stiffness is several times too
    stiff for a jammed packing (the element test gives the relaxed one) but vanishes
    with its contacts, so its ratio to the packing's measures what the RVE has left;
    ``floor`` keeps the Jacobian regular (a point with no contact at all). Capped at
    1: stiffening (heating) is left to the fixed tangent, as without the scaling."""

    def __init__(self, D, reference_trace: float, floor: float = 1e-3):
        if not (np.isfinite(reference_trace) and reference_trace > 0):
            raise ValueError(f"ScaledTangent: the reference trace must be > 0, got "
                             f"{reference_trace!r}")
        if not 0 < floor <= 1:
            raise ValueError(f"ScaledTangent: floor must be in (0, 1], got {floor!r}")
        self.D = np.asarray(D, dtype=float)
        self.reference_trace, self.floor = float(reference_trace), float(floor)

    def scale(self, response) -> np.ndarray:
        """The factor of each point, (n,)."""
        tr = np.trace(np.asarray(response.tangent), axis1=-2, axis2=-1)
        return np.clip(tr / self.reference_trace, self.floor, 1.0)

    def __call__(self, response, grad_du, temperature):
        return self.D * self.scale(response)[:, None, None]


class UserTangent:
    def __init__(self, f):
        self.f = f

    def __call__(self, response, grad_du, temperature):
        if callable(self.f):
            D = np.asarray(self.f(grad_du, temperature), dtype=float)
        else:
            D = np.asarray(self.f, dtype=float)
        m = MANDEL_SIZE[grad_du.shape[-1]]
        return np.broadcast_to(D, (grad_du.shape[0], m, m))


def make_tangent(choice, material=None, h: float = 1e-7):
    """Tangent provider for ``choice`` ("material", "initial", "fd", callable, array)."""
    if isinstance(choice, str):
        if choice == "material":
            return MaterialTangent()
        if choice == "initial":
            return InitialTangent()
        if choice == "fd":
            if material is None:
                raise ValueError("the 'fd' tangent needs the material")
            return FiniteDifferenceTangent(material, h)
        raise ValueError(f"unknown tangent {choice!r}: 'material', 'initial', 'fd', "
                         "a callable (grad_du, T) -> (n, m, m) or an array")
    if callable(choice) and not isinstance(choice, np.ndarray):
        if isinstance(choice, (MaterialTangent, InitialTangent, FiniteDifferenceTangent,
                               ScaledTangent, UserTangent)):
            return choice
        return UserTangent(choice)
    return UserTangent(np.asarray(choice, dtype=float))


def isotropic_mandel(K: float, G: float, dim: int = 2) -> np.ndarray:
    """Isotropic stiffness ``K 1⊗1 + 2G (I - 1⊗1 / d)`` as a Mandel matrix, (3, 3) in
    2D, (6, 6) in 3D (``K`` the bulk modulus of that dimension).

    With ``K`` and ``G`` from element tests on an RVE (relaxed, non-affine response) this
    is a user-supplied tangent that is much closer to the DEM's real small-strain
    response than the affine stiffness of Eq. 18, which over-estimates the shear
    stiffness of disordered packings several times.
    """
    if dim == 2:
        return np.array([[K + G, K - G, 0.0], [K - G, K + G, 0.0], [0.0, 0.0, 2.0 * G]])
    if dim != 3:
        raise ValueError(f"isotropic_mandel: dim must be 2 or 3, got {dim!r}")
    D = 2.0 * G * np.eye(6)
    D[:3, :3] += K - 2.0 * G / 3.0
    return D
