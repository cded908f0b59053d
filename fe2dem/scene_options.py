"""Validated option records of a :class:`fe2dem.coupling.Scene`.

Three small frozen dataclasses, checked when they are made (like ``dem_kernel.DEMParams``),
so that a bad value is refused with one line naming it and its valid range, before any
work starts (:class:`fe2dem.errors.UserError`)::

    Scene(mesh, facet_tags, material,
          stepping=TimeStepping(dt=60.0, n_steps=10, verbose=False),
          newton=NewtonOptions(eps_f=1e-4, stall_tol=0.05),
          heat_options=HeatOptions(mode="steady"))

:func:`fe2dem.options.newton_options` builds a :class:`NewtonOptions` from the demos'
command line. No DOLFINx here: the records can be made and checked anywhere.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

import numpy as np

from .errors import UserError

TANGENT_NAMES = ("material", "initial", "fd")
ACCELERATIONS = (None, "aitken", "anderson")
HEAT_MODES = ("transient", "steady", "none")
DT_POLICIES = ("substep", "refuse", "ignore")


def _number(owner: str, name: str, value, low: float, high: float = math.inf,
            open_low: bool = True) -> None:
    """Refuse ``value`` unless it is a finite real number in (low, high) ((low, high)
    closed at ``low`` when ``open_low`` is False)."""
    ok = isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(value, bool)
    ok = ok and math.isfinite(value) and value < high
    ok = ok and (value > low if open_low else value >= low)
    if not ok:
        lo = "(" if open_low else "["
        hi = f"{high:g})" if math.isfinite(high) else "inf)"
        raise UserError(f"{owner}.{name} must be a number in {lo}{low:g}, {hi}, got {value!r}")


def _integer(owner: str, name: str, value, least: int) -> None:
    """Refuse ``value`` unless it is an integer >= ``least``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < least:
        raise UserError(f"{owner}.{name} must be an integer >= {least}, got {value!r}")


def _optional(check, owner, name, value, *args) -> None:
    if value is not None:
        check(owner, name, value, *args)


def _choice(owner: str, name: str, value, choices) -> None:
    if not any(value is c or value == c for c in choices):
        raise UserError(f"{owner}.{name} must be one of {choices}, got {value!r}")


def _flag(owner: str, name: str, value) -> None:
    if not isinstance(value, (bool, np.bool_)):
        raise UserError(f"{owner}.{name} must be True or False, got {value!r}")


def _petsc(owner: str, value) -> None:
    if value is not None and not isinstance(value, dict):
        raise UserError(f"{owner}.petsc_options must be a dict of PETSc options or None, "
                        f"got {value!r}")


class _Record:
    """``replace(**changes)`` for every record (validated again)."""

    def replace(self, **changes):
        names = {f.name for f in fields(self)}
        unknown = sorted(set(changes) - names)
        if unknown:
            raise UserError(f"{type(self).__name__} has no option {unknown[0]!r} "
                            f"(options: {', '.join(sorted(names))})")
        return replace(self, **changes)


