"""Isotropic linear thermo-elasticity as a Gauss-point material (for tests and as a
stand-in for the DEM).

    sigma = sigma_init + C : (eps - beta (T - T_ref) I)

2D law (``plane="2d"``, default). The paper's granular assembly is two-dimensional; its
elastic constants come from 2D element tests (docs/physics.md §2): ``nu = (K - G)/(K + G)``,
``E = 2K(1 - nu)``, i.e. ``K = E/(2(1 - nu))``, ``G = E/(2(1 + nu))`` and::

    C = K 1⊗1 + 2G (I - ½ 1⊗1),    thermal stress  -2 K beta ΔT 1.

This is exactly the plane-stress law of a thin disk with Young's modulus E and Poisson's
ratio nu: ``E/(1-nu^2)`` times ``[(1-nu) eps + nu tr(eps) 1]`` has bulk part
``E/(2(1-nu)) = K`` and shear part ``E/(1+nu) = 2G``, and its thermal stress
``E beta ΔT/(1-nu) = 2 K beta ΔT``. Hence the Timoshenko thin-disk solution (Eq. 29, which
depends on ``E beta`` only) is the exact solution of this law; ``test_hollow_disk``
checks it. ``plane="stress"`` is a synonym.

``plane="3d"`` is the 3D law of a mesh of dimension 3 (``lambda = E nu/((1+nu)(1-2nu))``,
``G = E/(2(1+nu))``, thermal stress ``-3 K beta ΔT 1`` with ``K = E/(3(1-2nu))``); its
arrays are (n, 3, 3) and its tangent (n, 6, 6) (Mandel).

``plane="strain"`` takes E and nu as 3D constants in plane strain
(``C = lambda 1⊗1 + 2 mu I``, thermal stress ``-E beta ΔT/(1 - 2 nu) 1``); Eq. 29 then
holds with ``E/(1 - nu^2)`` and ``(1 + nu) beta`` in place of E and beta.
"""

from __future__ import annotations

import numpy as np

from .errors import UserError
from .material import MaterialResponse, TrialCommitMaterial

#: admissible Poisson's ratios (open intervals): K > 0 and G > 0
NU_RANGE = {"2d": (-1.0, 1.0), "stress": (-1.0, 1.0), "strain": (-1.0, 0.5), "3d": (-1.0, 0.5)}


def check_constants(E, nu, beta, T_ref, conductivity, heat_capacity, plane) -> None:
    """Raise :class:`fe2dem.errors.UserError` (a ``ValueError``), one line naming the
    value and its valid range, unless E > 0, nu in ``NU_RANGE[plane]`` (2D law: K and G
    positive for -1 < nu < 1; plane strain: -1 < nu < 0.5), beta and T_ref finite, the
    conductivity finite with a positive semi-definite symmetric part and rho c >= 0."""
    if plane not in NU_RANGE:
        raise UserError("ThermoElastic: plane must be '2d', 'stress', 'strain' or '3d', "
                        f"got {plane!r}")
    lo, hi = NU_RANGE[plane]
    if not (np.isfinite(E) and E > 0):
        raise UserError(f"ThermoElastic: E must be a finite number > 0 [Pa], got {E!r}")
    if not (lo < nu < hi):
        raise UserError(f"ThermoElastic: nu must be in ({lo:g}, {hi:g}) for plane={plane!r}, "
                        f"got {nu!r}")
    for name, v in (("beta", beta), ("T_ref", T_ref)):
        if not np.isfinite(v):
            raise UserError(f"ThermoElastic: {name} must be finite, got {v!r}")
    d = 3 if plane == "3d" else 2
    k = np.asarray(conductivity, dtype=float)
    k2 = k * np.eye(d) if k.ndim == 0 else k
    if (k2.shape != (d, d) or not np.all(np.isfinite(k2))
            or np.linalg.eigvalsh(0.5 * (k2 + k2.T)).min() < 0):
        raise UserError("ThermoElastic: conductivity must be a finite number >= 0 or a "
                        f"({d}, {d}) tensor with no negative eigenvalue [W/(m K)], got "
                        f"{' '.join(str(conductivity).split())}")
    if not (np.isfinite(heat_capacity) and heat_capacity >= 0):
        raise UserError("ThermoElastic: heat_capacity (rho c) must be a finite number >= 0 "
                        f"[J/(m^3 K)], got {heat_capacity!r}")


