"""The one door between the macro and the micro scale: a Gauss-point material.

A Gauss-point material serves *all* Gauss points a process owns, as arrays. The macro
solvers of :mod:`fe2dem` only ever talk to a material through this door, so the DEM RVE
batch (:class:`fe2dem.dem_material.DEMMaterial`), the analytical thermo-elastic law
(:class:`fe2dem.elastic.ThermoElastic`) and any user object with the same methods are
interchangeable.

The door has two parts:

* :class:`GaussPointMaterial`, what every material must offer: ``n_points``,
  ``committed()``, ``update(grad_du, temperature)``, ``commit()``, ``outputs()``;
* :class:`OptionalMaterialMethods`, what the solvers use *if it is there*, each with
  what it is for and what happens without it (``allocate``, ``discard``, ``predict``,
  ``attempt_mark``/``rewind``, ``trial_snapshot``/``restore_trial``, ``rearranged``,
  ``unbound``, ``state``/``set_state``, ``save``/``load``, ``snapshot``/``restore``). The solvers
  look these up only through :func:`optional_method`, which refuses any other name, so
  this list is the whole of what they may call.

:class:`TrialCommitMaterial` is a small base class that keeps a committed and a trial
state (dicts of arrays) and provides ``committed``/``update``/``commit``/``discard``/
``state``/``set_state`` from two methods of the law: ``trial_state`` and ``response``.

Conventions
-----------
* Continuum mechanics: tension positive.
* ``grad_du`` is the displacement-gradient increment since the last commit; its
  symmetric part is the strain increment, its skew part the rigid rotation.
* Tangents are in Mandel notation (:mod:`dem_kernel.mandel`, re-exported here),
  components ordered (xx, yy, xy) with a factor sqrt(2) on the shear terms.
* Trial/commit: :meth:`GaussPointMaterial.update` always starts from the state of the
  last :meth:`GaussPointMaterial.commit`, however often it is called (Newton
  iterations); only ``commit`` makes a trial state permanent.
* Thermal fields are optional: a purely mechanical material returns
  ``conductivity=None`` and ``heat_capacity=None``; a scene with such a material refuses
  thermal loading (one line) and solves no heat equation.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from dem_kernel.mandel import (MANDEL_INDEX, MANDEL_SIZE, SQRT2,  # noqa: F401
                               mandel_to_stress, stress_to_mandel, tangent_to_mandel,
                               tensor_to_mandel)


@dataclass
class MaterialResponse:
    """Homogenised response at ``n`` Gauss points.

    Attributes
    ----------
    stress : (n, d, d) ndarray
        Cauchy stress [Pa], tension positive (may be slightly non-symmetric for DEM:
        the macro solver uses its symmetric part).
    tangent : (n, m, m) ndarray
        Consistent (or user-chosen) tangent in Mandel form [Pa] (m = 3 in 2D, 6 in 3D).
    conductivity : (n, d, d) ndarray or None
        Thermal conductivity tensor [W/(m K)]; None for a mechanical-only material.
    heat_capacity : (n,) ndarray or None
        Volumetric heat capacity rho*c [J/(m^3 K)]; None for a mechanical-only material.
    """

    stress: np.ndarray
    tangent: np.ndarray
    conductivity: np.ndarray | None = None
    heat_capacity: np.ndarray | None = None

    @property
    def thermal(self) -> bool:
        """True if the response has conductivity and heat capacity."""
        return self.conductivity is not None and self.heat_capacity is not None

    def copy(self) -> "MaterialResponse":
        c = lambda a: None if a is None else a.copy()      # noqa: E731
        return MaterialResponse(self.stress.copy(), self.tangent.copy(),
                                c(self.conductivity), c(self.heat_capacity))


@runtime_checkable
class GaussPointMaterial(Protocol):
    """What the macro solvers need from every material (see module docstring)."""

    n_points: int

    def committed(self) -> MaterialResponse:
        """Response of the last committed state (the initial stress, the conductivity
        of the next heat solve, the tangent of the predictor)."""

    def update(self, grad_du: np.ndarray, temperature: np.ndarray) -> MaterialResponse:
        """Trial response for ``grad_du`` (n, d, d) and ``temperature`` (n,) applied to
        the committed state. A material may take further keyword arguments of its own;
        the solvers pass only these two."""

    def commit(self) -> None:
        """Accept the last trial state (nothing to do if there was no update)."""

    def outputs(self) -> dict[str, np.ndarray]:
        """Named per-point fields of the committed state, e.g. ``void_ratio`` (n,)."""


class OptionalMaterialMethods(Protocol):
    """Methods the solvers call if a material has them (none is required)."""

    def allocate(self, n_points: int) -> None:
        """Size the material for ``n_points`` Gauss points. The Scene calls it when
        ``n_points`` is None. Without it the material must be built with its size."""

    def discard(self) -> None:
        """Forget any trial state. Newton calls it before every attempt, so that each
        starts from the committed state even if the material keeps trial data to make
        later updates cheaper (``DEMMaterial(warm_start=True)``). Without it, nothing."""

    def predict(self, grad_du: np.ndarray, temperature: np.ndarray,
                tangent: np.ndarray) -> MaterialResponse:
        """A cheap extrapolation of the response through ``tangent`` (n, 3, 3), nothing
        to commit: with ``NewtonOptions(predictor=True)`` the first iterate of every
        increment. Without it, the first iterate is an ``update``."""

    def attempt_mark(self) -> object:
        """What an ``update`` depends on besides its inputs within one Newton attempt
        (``DEMMaterial``: the Gauss points that ran DEM so far). Newton takes a mark
        before every update and, when its stall test goes back to the attempt's best
        iterate, calls :meth:`rewind` with that iterate's mark first, so the update it
        commits is the one it measured. Without it,
        the update is taken as is. None: no update can repeat this one (it continues
        an earlier trial: ``DEMMaterial(warm_start=True)``); the stall test then ends
        at the last iterate if that one passes it."""

    def rewind(self, mark: object) -> None:
        """Back to an :meth:`attempt_mark` of the current attempt."""

    def trial_snapshot(self) -> object:
        """An in-memory copy of the trial of the last ``update`` (None: nothing to
        copy). Newton takes one at each new best iterate that no later update can repeat
        (its :meth:`attempt_mark` was None): when its stall test goes back to that
        iterate, :meth:`restore_trial` puts the trial back instead of an update that
        would continue the last one (``DEMMaterial`` with ``jump_tol`` or
        ``warm_start``). Without it, such an attempt ends at its last iterate if that
        passes the stall test, and fails otherwise."""

    def restore_trial(self, snapshot: object) -> bool:
        """Make a :meth:`trial_snapshot` of the current attempt the trial again, bit for
        bit (the next ``commit`` commits it); False if it cannot (the material changed
        its layout since), and the solver updates again instead."""

    def rearranged(self) -> int:
        """How many of this process's points went over to another equilibrium branch
        in the last ``update`` (an avalanche: ``DEMMaterial(jump_tol=...)`` marks them
        jumped). After an iterate in which any point on any process did, Newton starts
        its stall and stagnation windows and its ``max_iter`` count again: the residual
        then measures a collapse still spreading through the structure (it rises for
        some iterations and falls once no point jumps any more), not a stalled
        iteration. Without it, the windows run from the attempt's first iterate."""

    def unbound(self, on: bool) -> bool:
        """Lift (``on``) or restore the bound on how far an iterate may carry a point
        that went over to another branch (``DEMMaterial(jump_reach=...)``); True if
        that changes the updates. ``NewtonOptions(unbound_fallback=True)`` lifts it for
        the rest of a step that failed with it, and restores it at the step's end.
        Without it, no such fallback."""

    def state(self) -> dict[str, np.ndarray]:
        """The committed state as named arrays (copies): checkpoints
        (:mod:`fe2dem.checkpoint`), and the roll-back of a failed step if there is no
        ``snapshot``. Without it a scene cannot be checkpointed, and a failed step that
        committed sub-increments marks the scene broken."""

    def set_state(self, state: dict[str, np.ndarray]) -> None:
        """Return to a state given by :meth:`state` (the trial is forgotten)."""

    def save(self, path) -> None:
        """Write the part of the committed state that does not travel as
        :meth:`state` arrays (DEM RVEs: positions, contacts, spring histories) to the
        file ``path``. A checkpoint calls it after :meth:`state`; without it, nothing."""

    def load(self, path) -> None:
        """Read what :meth:`save` wrote; a restart calls it before :meth:`set_state`."""

    def snapshot(self) -> object:
        """An in-memory copy of the whole committed state (faster than state/save):
        taken before the first committed sub-increment of a step that may fail."""

    def restore(self, snapshot: object) -> None:
        """Return to a :meth:`snapshot`, bit for bit (a failed step is undone)."""

    def use_timers(self, timers) -> None:
        """Time the material's own work (DEM, homogenisation, tangents) with ``timers``
        (a :class:`fe2dem.timing.Timers`; the Scene hands over its own)."""

    def memory_bytes(self) -> int:
        """Bytes of the material's state arrays (the DEM state of the run's memory
        breakdown, :mod:`fe2dem.timing`)."""


