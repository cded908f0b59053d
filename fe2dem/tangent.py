"""Tangent operators handed to Newton's Jacobian, chosen by the user.

``make_tangent(choice, material)`` returns a callable
``tangent(response, grad_du, temperature) -> (n, 3, 3)`` (Mandel):

* ``"material"``: the material's own tangent (Eq. 18 for the DEM: its stiffness tensor);
* ``"initial"``: the first tangent seen, frozen (modified Newton);
* ``"fd"``: finite differences of the material's stress, 3 extra ``material.update``
  calls per evaluation (perturbing each Mandel strain component by ``h``), then the
  base state again so that the trial state is the unperturbed one;
* a callable ``f(grad_du, temperature) -> (n, 3, 3)`` or a fixed (3, 3) / (n, 3, 3) array.
"""

from __future__ import annotations

import numpy as np

from .material import SQRT2, stress_to_mandel

#: symmetric unit strains for the Mandel components (xx, yy, sqrt2 xy)
_E_MANDEL = np.array([[[1.0, 0.0], [0.0, 0.0]],
                      [[0.0, 0.0], [0.0, 1.0]],
                      [[0.0, 1.0 / SQRT2], [1.0 / SQRT2, 0.0]]])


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
        D = np.empty(base.shape[:-1] + (3, 3))
        for a in range(3):
            r = self.material.update(grad_du + self.h * _E_MANDEL[a], temperature)
            D[..., :, a] = (stress_to_mandel(r.stress) - base) / self.h
        self.material.update(grad_du, temperature)   # trial state = base state again
        return 0.5 * (D + D.swapaxes(-1, -2))


class UserTangent:
    def __init__(self, f):
        self.f = f

    def __call__(self, response, grad_du, temperature):
        if callable(self.f):
            D = np.asarray(self.f(grad_du, temperature), dtype=float)
        else:
            D = np.asarray(self.f, dtype=float)
        return np.broadcast_to(D, (grad_du.shape[0], 3, 3))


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
                         "a callable (grad_du, T) -> (n, 3, 3) or an array")
    if callable(choice) and not isinstance(choice, np.ndarray):
        if isinstance(choice, (MaterialTangent, InitialTangent, FiniteDifferenceTangent,
                               UserTangent)):
            return choice
        return UserTangent(choice)
    return UserTangent(np.asarray(choice, dtype=float))


def isotropic_mandel(K: float, G: float) -> np.ndarray:
    """2D isotropic stiffness ``K 1⊗1 + 2G (I - ½ 1⊗1)`` as a Mandel matrix (3, 3).

    With ``K`` and ``G`` from element tests on an RVE (relaxed, non-affine response) this
    is a user-supplied tangent that is much closer to the DEM's real small-strain
    response than the affine stiffness of Eq. 18, which over-estimates the shear
    stiffness of disordered packings several times.
    """
    return np.array([[K + G, K - G, 0.0], [K - G, K + G, 0.0], [0.0, 0.0, 2.0 * G]])