class ThermoElastic(TrialCommitMaterial):
    """Linear isotropic thermo-elastic Gauss-point material (tension positive).

    Trial/commit from :class:`fe2dem.material.TrialCommitMaterial`; the state is
    ``{"eps": (n, d, d), "T": (n,), "sigma_init": (n, d, d)}`` (the committed strain,
    temperature and initial stress; also what a checkpoint stores).

    Parameters
    ----------
    E, nu : float
        Young's modulus [Pa] and Poisson's ratio (2D constants for ``plane="2d"``).
    beta : float
        Linear thermal expansion coefficient [1/K].
    T_ref : float
        Temperature of zero thermal strain (also the initial committed temperature).
    conductivity : float or (d, d) array
        Thermal conductivity [W/(m K)].
    heat_capacity : float
        rho c [J/(m^3 K)].
    initial_stress : float, (d, d) or (n_points, d, d)
        Stress of the initial state (a scalar is the mean stress: sigma_init = s I).
    n_points : int, optional
        Number of Gauss points; may be set later with :meth:`allocate`.
    plane : {"2d", "stress", "strain", "3d"}
        The 2D laws act on (n, 2, 2) arrays, "3d" on (n, 3, 3) (``dim``).

    Raises
    ------
    fe2dem.errors.UserError
        (a ``ValueError``) on constants outside their range: see :func:`check_constants`.
    """

    def __init__(self, E: float, nu: float, beta: float, T_ref: float = 0.0,
                 conductivity=1.0, heat_capacity: float = 1.0, initial_stress=0.0,
                 n_points: int | None = None, plane: str = "2d"):
        check_constants(E, nu, beta, T_ref, conductivity, heat_capacity, plane)
        self.dim = d = 3 if plane == "3d" else 2
        self._I = np.eye(d)
        if plane == "3d":
            K, G = E / (3 * (1 - 2 * nu)), E / (2 * (1 + nu))
            thermal = 3 * K
        elif plane == "strain":
            lam, G = E * nu / ((1 + nu) * (1 - 2 * nu)), E / (2 * (1 + nu))
            K, thermal = lam + G, E / (1 - 2 * nu)
        else:                                          # "2d" or "stress"
            K, G = E / (2 * (1 - nu)), E / (2 * (1 + nu))
            thermal = 2 * K
        self.E, self.nu, self.beta, self.T_ref, self.plane = E, nu, beta, T_ref, plane
        self.K, self.G, self.thermal_modulus = K, G, thermal
        #: Lame's first constant of the law (2D: K - G; 3D: K - 2G/3)
        self.lam = K - 2.0 * G / d
        #: Mandel stiffness (xx, yy, sqrt2 xy) / (xx, yy, zz, sqrt2 yz, sqrt2 xz, sqrt2 xy)
        if d == 2:
            self.stiffness = np.array([[K + G, K - G, 0.0], [K - G, K + G, 0.0],
                                       [0.0, 0.0, 2 * G]])
        else:
            self.stiffness = 2 * G * np.eye(6)
            self.stiffness[:3, :3] += self.lam
        k = np.asarray(conductivity, dtype=float)
        self._k = k * self._I if k.ndim == 0 else k
        self._rhoc = float(heat_capacity)
        self._initial_stress = initial_stress
        if n_points is not None:
            self.allocate(n_points)

    @property
    def D1111(self) -> float:
        """Axial modulus under lateral confinement (K + G)."""
        return self.K + self.G

    def allocate(self, n_points: int) -> None:
        """Create the state for ``n_points`` Gauss points (initial state committed)."""
        n, d = int(n_points), self.dim
        s0 = np.asarray(self._initial_stress, dtype=float)
        self.start({"eps": np.zeros((n, d, d)), "T": np.full(n, float(self.T_ref)),
                    "sigma_init": np.broadcast_to(s0 * self._I if s0.ndim == 0 else s0,
                                                  (n, d, d))})

    @property
    def sigma_init(self) -> np.ndarray:
        """Initial stress (n, d, d) [Pa]."""
        return self.committed_state["sigma_init"]

    # -- the law (TrialCommitMaterial) -----------------------------------------------
    def trial_state(self, committed: dict, grad_du: np.ndarray, T: np.ndarray) -> dict:
        """Strain ``committed eps + sym(grad_du)`` at temperature ``T``."""
        eps = committed["eps"] + 0.5 * (grad_du + grad_du.swapaxes(1, 2))
        return {"eps": eps, "T": T, "sigma_init": committed["sigma_init"]}

    def response(self, state: dict) -> MaterialResponse:
        n, d, I = self.n_points, self.dim, self._I
        eps, T = state["eps"], state["T"]
        e_el = eps - (self.beta * (T - self.T_ref))[:, None, None] * I
        tr = np.trace(e_el, axis1=1, axis2=2) if d == 3 else e_el[:, 0, 0] + e_el[:, 1, 1]
        lam = self.K - self.G if d == 2 else self.lam
        stress = (state["sigma_init"] + 2 * self.G * e_el + (lam * tr)[:, None, None] * I)
        # correct the volumetric part for plane strain's thermal modulus
        if self.plane == "strain":
            stress += ((2 * self.K - self.thermal_modulus) * self.beta
                       * (T - self.T_ref))[:, None, None] * I
        return MaterialResponse(
            stress=stress,
            tangent=np.broadcast_to(self.stiffness, (n,) + self.stiffness.shape).copy(),
            conductivity=np.broadcast_to(self._k, (n, d, d)).copy(),
            heat_capacity=np.full(n, self._rhoc))

    def outputs(self) -> dict[str, np.ndarray]:
        self._require()
        e, T = self.committed_state["eps"], self.committed_state["T"]
        if self.dim == 2:
            vol = e[:, 0, 0] + e[:, 1, 1]
            shear = 2 * np.sqrt((0.5 * (e[:, 0, 0] - e[:, 1, 1])) ** 2 + e[:, 0, 1] ** 2)
        else:           # sqrt(2 e_dev : e_dev), the 2D formula's generalisation
            vol = np.trace(e, axis1=1, axis2=2)
            dev = 0.5 * (e + e.swapaxes(1, 2)) - (vol / 3.0)[:, None, None] * self._I
            shear = np.sqrt(2.0 * np.einsum("nij,nij->n", dev, dev))
        return {"volumetric_strain": vol, "shear_strain": shear, "temperature": T.copy()}


__all__ = ["ThermoElastic"]

