"""Boundary conditions and loads, described by boundary tag; values may depend on time.

A value is a number (or a d-vector for tractions / full displacements) or a callable
``f(t)`` returning one. Every value is checked when evaluated: a NaN or infinite load is
refused with a :class:`ValueError` naming the boundary and the time.

Thermal: :class:`Temperature` (Dirichlet, uniform along the boundary),
:class:`TemperatureField` (a field ``f(x, t)``), :class:`HeatFlux` (outward normal flux
``q . n`` [W/m^2], Eq. 6's ``q_bar``). Mechanical: :class:`Displacement` (all or one
component, e.g. rollers, uniform along the boundary), :class:`DisplacementField` (a field
``f(x, t)``), :class:`Traction` [Pa] and :class:`Pressure` (normal traction
``-p n`` [Pa], i.e. a constant confining stress ``p``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Union

import numpy as np
from mpi4py import MPI

Value = Union[float, np.ndarray, Callable[[float], object]]


def evaluate(value: Value, t: float, what: str, shape: tuple = ()) -> np.ndarray:
    """Value at time ``t`` as a float array of ``shape``; refuse NaN/inf clearly."""
    v = value(t) if callable(value) else value
    v = np.asarray(v, dtype=float)
    if v.shape != shape:
        try:
            v = np.broadcast_to(v, shape).copy()
        except ValueError:
            raise ValueError(f"{what}: expected a value of shape {shape}, got {v.shape}") from None
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{what}: value at t = {t:g} is not finite ({v})")
    return v


@dataclass
class Temperature:
    """Prescribed temperature on facets ``tag``."""
    tag: int
    value: Value


@dataclass
class TemperatureField:
    """Prescribed temperature field on facets ``tag``: ``function(x, t)`` takes the
    points x (3, m) and returns the values (m,)."""
    tag: int
    function: Callable


@dataclass
class HeatFlux:
    """Prescribed outward heat flux q.n [W/m^2] on facets ``tag`` (positive = leaving)."""
    tag: int
    value: Value


@dataclass
class Displacement:
    """Prescribed displacement on facets ``tag``: component 0 (x), 1 (y) or 2 (z, 3D) with
    a scalar value, or all (``component=None``) with a d-vector value."""
    tag: int
    value: Value = 0.0
    component: int | None = None


@dataclass
class DisplacementField:
    """Prescribed displacement field on facets ``tag``: ``function(x, t)`` takes the
    points x (3, m) and returns the values (2, m) (both components)."""
    tag: int
    function: Callable


def Roller(tag: int, component: int) -> Displacement:
    """Zero displacement of one component (0: x, 1: y, 2: z) on facets ``tag``."""
    return Displacement(tag, 0.0, component)


@dataclass
class Traction:
    """Prescribed traction vector t = sigma.n [Pa] on facets ``tag``."""
    tag: int
    value: Value


@dataclass
class Pressure:
    """Normal pressure p [Pa] on facets ``tag``: traction -p n (p > 0 compresses)."""
    tag: int
    value: Value


def square_wave(t_heat: float, t_cool: float, high: float, low: float = 0.0,
                t0: float = 0.0) -> Callable[[float], float]:
    """Square wave of the column cases (paper Fig. 12c): ``high`` for
    ``t0 < t <= t0 + t_heat``, then ``low`` for ``t_cool``, repeated. Intervals are
    closed at their end, so a backward Euler step ending at ``t0 + t_heat`` still heats."""
    period = t_heat + t_cool
    eps = 1e-9 * period

    def value(t: float) -> float:
        phase = (t - t0 - eps) % period
        return float(high if phase < t_heat else low)
    return value


def check_tags(facet_tags, tags, comm: MPI.Comm, what: str = "boundary condition") -> None:
    """Raise ValueError if any of ``tags`` is absent from ``facet_tags`` on all processes."""
    local = set(np.unique(facet_tags.values).tolist()) if facet_tags is not None else set()
    present = set().union(*comm.allgather(local))
    missing = sorted(set(int(t) for t in tags) - present)
    if missing:
        raise ValueError(f"{what}: facet tag(s) {missing} not found in the mesh "
                         f"(tags present: {sorted(present)})")


def interpolate_field(g, condition, t: float, what: str) -> None:
    """Interpolate ``condition.function(x, t)`` (a ``*Field`` condition) into the
    Function ``g``, refusing non-finite values (collective)."""
    g.interpolate(lambda x: condition.function(x, t))
    finite = bool(np.all(np.isfinite(g.x.array)))
    if not g.function_space.mesh.comm.allreduce(finite, op=MPI.LAND):
        raise ValueError(f"{what} field on tag {condition.tag}: value at t = {t:g} "
                         "is not finite")