@dataclass(frozen=True)
class NewtonOptions(_Record):
    """Newton's tangent, stopping tests, step cutting and linear solver (the loop is
    :class:`fe2dem.newton.NewtonSolver`).

    Attributes
    ----------
    tangent : "material", "initial", "fd", ScaledTangent, callable or array
        The Jacobian's tangent (:mod:`fe2dem.tangent`).
    eps_f : float in (0, 1)
        Eq. 22 tolerance on ||R||/||R0|| (paper: 0.01).
    atol : float >= 0, optional
        Absolute floor on ||R||; default ``atol_rel`` times the norm of the internal
        force vector at the start of the step, reactions included (or of R0 if larger).
    atol_rel : float in [0, 1)
        See ``atol`` (1e-10: round-off for exact materials; a noisy DEM response may
        need e.g. 1e-6).
    max_iter : int >= 1
        Newton iterations per (sub-)increment, counted from the last iterate in which
        points of the material went over to other branches (its ``rearranged``: an
        avalanche spreading through the structure; a point does so at most once per
        attempt).
    max_cuts : int >= 0
        How often an increment may be halved before :class:`ConvergenceError`.
    divergence : float > 1
        ||R|| > divergence * ||R0|| counts as divergence (the increment is cut).
    stall_tol : float in (0, 1), optional
        Noise floor of a DEM response. A DEM RVE's stress is not a smooth function of
        its strain at the level of its grain rearrangements, so ||R|| can stall above
        ``eps_f * ||R0||``. With ``stall_tol`` set, an iterate is also accepted when
        ``||R|| <= stall_tol * ||R0||`` and the last ``stall_window`` iterations did not
        bring ||R|| 10 % below its previous best: the best iterate is then taken (the
        step's ``NewtonResult.stalled`` is True), or the last one if it passes too and
        the material cannot repeat the best one's update (``DEMMaterial(warm_start=
        True)``: its ``attempt_mark`` is None). None (default): Eq. 22 only.
    stall_window : int >= 1
        See ``stall_tol`` (default 2).
    stall_atol_rel : float in (0, 1), optional
        A force scale for the stall test: it also passes when the best ||R|| is below
        ``stall_atol_rel`` times the internal force norm of the start of the step (the
        scale of ``atol_rel``), whatever ||R0||. For steps whose R0 is itself at the
        DEM noise level (the hold phases of a thermal cycle), where no relative test can
        pass. Unlike an absolute floor (``atol_rel``), it accepts only once Newton has
        stopped making progress (docs/cases.md, granular column: an absolute floor of
        1e-2 left the corner displacement 0.17 mm off the converged one).
    stall_committed : bool
        Also let the stall test pass once the best ||R|| is no worse than the residual
        at which the committed state itself was accepted (the DEM noise floor measured
        by the last step). For runs whose steps' R0 falls below the DEM noise (the hold
        phases of many thermal cycles): a step that cannot improve on the committed
        state's equilibrium would otherwise be cut until it fails. Default False.
    noise_cut : float in (0, 1), optional
        The noise-floor test. A frictional DEM RVE near a critical state can jump to
        another equilibrium (an avalanche: the column's RVEs lose 3 kPa of their 20 kPa
        under a cooling of a few K) once its increment passes a threshold; no Newton
        iteration removes the residual this leaves, and no step cut either: it does not
        scale with the increment. With ``noise_cut`` set, an attempt that stagnates
        (``stagnation``) right after the attempt at twice its increment failed is
        accepted at its best iterate if that residual is within a factor
        ``1/noise_cut`` of the best of the failed attempt (halving the increment did not
        change it: the floor is measured, not guessed) and below ``noise_cap_rel``
        times the internal force norm; the floor so measured holds for the following
        sub-increments of the step. The step counts as stalled;
        ``NewtonResult.noise_floor`` is the largest residual so accepted. None
        (default): off.
    noise_cap_rel : float in (0, 1)
        See ``noise_cut`` (default 0.05).
    collapse_share : float in [0, 1)
        An iterate in which more than this share of all Gauss points went over to
        other branches (the material's ``rearranged``; at least one point) starts the
        stall and stagnation windows and the ``max_iter`` count again: a collapse
        under way, whose residual rises before it falls. Default 0.01: the single
        points that still jump now and then once Newton has settled on a plateau do
        not hold an attempt open. 0: any point.
    stagnation : int >= 2, optional
        End an attempt as failed (and cut the step) once this many iterations in a row
        brought ||R|| no lower than 90 % of its best before them, instead of running on
        to ``max_iter`` (default 8): a fixed tangent can fall into a two-state cycle of
        a frictional RVE's branches; the halved step converges. None: off. Like the
        stall window, it counts the iterates after the last one in which points went
        over to other branches (the material's ``rearranged``): while an avalanche
        spreads the residual rises, then falls once no point jumps (the paper's 5 beta0
        anisotropy column with RVE B: 494 -> 16 300 -> 10 N/m in one attempt).
    predictor : bool
        Materials with a ``predict`` method (``DEMMaterial``): the first iterate of
        every increment is the material's extrapolation through its committed tangent
        (no DEM run). R0 of Eq. 22 is then the predicted residual. Default True.
    acceleration : {None, "aitken", "anderson"}
        None: plain (modified) Newton. "aitken": each correction is scaled by Aitken's
        dynamic relaxation factor (a tangent that is too stiff). "anderson": Anderson
        mixing of the last ``anderson_depth`` corrections (the secant information of
        the iterates; a frictional RVE's kinked response). See ``fe2dem.newton``.
    anderson_depth : int >= 1
        See ``acceleration`` (default 2).
    unbound_fallback : bool
        A step that still fails after ``max_cuts`` cuts is tried again from where it
        stopped with the material's continuation unbounded (its ``unbound``:
        ``DEMMaterial(jump_reach=...)`` lifted, so jumped RVEs continue their trials
        however far an iterate moves them) and ``max_cuts`` more cuts, before the
        damper (``stabilize``) or a ConvergenceError; the bound is back for the next
        step (``NewtonResult.unbounded``). The bound keeps a constant-volume column from
        unjamming through an overshooting correction (docs/performance.md "Bounding the
        continuation"); without this fallback it also stopped the paper's column at 5
        beta0 (CSR) in its late heatings, which the unbounded continuation passes.
        Default True (a material without ``unbound``: nothing changes).
    stabilize : float > 0, optional
        A step that still fails after ``max_cuts`` cuts (and the unbounded fallback) is tried again from where it
        stopped with a viscous stress ``stabilize x D_q (eps - eps_n)`` beside the
        material's (``D_q`` the Newton tangent, ``eps_n`` the committed strain; and
        ``max_cuts`` more cuts): ``MechanicsProblem.set_stabilization``. For a structure
        that softens faster than its load can follow: the viscous stress carries what
        the material cannot, and the committed state is out of balance by its force,
        reported per step as ``NewtonResult.stabilization`` (its norm over the internal
        force norm). None (default): such a step fails with ConvergenceError.
    settle : int >= 0
        With ``stabilize``: a step that reached its end loads damped, its viscous force
        above 1e-3 of the internal force norm, takes up to this many more damped
        sub-increments at those loads (pseudo-transient continuation, Kelley & Keyes
        1998): the damper refers to the last commit, so each one moves the structure
        along the viscous flow toward an equilibrium, and the factor follows the
        out-of-balance force (switched evolution relaxation: ``s <- s f_k / f_{k-1}``,
        between 1e-3 and 1 times ``stabilize``; a failed sub-increment goes back to
        four times the factor, and to none once it fails at ``stabilize``). The step
        then ends in balance instead of handing the imbalance to the next one
        (``NewtonResult.settled``). Default 0: off.
    balance_initial_stress : bool
        Subtract the residual of the initial state (committed stress, loads at t0) from
        every later residual, so that an initial stress slightly out of balance with the
        boundary loads (DEM RVEs consolidated to about -sigma0 I) causes no spurious
        deformation. Default False: the first step equilibrates it.
    petsc_options : dict, optional
        Options of the linear solver (prefix ``fe2dem_mech_``).
    """

    tangent: object = "material"
    eps_f: float = 0.01
    atol: float | None = None
    atol_rel: float = 1e-10
    max_iter: int = 25
    max_cuts: int = 6
    divergence: float = 1e8
    stall_tol: float | None = None
    stall_window: int = 2
    stall_atol_rel: float | None = None
    stall_committed: bool = False
    noise_cut: float | None = None
    noise_cap_rel: float = 0.05
    collapse_share: float = 0.01
    stagnation: int | None = 8
    predictor: bool = True
    acceleration: str | None = None
    anderson_depth: int = 2
    unbound_fallback: bool = True
    stabilize: float | None = None
    settle: int = 0
    balance_initial_stress: bool = False
    petsc_options: dict | None = field(default=None, compare=False)

    def __post_init__(self):
        o = "NewtonOptions"
        if isinstance(self.tangent, str):
            _choice(o, "tangent", self.tangent, TANGENT_NAMES)
        _number(o, "eps_f", self.eps_f, 0.0, 1.0)
        _optional(_number, o, "atol", self.atol, 0.0, math.inf, False)
        _number(o, "atol_rel", self.atol_rel, 0.0, 1.0, False)
        _integer(o, "max_iter", self.max_iter, 1)
        _integer(o, "max_cuts", self.max_cuts, 0)
        _number(o, "divergence", self.divergence, 1.0)
        _optional(_number, o, "stall_tol", self.stall_tol, 0.0, 1.0)
        _integer(o, "stall_window", self.stall_window, 1)
        _optional(_number, o, "stall_atol_rel", self.stall_atol_rel, 0.0, 1.0)
        _flag(o, "stall_committed", self.stall_committed)
        _optional(_number, o, "noise_cut", self.noise_cut, 0.0, 1.0)
        _number(o, "noise_cap_rel", self.noise_cap_rel, 0.0, 1.0)
        _number(o, "collapse_share", self.collapse_share, 0.0, 1.0, False)
        _optional(_integer, o, "stagnation", self.stagnation, 2)
        _flag(o, "predictor", self.predictor)
        _choice(o, "acceleration", self.acceleration, ACCELERATIONS)
        _integer(o, "anderson_depth", self.anderson_depth, 1)
        _optional(_number, o, "stabilize", self.stabilize, 0.0)
        _integer(o, "settle", self.settle, 0)
        if self.settle and self.stabilize is None:
            raise UserError(f"{o}.settle = {self.settle} needs a damper: set stabilize "
                            "(a factor > 0) too, or settle = 0")
        _flag(o, "balance_initial_stress", self.balance_initial_stress)
        _petsc(o, self.petsc_options)


