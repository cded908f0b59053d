"""Heat conduction: backward Euler transient (paper Eqs. 4-6, 21a-b) and steady state.

Weak form (Eq. 6), for all w vanishing on the Dirichlet boundary::

    ∫ grad(w) . k grad(T) dx + ∫ w (rho c / dt) T dx
        = ∫ w (Q + (rho c / dt) T_n) dx - ∫ w q_bar ds

with the conductivity ``k`` (2x2) and the heat capacity ``rho c`` taken from quadrature
Functions (the Gauss-point response of the material). The steady problem drops both
``rho c / dt`` terms. The critical step of Eq. 7, ``dt_m = l_e^2 rho c / (b k)``, is
checked before every transient step (see :class:`HeatProblem`).
"""

from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np
import ufl
from dolfinx import fem
from dolfinx.fem import petsc as fpetsc
from mpi4py import MPI
from petsc4py import PETSc

from . import bcs as _bcs
from ._petsc import direct_solver
from .scene_options import HeatOptions
from .spaces import Spaces, get_values, set_values


class HeatProblem:
    """Transient or steady heat conduction on ``spaces.W``.

    Parameters
    ----------
    spaces : Spaces
    facet_tags : dolfinx.mesh.MeshTags
    bcs : sequence of :class:`~fe2dem.bcs.Temperature`,
        :class:`~fe2dem.bcs.TemperatureField`, :class:`~fe2dem.bcs.HeatFlux`
        Values may be callables of time (e.g. a square wave).
    source : float, callable(t) or UFL expression, optional
        Volumetric heat source Q [W/m^3].
    T_init : float or callable(x) -> (n,) array
        Initial temperature field.
    conductivity : float, (d, d) or (n_points, d, d) array
        Initial conductivity [W/(m K)] (replace with :meth:`set_material`).
    heat_capacity : float or (n_points,) array
        Initial volumetric heat capacity rho c [J/(m^3 K)].
    options : :class:`~fe2dem.scene_options.HeatOptions`, optional
        ``dt_policy``: what :meth:`advance` does with a step above the Eq. 7 limit
        (split it into equal sub-steps below the limit, raise ValueError, or take it
        anyway); ``critical_factor``: Eq. 7's b; ``max_substeps``: cap on the sub-steps
        of one step (a step that would need more raises ValueError naming the critical
        step, instead of running for hours; steps of 100 sub-steps or more print their
        progress, rank 0, every tenth); ``petsc_options``: the linear solver's (prefix
        ``fe2dem_heat_``). ``mode`` is the Scene's business.

    Attributes
    ----------
    t : float
        Time the heat solver has reached (its own sub-step clock; the Scene resets it
        to the scene's clock when a step fails).
    """

    def __init__(self, spaces: Spaces, facet_tags, bcs: Sequence = (), source=None,
                 T_init: float | Callable = 0.0, conductivity=1.0, heat_capacity=1.0,
                 options: HeatOptions | None = None):
        options = HeatOptions() if options is None else options
        self.max_substeps = int(options.max_substeps)
        self.spaces, self.policy = spaces, options.dt_policy
        self.b = float(options.critical_factor)
        mesh, W = spaces.mesh, spaces.W
        comm = mesh.comm
        dirichlet_types = (_bcs.Temperature, _bcs.TemperatureField)
        self.temperature_bcs = [c for c in bcs if isinstance(c, dirichlet_types)]
        self.flux_bcs = [c for c in bcs if isinstance(c, _bcs.HeatFlux)]
        unknown = [c for c in bcs if not isinstance(c, dirichlet_types + (_bcs.HeatFlux,))]
        if unknown:
            raise TypeError(f"not a thermal boundary condition: {unknown}")
        _bcs.check_tags(facet_tags, [c.tag for c in bcs], comm, "thermal boundary condition")

        self.T = fem.Function(W, name="T")
        self.T_n = fem.Function(W, name="T_n")
        self._interpolate(self.T_n, T_init)
        self.T.x.array[:] = self.T_n.x.array
        self.t = 0.0

        d = spaces.dim
        self.conductivity = spaces.quadrature_function((d, d), "conductivity")
        self.heat_capacity = spaces.quadrature_function((), "heat_capacity")
        self._version = 0
        self.set_material(conductivity, heat_capacity)

        # Dirichlet data: one Function per condition, scaled copies of "1" interpolated
        # into W (serendipity dofs are not point values; Constants are refused there).
        self._one = fem.Function(W)
        self._one.interpolate(lambda x: np.ones(x.shape[1]))
        fdim = mesh.topology.dim - 1
        self._dirichlet = []
        for c in self.temperature_bcs:
            g = fem.Function(W)
            dofs = fem.locate_dofs_topological(W, fdim, facet_tags.find(c.tag))
            self._dirichlet.append((c, g, fem.dirichletbc(g, dofs)))
        self.dirichlet_bcs = [bc for _, _, bc in self._dirichlet]

        # Forms (Eq. 6 / 21a-b)
        T, w = ufl.TrialFunction(W), ufl.TestFunction(W)
        dx = spaces.dx
        ds = ufl.Measure("ds", domain=mesh, subdomain_data=facet_tags)
        self.dt = fem.Constant(mesh, 1.0)
        self._flux = [(c, fem.Constant(mesh, 0.0)) for c in self.flux_bcs]
        if source is None:
            self._source, Q = None, fem.Constant(mesh, 0.0)
        elif isinstance(source, ufl.core.expr.Expr):
            self._source, Q = None, source
        else:
            Q = fem.Constant(mesh, 0.0)
            self._source = (source, Q)
        k, rc = self.conductivity, self.heat_capacity
        a_steady = ufl.inner(ufl.dot(k, ufl.grad(T)), ufl.grad(w)) * dx
        L_steady = Q * w * dx
        for c, q in self._flux:
            L_steady -= q * w * ds(c.tag)
        self._a = {"steady": fem.form(a_steady),
                   "transient": fem.form(a_steady + rc / self.dt * T * w * dx)}
        self._L = {"steady": fem.form(L_steady),
                   "transient": fem.form(L_steady + rc / self.dt * self.T_n * w * dx)}
        self._A = None
        self._key = None
        self._b = fpetsc.create_vector(self._L["steady"])
        self.ksp = direct_solver(comm, "fe2dem_heat_", options.petsc_options)
        self._T_gauss = spaces.expression(self.T)
        self.n_assemblies = 0       # matrix assemblies so far (reuse is tested)

    # -- material ------------------------------------------------------------------
    def set_material(self, conductivity, heat_capacity) -> None:
        """Set k (n_points, d, d) [or (d, d) / scalar] and rho c (n_points,) [or scalar]
        at the Gauss points; the matrix is re-assembled only if they changed."""
        n, d = self.spaces.n_points, self.spaces.dim
        k = np.asarray(conductivity, dtype=float)
        if k.ndim == 0:
            k = k * np.eye(d)
        if k.shape[-2:] != (d, d):
            raise ValueError(f"conductivity must be ({d}, {d}) per Gauss point on a {d}D "
                             f"mesh, got shape {k.shape}")
        k = np.broadcast_to(k, (n, d, d))
        rc = np.broadcast_to(np.asarray(heat_capacity, dtype=float), (n,))
        finite = bool(np.all(np.isfinite(k)) and np.all(np.isfinite(rc)))
        if not self.spaces.mesh.comm.allreduce(finite, op=MPI.LAND):
            raise ValueError("conductivity / heat capacity contain NaN or inf")
        old_k, old_rc = get_values(self.spaces, self.conductivity), get_values(
            self.spaces, self.heat_capacity)
        same = bool(np.array_equal(old_k, k) and np.array_equal(old_rc, rc))
        # collective decision: re-assembly is collective
        same = self.spaces.mesh.comm.allreduce(same, op=MPI.LAND)
        if self._version and same:
            return
        set_values(self.spaces, self.conductivity, k)
        set_values(self.spaces, self.heat_capacity, rc)
        self._version += 1

    def critical_time_step(self) -> float:
        """Eq. 7: dt_m = l_e^2 rho c / (b k), l_e the minimum edge length, k the mean of
        the diagonal of k_ij; the most restrictive Gauss point of the mesh is used."""
        s = self.spaces
        k = get_values(s, self.conductivity)
        k_mean = np.trace(k, axis1=1, axis2=2) / s.dim
        rc = get_values(s, self.heat_capacity)
        with np.errstate(divide="ignore"):
            ratio = np.where(k_mean > 0, rc / np.where(k_mean > 0, k_mean, 1.0), np.inf)
        rmin = s.mesh.comm.allreduce(float(ratio.min()) if ratio.size else np.inf, op=MPI.MIN)
        return s.min_edge_length() ** 2 * rmin / self.b

    # -- solving -------------------------------------------------------------------
    def substeps(self, dt: float) -> int:
        """Sub-steps that :meth:`advance` takes for a step ``dt`` under the current
        material (Eq. 7 and ``policy``); raises ValueError if the step is refused
        (``policy="refuse"``) or would need more than ``max_substeps``."""
        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f"time step must be positive and finite, got {dt}")
        dt_m = self.critical_time_step()
        if dt <= dt_m * (1 + 1e-9) or self.policy == "ignore":
            return 1
        if self.policy == "refuse":
            raise ValueError(
                f"time step {dt:g} s exceeds the critical step of Eq. 7, "
                f"dt_m = l_e^2 rho c/(b k) = {dt_m:g} s; use a smaller step, "
                f"HeatOptions(dt_policy='substep') or dt_policy='ignore'")
        n_sub = math.ceil(dt / (dt_m * (1 + 1e-9)))
        if n_sub > self.max_substeps:
            raise ValueError(
                f"time step {dt:g} s would need {n_sub} sub-steps of the critical step of "
                f"Eq. 7, dt_m = l_e^2 rho c/(b k) = {dt_m:.3g} s (cap: max_substeps = "
                f"{self.max_substeps}); use a time step <= {self.max_substeps * dt_m:.3g} s, "
                "a coarser mesh or HeatOptions(dt_policy='ignore')")
        return n_sub

    def advance(self, dt: float) -> int:
        """Backward Euler step(s) from ``self.t`` to ``self.t + dt``; returns the number
        of sub-steps taken (see ``policy`` and ``max_substeps``)."""
        n_sub = self.substeps(dt)
        t0 = self.t
        talk = n_sub >= 100 and self.spaces.mesh.comm.rank == 0
        for i in range(n_sub):
            t_new = t0 + dt * (i + 1) / n_sub
            self._solve("transient", dt / n_sub, t_new)
            self.T_n.x.array[:] = self.T.x.array
            if talk and (i + 1) % max(1, n_sub // 10) == 0:
                print(f"heat: sub-step {i + 1}/{n_sub} (Eq. 7)", flush=True)
        return n_sub

    def solve_steady(self, t: float | None = None) -> None:
        """Steady state with the boundary data at time ``t`` (default: current time)."""
        t = self.t if t is None else t
        self._solve("steady", None, t)
        self.T_n.x.array[:] = self.T.x.array

    def _solve(self, mode: str, dt: float | None, t: float) -> None:
        for c, g, _ in self._dirichlet:
            if isinstance(c, _bcs.TemperatureField):
                _bcs.interpolate_field(g, c, t, "temperature")
            else:
                v = _bcs.evaluate(c.value, t, f"temperature on tag {c.tag}")
                g.x.array[:] = v * self._one.x.array
        for c, q in self._flux:
            q.value = _bcs.evaluate(c.value, t, f"heat flux on tag {c.tag}")
        if self._source is not None:
            f, Q = self._source
            Q.value = _bcs.evaluate(f, t, "heat source")
        if dt is not None:
            self.dt.value = dt
        key = (mode, dt, self._version)
        if key != self._key:
            if self._A is not None:
                self._A.destroy()
            self._A = fpetsc.assemble_matrix(self._a[mode], bcs=self.dirichlet_bcs)
            self._A.assemble()
            self.ksp.setOperators(self._A)
            self._key = key
            self.n_assemblies += 1
        b = self._b
        with b.localForm() as loc:
            loc.set(0.0)
        fpetsc.assemble_vector(b, self._L[mode])
        fpetsc.apply_lifting(b, [self._a[mode]], bcs=[self.dirichlet_bcs])
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        fpetsc.set_bc(b, self.dirichlet_bcs)
        self.ksp.solve(b, self.T.x.petsc_vec)
        if self.ksp.getConvergedReason() < 0:
            raise RuntimeError(f"heat solve failed (KSP reason {self.ksp.getConvergedReason()})")
        self.T.x.scatter_forward()
        if not np.all(np.isfinite(self.T.x.array)):
            raise FloatingPointError("heat solve produced non-finite temperatures")
        self.t = t

    def temperature_at_gauss_points(self) -> np.ndarray:
        """Current temperature at the owned Gauss points, (n_points,)."""
        return self._T_gauss()

    # -- helpers -------------------------------------------------------------------
    @staticmethod
    def _interpolate(f: fem.Function, value) -> None:
        if callable(value):
            f.interpolate(value)
        else:
            v = float(value)
            f.interpolate(lambda x: np.full(x.shape[1], v))
