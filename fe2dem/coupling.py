"""The staggered thermo-mechanical scheme of the paper (§2.3.3, steps 1-7) as a Scene.

Per time step ``t -> t + dt``:

1. conductivity k and heat capacity rho c at the Gauss points from the material's
   committed response (the matrix of Eq. 21a is re-assembled only if they changed);
2. heat solve (backward Euler, Eq. 20a; or steady) -> T^{n+1}; skipped when the scene has
   no thermal loading;
3. T^{n+1} at the Gauss points (an Expression, no projection);
4. Newton on the mechanics (Eq. 20b): every iteration applies the whole increment
   grad(u_k - u_n) and T^{n+1} to the committed material state, until Eq. 22 holds;
5. commit the material and the displacement; output; progress line (rank 0).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from . import bcs as _bcs
from . import timing
from .io import Output
from .errors import UserError
from .material import optional_method
from .mechanics import MechanicsProblem
from .newton import NewtonResult
from .scene_options import HeatOptions, NewtonOptions, TimeStepping
from .spaces import Spaces
from .thermal import HeatProblem


@dataclass
class StepInfo:
    """What one step did: its index and end time, heat sub-steps, Newton outcome and
    wall time [s]."""
    step: int
    t: float
    heat_substeps: int
    newton: NewtonResult
    wall: float = 0.0

    def line(self) -> str:
        r = self.newton.residuals
        r0 = r[0] if r else 0.0
        rel = r[-1] / r0 if r and r0 > 0 else 0.0
        return (f"step {self.step:5d}  t = {self.t:.6g}  heat sub-steps {self.heat_substeps}"
                f"  Newton its {self.newton.iterations:2d}  cuts {self.newton.cuts}"
                f"  |R0| = {r0:.3e}  |R|/|R0| = {rel:.2e}"
                f"{' (stalled)' if self.newton.stalled else ''}"
                f"{f' (noise floor {self.newton.noise_floor:.3g})' if self.newton.noise_floor else ''}"
                f"{f' (stabilized {self.newton.stabilization:.2g})' if self.newton.stabilized else ''}"
                f"  {self.wall:.2f} s")


class Scene:
    """Mesh, boundary conditions, loads, material, time stepping and outputs of one run.

    Parameters
    ----------
    mesh : dolfinx Mesh or :class:`~fe2dem.spaces.Spaces`
        A mesh (the spaces are then ``Spaces(mesh)``: serendipity degree 2) or spaces
        built on it, e.g. ``Spaces(mesh, "Lagrange", 1)``.
    facet_tags : dolfinx MeshTags
    material : GaussPointMaterial or callable(spaces) -> GaussPointMaterial
        A factory is called with the scene's :class:`~fe2dem.spaces.Spaces` (so a DEM
        batch can be sized with ``spaces.n_points`` and placed at
        ``spaces.gauss_points()``). If ``n_points`` is None and the material has
        ``allocate(n)``, the scene allocates it. A mechanical-only material (no
        conductivity or heat capacity, :mod:`fe2dem.material`) is refused with thermal
        loading.
    thermal_bcs : Temperature / HeatFlux conditions
    mechanical_bcs : Displacement / Traction / Pressure conditions
    body_force : 2-vector or callable(t), optional
    heat_source : float, callable(t) or UFL expression, optional
    T_init : float or callable(x)
        Initial temperature field (the material's own reference temperature is that of
        zero thermal strain; a T_init different from it is applied in the first step).
    stepping : :class:`~fe2dem.scene_options.TimeStepping`, optional
        dt, default number of steps of :meth:`run`, start time, output interval and
        progress lines.
    newton : :class:`~fe2dem.scene_options.NewtonOptions`, optional
        Tangent, Newton's stopping tests, step cutting, linear solver.
    heat_options : :class:`~fe2dem.scene_options.HeatOptions`, optional
        Heat mode ("transient", "steady", "none"; default: transient if there is any
        thermal loading), Eq. 7 policy and factor b, sub-step cap, linear solver.
    output : path (without extension) or :class:`fe2dem.io.Output`, optional
    """

    def __init__(self, mesh, facet_tags, material, *, thermal_bcs: Sequence = (),
                 mechanical_bcs: Sequence = (), body_force=None, heat_source=None,
                 T_init=0.0, stepping: TimeStepping | None = None,
                 newton: NewtonOptions | None = None,
                 heat_options: HeatOptions | None = None, output=None):
        stepping = _option(stepping, TimeStepping, "stepping")
        newton = _option(newton, NewtonOptions, "newton")
        heat_options = _option(heat_options, HeatOptions, "heat_options")
        self.timers = timing.RUN        # the run's breakdown (fe2dem.timing)
        self.timers.note_baseline(timing.material_bytes(material))  # before the scene
        self.spaces = mesh if isinstance(mesh, Spaces) else Spaces(mesh)
        comm = self.comm = self.spaces.mesh.comm
        _bcs.check_tags(facet_tags, [c.tag for c in list(thermal_bcs) + list(mechanical_bcs)],
                        comm, "scene boundary condition")
        self.material = _make_material(material, self.spaces)
        # an insulated body with a non-uniform initial field still conducts
        thermal_loading = bool(thermal_bcs) or heat_source is not None or callable(T_init)
        self.heat_mode = heat_options.mode or ("transient" if thermal_loading else "none")
        resp = self.material.committed()
        _check_thermal(resp, self.heat_mode, self.material)
        k, rc = (resp.conductivity, resp.heat_capacity) if _thermal(resp) else (1.0, 1.0)
        self.heat = HeatProblem(self.spaces, facet_tags, thermal_bcs, source=heat_source,
                                T_init=T_init, conductivity=k, heat_capacity=rc,
                                options=heat_options)
        self.mechanics = MechanicsProblem(self.spaces, facet_tags, self.material,
                                          mechanical_bcs, body_force=body_force,
                                          options=newton, t0=stepping.t0)
        self.dt, self.n_steps = float(stepping.dt), int(stepping.n_steps)
        self.verbose = stepping.verbose
        if self.heat_mode == "transient":
            self.heat.substeps(self.dt)      # refuse an impossible step before any work
        self.t = self.heat.t = float(stepping.t0)      # the scene's clock
        self.step_index = 0
        self.T_gauss = self.heat.temperature_at_gauss_points()
        self.use_timers(self.timers)
        self.history: list[StepInfo] = []
        self._measures: dict = {}
        if isinstance(output, Output) or output is None:
            self.output = output
        else:
            self.output = Output(output, self.spaces)
        self.output_every = int(stepping.output_every)
        if self.output is not None:
            self.write()

    # -- state ---------------------------------------------------------------------
    @property
    def T(self):
        """Temperature Function (spaces.W)."""
        return self.heat.T

    @property
    def u(self):
        """Displacement Function (spaces.V) of the last committed state."""
        return self.mechanics.u_n

    @property
    def stress(self) -> np.ndarray:
        """Committed Gauss-point stress (n_points, 2, 2), tension positive."""
        return self.mechanics.committed_stress

    def gauss_points(self) -> np.ndarray:
        """Coordinates of the owned Gauss points (n_points, 2)."""
        return self.spaces.gauss_points()

    def displacement_at(self, points) -> np.ndarray:
        """Committed displacement at physical points (m, 2) -> (m, 2) (collective), e.g.
        the column's top-right corner."""
        from .spaces import evaluate_at_points
        return evaluate_at_points(self.u, np.atleast_2d(points))

    def boundary_traction(self, tag: int) -> np.ndarray:
        """Mean traction [Pa] on boundary ``tag``: the reaction force
        (:meth:`MechanicsProblem.boundary_force`) over the boundary length."""
        return self.mechanics.boundary_force(tag) / self._boundary_measure(tag)[0]

    def mean_normal_stress(self, tag: int, normal=None) -> float:
        """Mean normal stress [Pa] on boundary ``tag`` (tension positive), e.g. the
        paper's NSR (right) and NST (top) of the column (compression positive there).
        ``normal``: callable ``n(x) -> (2, m)``, the outward unit normal; needed on a
        closed curved boundary (default: the boundary's mean normal, straight sides)."""
        length, mean_n = self._boundary_measure(tag)
        if normal is None:
            if not np.isfinite(mean_n).all() or np.linalg.norm(mean_n) < 0.5:
                raise ValueError(f"boundary {tag} has no mean normal: pass normal=n(x)")
            return float(self.mechanics.boundary_force(tag) @ mean_n / length)
        return self.mechanics.boundary_force(tag, weight=normal) / length

    def _boundary_measure(self, tag: int):
        if tag not in self._measures:
            import ufl
            from dolfinx import fem
            mesh = self.spaces.mesh
            ds = ufl.Measure("ds", domain=mesh, subdomain_data=self.mechanics.facet_tags)
            n = ufl.FacetNormal(mesh)
            vals = [self.comm.allreduce(fem.assemble_scalar(fem.form(f * ds(tag))))
                    for f in (1.0 + 0 * n[0], n[0], n[1])]
            normal = np.array(vals[1:]) / vals[0]           # |mean n| = 1 if straight
            self._measures[tag] = (vals[0], normal)
        return self._measures[tag]

    # -- time stepping -------------------------------------------------------------
    def step(self, dt: float | None = None) -> StepInfo:
        """One staggered step (module docstring, steps 1-5)."""
        dt = self.dt if dt is None else float(dt)
        if self.mechanics.broken:
            raise RuntimeError(f"the scene cannot go on: {self.mechanics.broken}")
        wall0 = time.perf_counter()
        t_new = self.t + dt
        n_sub = 0
        T_old = self.T_gauss
        heat_state = (self.heat.T.x.array.copy(), self.heat.T_n.x.array.copy())
        try:
            if self.heat_mode != "none":
                with self.timers("heat"):
                    resp = self.material.committed()
                    self.heat.set_material(resp.conductivity, resp.heat_capacity)
                    if self.heat_mode == "transient":
                        n_sub = self.heat.advance(dt)
                    else:
                        self.heat.solve_steady(t_new)
                        n_sub = 1
                with self.timers("data"):
                    T_new = self.heat.temperature_at_gauss_points()
            else:
                self.heat.t = t_new
                T_new = T_old
            result = self.mechanics.solve_step(self.t, t_new, T_old, T_new)
        except Exception:
            # leave the scene at the last committed state (heat included)
            self.heat.T.x.array[:] = heat_state[0]
            self.heat.T_n.x.array[:] = heat_state[1]
            self.heat.t = self.t
            raise
        self.T_gauss = T_new
        self.t = t_new
        self.step_index += 1
        info = StepInfo(self.step_index, t_new, n_sub, result, time.perf_counter() - wall0)
        self.history.append(info)
        if self.verbose and self.comm.rank == 0:
            print(info.line(), flush=True)
        if self.output is not None and self.step_index % self.output_every == 0:
            self.write()
        return info

    def run(self, n_steps: int | None = None, callback=None) -> list[StepInfo]:
        """Take ``n_steps`` (default: the scene's) steps; ``callback(scene, info)`` is
        called after each (e.g. to record boundary stresses). Returns their StepInfo."""
        infos = []
        for _ in range(self.n_steps if n_steps is None else n_steps):
            infos.append(self.step())
            if callback is not None:
                callback(self, infos[-1])
        return infos

    def write(self) -> None:
        """Write the current state to the scene's output."""
        with self.timers("output"):
            self.output.write(self.t, self.T, self.u, self.stress, self.material.outputs(),
                              temperature=self.T_gauss)

    def use_timers(self, timers) -> None:
        """Time this scene's work with ``timers`` (a :class:`fe2dem.timing.Timers`;
        default the run's, :data:`fe2dem.timing.RUN`): the scene, its heat and mechanics
        solvers, its material and the material's DEM batch."""
        self.timers = self.heat.timers = self.mechanics.timers = timers
        use = optional_method(self.material, "use_timers")
        if use is not None:
            use(timers)

    def close(self) -> None:
        """Close the output files; collective: the memory of the scene is noted and
        every rank's breakdown goes to rank 0 (:meth:`fe2dem.timing.Timers.sync`)."""
        if self.output is not None:
            with self.timers("output"):
                self.output.close()
        self.timers.note_memory(dem_state=timing.material_bytes(self.material),
                                fe_data=timing.fe_bytes(self))
        self.timers.sync(self.comm)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _option(value, kind, name: str):
    """``value`` if it is a ``kind`` record, the defaults if None; refuses anything else."""
    if value is None:
        return kind()
    if not isinstance(value, kind):
        raise UserError(f"Scene: {name} must be a {kind.__name__} (fe2dem.scene_options), "
                        f"got {type(value).__name__}")
    return value


def _make_material(material, spaces: Spaces):
    """The material (a factory is called with ``spaces``), allocated if it can be."""
    if not hasattr(material, "update") and callable(material):
        material = material(spaces)          # factory: material(spaces)
    allocate = optional_method(material, "allocate")
    if getattr(material, "n_points", None) is None and allocate is not None:
        allocate(spaces.n_points)
    return material


def _thermal(resp) -> bool:
    """The response has conductivity and heat capacity."""
    return (getattr(resp, "conductivity", None) is not None
            and getattr(resp, "heat_capacity", None) is not None)


def _check_thermal(resp, heat_mode: str, material) -> None:
    """A mechanical-only material (no conductivity or heat capacity) cannot carry heat."""
    if heat_mode != "none" and not _thermal(resp):
        raise UserError(f"material {type(material).__name__} is mechanical only (no "
                        "conductivity or heat capacity): a scene with it takes no thermal "
                        f"loading (heat mode {heat_mode!r}); drop the thermal boundary "
                        "conditions, heat source and non-uniform T_init, or give the "
                        "material thermal fields")