@dataclass(frozen=True)
class HeatOptions(_Record):
    """How the heat equation is solved (:class:`fe2dem.thermal.HeatProblem`).

    Attributes
    ----------
    mode : {"transient", "steady", "none"}, optional
        Default (None): "transient" if the scene has any thermal loading (thermal
        boundary conditions, a source or a non-uniform ``T_init``), else "none" (no
        heat solve).
    dt_policy : {"substep", "refuse", "ignore"}
        What a transient step above the critical step of Eq. 7 does: split into equal
        sub-steps below it, refuse (one line), or go ahead anyway.
    critical_factor : float > 0
        Eq. 7's adjustable factor b (default 1).
    max_substeps : int >= 1
        Cap on the sub-steps of one step under "substep" (default 10 000).
    petsc_options : dict, optional
        Options of the linear solver (prefix ``fe2dem_heat_``).
    """

    mode: str | None = None
    dt_policy: str = "substep"
    critical_factor: float = 1.0
    max_substeps: int = 10_000
    petsc_options: dict | None = field(default=None, compare=False)

    def __post_init__(self):
        o = "HeatOptions"
        _choice(o, "mode", self.mode, (None,) + HEAT_MODES)
        _choice(o, "dt_policy", self.dt_policy, DT_POLICIES)
        _number(o, "critical_factor", self.critical_factor, 0.0)
        _integer(o, "max_substeps", self.max_substeps, 1)
        _petsc(o, self.petsc_options)


@dataclass(frozen=True)
class TimeStepping(_Record):
    """The scene's time steps and how it reports them.

    Attributes
    ----------
    dt : float > 0
        Time step [s] of :meth:`Scene.step` (one call may pass another).
    n_steps : int >= 0
        Default number of steps of :meth:`Scene.run`.
    t0 : float
        Start time (the loads of the initial state are evaluated at it).
    output_every : int >= 1
        Write the scene's output every this many steps (and the initial state).
    verbose : bool
        Print one progress line per step on rank 0.
    """

    dt: float = 1.0
    n_steps: int = 1
    t0: float = 0.0
    output_every: int = 1
    verbose: bool = True

    def __post_init__(self):
        o = "TimeStepping"
        _number(o, "dt", self.dt, 0.0)
        _integer(o, "n_steps", self.n_steps, 0)
        _number(o, "t0", self.t0, -math.inf)
        _integer(o, "output_every", self.output_every, 1)
        _flag(o, "verbose", self.verbose)


__all__ = ["NewtonOptions", "HeatOptions", "TimeStepping"]