#: every optional method of the door
OPTIONAL_METHODS = ("allocate", "discard", "predict", "attempt_mark", "rewind",
                    "trial_snapshot", "restore_trial", "rearranged", "state",
                    "set_state", "save", "load", "snapshot", "restore", "use_timers",
                    "memory_bytes", "unbound")


def optional_method(material, name: str):
    """The bound optional method ``name`` of ``material``, or None if it has none.

    Raises
    ------
    KeyError
        If ``name`` is not one of :data:`OPTIONAL_METHODS` (a solver bug: the door
        would no longer list what the solvers call).
    """
    if name not in OPTIONAL_METHODS:
        raise KeyError(f"{name!r} is not an optional method of the material door "
                       f"({', '.join(OPTIONAL_METHODS)})")
    method = getattr(material, name, None)
    return method if callable(method) else None


class TrialCommitMaterial:
    """Trial/commit bookkeeping for a material whose state is a few arrays per point.

    A subclass implements the law:

    * ``trial_state(committed, grad_du, temperature) -> dict``: the state after
      ``grad_du`` (n, d, d) and ``temperature`` (n,) applied to ``committed`` (a dict
      of arrays; not to be modified);
    * ``response(state) -> MaterialResponse``;

    and calls :meth:`start` with its initial state (e.g. in ``allocate``). This class
    then is the whole door's trial/commit part: ``committed``, ``update``, ``commit``,
    ``discard``, and ``state``/``set_state`` for checkpoints and roll-back.
    """

    n_points: int | None = None
    committed_state: dict | None = None
    trial_state_: dict | None = None

    def start(self, state: dict) -> None:
        """Commit ``state`` (arrays with ``n_points`` rows) as the initial state."""
        self.committed_state = {k: np.array(v, dtype=float, copy=True)
                                for k, v in state.items()}
        self.n_points = len(next(iter(self.committed_state.values())))
        self.trial_state_ = None

    def committed(self) -> MaterialResponse:
        self._require()
        return self.response(self.committed_state)

    def update(self, grad_du, temperature, active=None) -> MaterialResponse:
        """Trial response from the committed state (``active`` is ignored: every point
        is computed)."""
        self._require()
        n = self.n_points
        grad_du = np.asarray(grad_du, dtype=float)
        d = getattr(self, "dim", 2)
        if grad_du.size != n * d * d:
            raise ValueError(f"{type(self).__name__} is a {d}D material: grad_du must be "
                             f"(n, {d}, {d}), got {grad_du.shape}")
        grad_du = grad_du.reshape(n, d, d)
        T = np.array(temperature, dtype=float).reshape(n)
        self.trial_state_ = self.trial_state(self.committed_state, grad_du, T)
        return self.response(self.trial_state_)

    def commit(self) -> None:
        if self.trial_state_ is not None:
            self.committed_state, self.trial_state_ = self.trial_state_, None

    def discard(self) -> None:
        self.trial_state_ = None

    def state(self) -> dict[str, np.ndarray]:
        """Copies of the committed state's arrays."""
        self._require()
        return {k: v.copy() for k, v in self.committed_state.items()}

    def set_state(self, state: dict) -> None:
        """Return to ``state`` (from :meth:`state`); refuses another number of points."""
        self._require()
        for k, v in self.committed_state.items():
            if np.shape(state[k]) != v.shape:
                raise ValueError(f"checkpoint holds {np.shape(state[k])[0]} Gauss points, "
                                 f"this material {self.n_points}")
        self.committed_state = {k: np.array(state[k], dtype=float, copy=True)
                                for k in self.committed_state}
        self.trial_state_ = None

    def _require(self) -> None:
        if self.committed_state is None:
            raise RuntimeError(f"{type(self).__name__}: call allocate(n_points) "
                               "(the Scene does it)")
