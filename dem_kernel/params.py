"""DEM parameters of an RVE batch (SI units throughout)."""
from __future__ import annotations

from dataclasses import dataclass, asdict, fields
import math

#: upper bound of ``DEMParams.strain_per_step`` (a quasi-static load ramp; see its doc)
MAX_STRAIN_PER_STEP = 1.0e-3


@dataclass
class DEMParams:
    """Contact, material and solver parameters shared by all RVEs of a batch.

    Parameters
    ----------
    kn, kt : float
        Normal and tangential contact stiffness, N/m (paper §3.1: 1e6).
    mu : float
        Coulomb friction coefficient of the test (paper: 0.001; column: 0.5).
    rho_s : float
        Solid density, kg/m^3 (2650).
    c_s : float
        Specific heat of the solid, J/(kg K) (800).
    beta : float
        Linear thermal expansion of the grains, 1/K (Eq. 16: R = R_ref (1 + beta (T - T_ref))).
    T_ref : float
        Temperature at which the packing's shapes are the reference shapes.
    eta : float
        Thermal resistance per unit length of the heat pipes, K/(W m) (Eq. 13 rebuilt,
        docs/physics.md §1).
    z_p : float or None
        Out-of-plane thickness, m. ``None``: take the packing's own ``z_p``.
    damping : float
        Local non-viscous (Cundall) damping coefficient, 0 <= damping < 1.
    ftol : float
        Equilibrium tolerance on the unbalanced-force ratio
        mean|net particle force| / mean|contact force|, 0 < ftol < 1 (a ratio of 1 is
        reached by grains that carry no balanced force at all).
    gas_tol : float
        A relaxation whose contact forces per grain fall below ``gas_tol`` kn r_mean
        (r_mean the grains' mean radius) ends as stress-free, 0 <= gas_tol < 1 (default
        1e-5: about 30 Pa for the shipped 20 kPa packings, whose overlaps are 0.5 % of a
        radius; 0: off). A packing that lost its confinement (a frictional packing
        cycled at constant volume, docs/cases.md §3) is a gas of a few colliding grains
        whose unbalanced-force ratio never falls below ``ftol``: without the test its
        relaxation runs to ``max_steps``.
    max_steps : int
        Cap on DEM steps per ``apply`` (ramp included).
    strain_per_step : float
        Largest strain (or thermal strain beta*dT) increment applied in one DEM step;
        the load of an ``apply`` is ramped over ``ceil(max|strain|/strain_per_step)`` steps.
        At most ``MAX_STRAIN_PER_STEP`` = 1e-3, so that the ramp stays quasi-static:
        neighbouring grains then move by at most 1e-3 of their centre distance relative
        to each other per step, below the contact overlap of the shipped packings at
        20-100 kPa (0.25-1.2 % of a diameter), so no contact is crossed within one step.
        Beyond it the strain of a whole macro step (1e-4 .. 1e-2) is applied in one or two
        DEM steps, an impact rather than a ramp, and the equilibrium reached changes
        (issue 11: ``strain_per_step = 10`` moved the hollow disk's stress errors by 11
        points). The demos use 2e-5 .. 1e-4.
    dt_safety : float
        Time step = dt_safety * sqrt(m_min / k_max) when ``dt`` is None (0.3: below the
        rotational stability limit ~0.58 sqrt(m/k) of a disk with six contacts);
        0 < dt_safety <= 1 (above 1 the step exceeds the critical step).
    dt : float or None
        Explicit DEM time step, s. Larger than the critical step sqrt(m_min/k_max)
        raises ``ValueError``.
    density_scale : float
        Mass (density) scaling of the DEM dynamics only (quasi-static: equilibrium states
        do not depend on it; heat capacity always uses the physical ``rho_s``).
    uniform_mass : bool
        Mass scaling of the dynamics: every grain of an RVE gets the mass of its lightest
        grain (inertia scaled alike), so all grains share the critical time step; the
        quasi-static equilibria are unchanged and relaxation needs ~30 % fewer steps.
    skin : float
        Verlet-list skin as a fraction of the mean grain radius.
    pair_capacity : float
        Neighbour-pair slots allocated per particle (grown automatically on overflow).
    min_steps : int
        Least number of relaxation steps after the ramp before convergence is tested.
    relaxation : {"damped", "fire"}
        Relaxation after the load ramp: "damped" (default) keeps the leapfrog with local
        damping; "fire" minimises with FIRE (Bitzek et al. 2006), undamped dynamics with
        velocity mixing and an adaptive step, which reaches equilibrium in fewer steps.
    fire_dt_max : float
        Largest FIRE step as a multiple of the DEM time step.
    solver : {"explicit", "polish", "implicit"}
        RVE update of ``apply``: "explicit" (default) ramps the load over DEM steps and
        relaxes (``relaxation``) to ``ftol``; "polish" (disk RVEs) then solves the
        equilibrium nearest to the relaxed state by Newton on the RVE's stiffness matrix
        (:mod:`dem_kernel.implicit`) to ``implicit_tol`` (no further load: removes the
        relaxation's residual, and yields the relaxed tangent); "implicit" (disk RVEs)
        solves the equilibrium under the whole increment from the committed state by
        that Newton (a smooth function of the increment; converges for small increments,
        ~1e-5), an RVE whose Newton does not converge is relaxed explicitly instead.
    implicit_tol : float
        Unbalanced-force ratio of the implicit update (torques included), 0 < tol < 1.
    implicit_accept : float
        Ratio an implicit update that stalls above ``implicit_tol`` (sticking/sliding
        switches its Newton cannot follow) is still accepted at, implicit_tol <= value < 1
        (default 1e-6: a hundredth of the explicit default ``ftol``).
    implicit_refactor : float
        The implicit Newton refactors its stiffness matrix when an iteration reduces the
        unbalanced force by less than this factor (0: every iteration, full Newton;
        1: only after a line search), 0 <= value <= 1.
    implicit_max_iter : int
        Newton iterations of an implicit update before it falls back to the explicit one.
    """

    kn: float = 1.0e6
    kt: float = 1.0e6
    mu: float = 0.001
    rho_s: float = 2650.0
    c_s: float = 800.0
    beta: float = 1.0e-4
    T_ref: float = 0.0
    eta: float = 1.5e5
    z_p: float | None = None
    damping: float = 0.7
    ftol: float = 1.0e-4
    gas_tol: float = 1.0e-5
    max_steps: int = 50_000
    strain_per_step: float = 2.0e-5
    dt_safety: float = 0.3
    dt: float | None = None
    density_scale: float = 1.0
    uniform_mass: bool = True
    skin: float = 0.1
    pair_capacity: float = 3.0
    min_steps: int = 0
    relaxation: str = "fire"
    fire_dt_max: float = 1.2
    solver: str = "explicit"
    implicit_tol: float = 1.0e-8
    implicit_accept: float = 1.0e-6
    implicit_refactor: float = 0.1
    implicit_max_iter: int = 12

    def validate(self) -> None:
        """Raise ``ValueError`` on non-physical values."""
        for name in ("kn", "rho_s", "c_s", "eta", "ftol", "strain_per_step", "dt_safety",
                     "density_scale", "skin", "pair_capacity"):
            val = getattr(self, name)
            if not (isinstance(val, (int, float)) and math.isfinite(val) and val > 0):
                raise ValueError(f"DEMParams.{name} must be a finite positive number, got {val!r}")
        for name in ("kt", "mu", "beta"):
            val = getattr(self, name)
            if not (math.isfinite(val) and val >= 0):
                raise ValueError(f"DEMParams.{name} must be finite and >= 0, got {val!r}")
        if self.strain_per_step > MAX_STRAIN_PER_STEP:
            raise ValueError(f"DEMParams.strain_per_step must be <= {MAX_STRAIN_PER_STEP:g} "
                             "(a quasi-static load ramp: larger steps hit the RVE instead of "
                             f"loading it), got {self.strain_per_step!r}")
        if not self.ftol < 1.0:
            raise ValueError(f"DEMParams.ftol must be in (0, 1), got {self.ftol!r}")
        if not (isinstance(self.gas_tol, (int, float)) and 0.0 <= self.gas_tol < 1.0):
            raise ValueError(f"DEMParams.gas_tol must be in [0, 1), got {self.gas_tol!r}")
        if not self.dt_safety <= 1.0:
            raise ValueError(f"DEMParams.dt_safety must be in (0, 1] (a fraction of the "
                             f"critical time step), got {self.dt_safety!r}")
        if not math.isfinite(self.T_ref):
            raise ValueError("DEMParams.T_ref must be finite")
        if not (0.0 <= self.damping < 1.0):
            raise ValueError(f"DEMParams.damping must be in [0, 1), got {self.damping!r}")
        if self.z_p is not None and not (math.isfinite(self.z_p) and self.z_p > 0):
            raise ValueError(f"DEMParams.z_p must be positive, got {self.z_p!r}")
        if self.dt is not None and not (math.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"DEMParams.dt must be positive, got {self.dt!r}")
        if self.relaxation not in ("damped", "fire"):
            raise ValueError(f"DEMParams.relaxation must be 'damped' or 'fire', "
                             f"got {self.relaxation!r}")
        if not (math.isfinite(self.fire_dt_max) and 0 < self.fire_dt_max * self.dt_safety <= 1):
            raise ValueError("DEMParams.fire_dt_max must be positive and keep FIRE's largest "
                             "step at or below the critical step (fire_dt_max * dt_safety <= 1)")
        if self.solver not in ("explicit", "polish", "implicit"):
            raise ValueError(f"DEMParams.solver must be 'explicit', 'polish' or 'implicit', "
                             f"got {self.solver!r}")
        if not (isinstance(self.implicit_tol, (int, float)) and 0 < self.implicit_tol < 1):
            raise ValueError(f"DEMParams.implicit_tol must be in (0, 1), "
                             f"got {self.implicit_tol!r}")
        if not (isinstance(self.implicit_accept, (int, float))
                and self.implicit_tol <= self.implicit_accept < 1):
            raise ValueError(f"DEMParams.implicit_accept must be in [implicit_tol, 1), "
                             f"got {self.implicit_accept!r}")
        if not (isinstance(self.implicit_refactor, (int, float))
                and 0 <= self.implicit_refactor <= 1):
            raise ValueError(f"DEMParams.implicit_refactor must be in [0, 1], "
                             f"got {self.implicit_refactor!r}")
        for name, least in (("max_steps", 1), ("min_steps", 0), ("implicit_max_iter", 1)):
            val = getattr(self, name)
            if not (isinstance(val, (int, float)) and math.isfinite(val) and val >= least):
                raise ValueError(f"DEMParams.{name} must be an integer >= {least}, got {val!r}")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "DEMParams":
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in names})
