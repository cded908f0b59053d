"""Quasi-static mechanics with a Gauss-point material: residual, Jacobian, linear solve.

Residual and Jacobian (paper Eqs. 10, 20b-21d), with the stress and the tangent taken
from quadrature Functions in Mandel form (``eps_m(v) = [e_xx, e_yy, sqrt2 e_xy]``)::

    R(u; v)  = ∫ eps_m(v) . sigma_q dx - ∫ v . b dx - ∫ v . t_bar ds + ∫ p v . n ds
               [+ s ∫ eps_m(v) . D_q eps_m(u - u_n) dx]
    J(du; v) = (1 [+ s]) ∫ eps_m(v) . D_q eps_m(du) dx

The bracketed terms are a viscous stabilisation, off (s = 0) unless a step fails at its
last cut and ``NewtonOptions.stabilize`` is set (:meth:`MechanicsProblem.set_stabilization`).

assembled with :mod:`dolfinx.fem.petsc`, one direct LU solve per iteration. Newton's
iterations, stopping tests (Eq. 22), step cutting and roll-back are
:class:`fe2dem.newton.NewtonSolver`, configured by a
:class:`fe2dem.scene_options.NewtonOptions`.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import ufl
from dolfinx import fem
from dolfinx.fem import petsc as fpetsc
from mpi4py import MPI
from petsc4py import PETSc

from . import bcs as _bcs
from . import timing
from ._petsc import direct_solver
from .material import MANDEL_INDEX, MANDEL_SIZE, SQRT2, stress_to_mandel
from .newton import ConvergenceError, NewtonResult, NewtonSolver
from .scene_options import NewtonOptions
from .spaces import Spaces, set_values
from .tangent import make_tangent

__all__ = ["MechanicsProblem", "ConvergenceError", "NewtonResult", "eps_mandel"]

_MECHANICAL = (_bcs.Displacement, _bcs.DisplacementField, _bcs.Traction, _bcs.Pressure)


def eps_mandel(v):
    """Symmetric gradient of ``v`` as a Mandel vector: (xx, yy, sqrt2 xy) in 2D,
    (xx, yy, zz, sqrt2 yz, sqrt2 xz, sqrt2 xy) in 3D."""
    e = ufl.sym(ufl.grad(v))
    return ufl.as_vector([e[i, j] if i == j else SQRT2 * e[i, j]
                          for i, j in MANDEL_INDEX[e.ufl_shape[0]]])


class MechanicsProblem:
    """Quasi-static equilibrium of a Gauss-point material on ``spaces.V``.

    Parameters
    ----------
    spaces : Spaces
    facet_tags : dolfinx.mesh.MeshTags
    material : GaussPointMaterial
        Serves ``spaces.n_points`` Gauss points of this process.
    bcs : sequence of :class:`~fe2dem.bcs.Displacement`,
        :class:`~fe2dem.bcs.DisplacementField`, :class:`~fe2dem.bcs.Traction`,
        :class:`~fe2dem.bcs.Pressure`
    body_force : d-vector or callable(t), optional
        Body force per unit volume rho b [N/m^3].
    options : NewtonOptions, optional
        Tangent, stopping tests, step cutting and linear solver (defaults if None).
    t0 : float
        Start time (loads of the initial state).

    Attributes
    ----------
    u, u_n : Functions
        Current iterate and committed displacement.
    committed_stress : (n, d, d)
        Stress of the committed state (the material's, symmetric part in ``sigma``).
    newton : NewtonSolver
    broken : str or None
        Why the problem cannot go on (a failed step that could not be undone).
    timers : fe2dem.timing.Timers
        Where its assembly, linear solves, data movement and tangent are timed (the
        run's unless the Scene gives its own).
    """

    timers = timing.RUN

    def __init__(self, spaces: Spaces, facet_tags, material, bcs: Sequence = (),
                 body_force=None, options: NewtonOptions | None = None, t0: float = 0.0):
        options = NewtonOptions() if options is None else options
        if not isinstance(options, NewtonOptions):
            raise TypeError(f"options must be a NewtonOptions, got {type(options).__name__}")
        self.options = options
        self.spaces, self.material = spaces, material
        comm = spaces.mesh.comm
        if getattr(material, "n_points", None) != spaces.n_points:
            raise ValueError(f"material serves {getattr(material, 'n_points', None)} points, "
                             f"the mesh has {spaces.n_points} on this process")
        unknown = [c for c in bcs if not isinstance(c, _MECHANICAL)]
        if unknown:
            raise TypeError(f"not a mechanical boundary condition: {unknown}")
        _bcs.check_tags(facet_tags, [c.tag for c in bcs], comm, "mechanical boundary condition")
        self.displacement_bcs = [c for c in bcs if isinstance(
            c, (_bcs.Displacement, _bcs.DisplacementField))]
        self.tractions = [c for c in bcs if isinstance(c, _bcs.Traction)]
        self.pressures = [c for c in bcs if isinstance(c, _bcs.Pressure)]
        self.facet_tags = facet_tags
        V = spaces.V
        self.dim = d = spaces.dim
        m = MANDEL_SIZE[d]
        self.u = fem.Function(V, name="u")
        self.u_n = fem.Function(V, name="u_n")
        self.correction = fem.Function(V)        # the last linear solve's du
        self.sigma = spaces.quadrature_function((m,), "sigma_mandel")
        self.D = spaces.quadrature_function((m, m), "tangent_mandel")
        self.tangent = make_tangent(options.tangent, material)
        resp = material.committed()
        if np.shape(resp.stress)[1:] != (d, d):
            raise ValueError(f"the material's stress has shape {np.shape(resp.stress)[1:]} per "
                             f"point, the mesh is {d}D: it needs ({d}, {d})")
        set_values(spaces, self.sigma, stress_to_mandel(resp.stress))
        set_values(spaces, self.D, resp.tangent)
        self.committed_stress = np.array(resp.stress, copy=True)
        self._setup_dirichlet()
        self._setup_forms(body_force)
        self._setup_solver()
        self._grad_du = spaces.expression(ufl.grad(self.u - self.u_n))
        self.last_response = resp
        self.last_failure = None
        self.newton = NewtonSolver(self, options)
        self.set_loads(float(t0))
        self.loads_committed = self.load_values()
        self._r_init = None
        self.broken = None          # why the problem cannot go on (see solve_step)
        # is the committed state an equilibrium? (a zero increment is then accepted)
        self.equilibrated = bool(options.balance_initial_stress)
        if options.balance_initial_stress:
            r = self.assemble_residual().copy()
            fpetsc.set_bc(r, self.dirichlet_bcs, alpha=0.0)    # free rows only
            self._r_init = r

    def _setup_dirichlet(self) -> None:
        """Dirichlet data as Functions (serendipity dofs are not point values)."""
        V, mesh = self.spaces.V, self.spaces.mesh
        fdim = mesh.topology.dim - 1
        d = self.dim
        self._unit = []
        for c in range(d):
            Vc, _ = V.sub(c).collapse()
            one = fem.Function(Vc)
            one.interpolate(lambda x: np.ones(x.shape[1]))
            e = fem.Function(V)
            e.interpolate(lambda x, c=c: np.vstack([np.full(x.shape[1], float(i == c))
                                                   for i in range(d)]))
            self._unit.append((Vc, one, e))
        self._dirichlet = []
        for c in self.displacement_bcs:
            facets = self.facet_tags.find(c.tag)
            if isinstance(c, _bcs.DisplacementField) or c.component is None:
                g = fem.Function(V)
                dofs = fem.locate_dofs_topological(V, fdim, facets)
                bc = fem.dirichletbc(g, dofs)
            elif c.component in range(d):
                Vc = self._unit[c.component][0]
                g = fem.Function(Vc)
                dofs = fem.locate_dofs_topological((V.sub(c.component), Vc), fdim, facets)
                bc = fem.dirichletbc(g, dofs, V.sub(c.component))
            else:
                raise ValueError(f"displacement component must be one of "
                                 f"{list(range(d))} or None, got {c.component}")
            self._dirichlet.append((c, g, bc))
        self.dirichlet_bcs = [bc for _, _, bc in self._dirichlet]

    def _setup_forms(self, body_force) -> None:
        """Residual (internal force, body force, tractions, pressures) and Jacobian."""
        mesh, V = self.spaces.mesh, self.spaces.V
        v, du = ufl.TestFunction(V), ufl.TrialFunction(V)
        dx = self.spaces.dx
        ds = ufl.Measure("ds", domain=mesh, subdomain_data=self.facet_tags)
        n = ufl.FacetNormal(mesh)
        F = ufl.inner(eps_mandel(v), self.sigma) * dx
        self._fint = fem.form(F)
        self._body = None
        if body_force is not None:
            bconst = fem.Constant(mesh, np.zeros(self.dim))
            self._body = (body_force, bconst)
            F -= ufl.inner(v, bconst) * dx
        self._trac = []
        for c in self.tractions:
            tc = fem.Constant(mesh, np.zeros(self.dim))
            self._trac.append((c, tc))
            F -= ufl.inner(v, tc) * ds(c.tag)
        self._pres = []
        for c in self.pressures:
            pc = fem.Constant(mesh, 0.0)
            self._pres.append((c, pc))
            F += pc * ufl.inner(v, n) * ds(c.tag)
        # viscous stabilisation: a stress s D_q (eps - eps_n) beside the material's
        # (set_stabilization; s = 0 otherwise)
        self._c_stab = fem.Constant(mesh, 0.0)
        stab = self._c_stab * ufl.inner(eps_mandel(v),
                                        ufl.dot(self.D, eps_mandel(self.u - self.u_n))) * dx
        self._fstab = fem.form(stab)
        self._F = fem.form(F + stab)
        self._J = fem.form((1.0 + self._c_stab)
                           * ufl.inner(eps_mandel(v), ufl.dot(self.D, eps_mandel(du))) * dx)

    def _setup_solver(self) -> None:
        """Vector, matrix and the direct solver (rigid body modes if nothing is fixed)."""
        comm, V = self.spaces.mesh.comm, self.spaces.V
        self._b = fpetsc.create_vector(self._F)
        self._A = fpetsc.create_matrix(self._J)
        self._D_assembled = None
        self.n_factorizations = 0
        # A body held by tractions only (no Dirichlet condition anywhere) has rigid body
        # modes: let MUMPS detect the null pivots and remove the modes from each update.
        n_dir = comm.allreduce(sum(len(bc.dof_indices()[0]) for bc in self.dirichlet_bcs))
        self.rigid_body_modes = [] if n_dir else _rigid_body_modes(V, self.dim)
        self.ksp = direct_solver(comm, "fe2dem_mech_", self.options.petsc_options)
        self.ksp.setOperators(self._A)
        if self.rigid_body_modes:
            self._A.setNullSpace(PETSc.NullSpace().create(vectors=self.rigid_body_modes))
            pc = self.ksp.getPC()
            if pc.getType() == "lu" and pc.getFactorSolverType() == "mumps":
                pc.setFactorSetUpSolverType()
                pc.getFactorMatrix().setMumpsIcntl(24, 1)     # null pivot detection

    def solve_step(self, t_old: float, t_new: float, T_old: np.ndarray,
                   T_new: np.ndarray) -> NewtonResult:
        """One load step from ``t_old`` to ``t_new`` (Gauss-point temperatures ``T_old``
        to ``T_new``): :meth:`fe2dem.newton.NewtonSolver.solve_step`."""
        return self.newton.solve_step(t_old, t_new, T_old, T_new)

    # -- loads ---------------------------------------------------------------------
    def set_loads(self, t: float) -> None:
        """Evaluate every boundary/body load at time ``t`` (refusing NaN/inf)."""
        d = (self.dim,)
        for c, g, _ in self._dirichlet:
            if isinstance(c, _bcs.DisplacementField):
                _bcs.interpolate_field(g, c, t, "displacement")
            elif c.component is None:
                v = _bcs.evaluate(c.value, t, f"displacement on tag {c.tag}", d)
                g.x.array[:] = sum(v[i] * self._unit[i][2].x.array for i in range(d[0]))
            else:
                v = _bcs.evaluate(c.value, t, f"displacement u_{'xyz'[c.component]} on tag {c.tag}")
                g.x.array[:] = v * self._unit[c.component][1].x.array
        for c, tc in self._trac:
            tc.value = _bcs.evaluate(c.value, t, f"traction on tag {c.tag}", d)
        for c, pc in self._pres:
            pc.value = _bcs.evaluate(c.value, t, f"pressure on tag {c.tag}")
        if self._body is not None:
            f, bc = self._body
            bc.value = _bcs.evaluate(f, t, "body force", d)

    # -- assembly ------------------------------------------------------------------
    def material_update(self, T: np.ndarray, predict: bool = False):
        """Trial response for grad(u - u_n) and T (``predict``: the material's cheap
        ``predict`` instead of ``update``); raises FloatingPointError on every process if
        the material failed (ArithmeticError) or gave non-finite values on any."""
        timers = self.timers
        try:
            with timers("data"):    # the DEM batch times its own sections inside
                grad_du = self._grad_du()
                if predict:     # through the Newton tangent of the committed state
                    with timers("tangent"):
                        D_c = self.tangent(self.material.committed(), grad_du, T)
                    resp = self.material.predict(grad_du, T, tangent=D_c)
                else:
                    resp = self.material.update(grad_du, T)
            with timers("tangent"):
                D = self.tangent(resp, grad_du, T)
            ok = bool(np.all(np.isfinite(resp.stress)) and np.all(np.isfinite(D)))
            why = "non-finite stress or tangent"
        except (ArithmeticError, ValueError) as err:   # e.g. det(I + grad_du) <= 0
            ok, why = False, f"{type(err).__name__}: {err}"
        if not self.spaces.mesh.comm.allreduce(ok, op=MPI.LAND):
            self.last_failure = why if not ok else "material failed on another process"
            raise FloatingPointError(f"material failed ({self.last_failure})")
        with timers("data"):
            set_values(self.spaces, self.sigma, stress_to_mandel(resp.stress))
            set_values(self.spaces, self.D, D)
        self.last_response = resp
        return resp

    def set_dirichlet_values(self) -> None:
        """Put the Dirichlet values of the current loads into ``u``."""
        for bc in self.dirichlet_bcs:
            bc.set(self.u.x.array)
        self.u.x.scatter_forward()

    def assemble_residual(self) -> PETSc.Vec:
        """R(u) with the Dirichlet increment lifted in (rows of Dirichlet dofs: u - g)."""
        b = self._b
        with self.timers("assembly"):
            with b.localForm() as loc:
                loc.set(0.0)
            fpetsc.assemble_vector(b, self._F)
            fpetsc.apply_lifting(b, [self._J], bcs=[self.dirichlet_bcs],
                                 x0=[self.u.x.petsc_vec], alpha=-1.0)
            b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
            fpetsc.set_bc(b, self.dirichlet_bcs, self.u.x.petsc_vec, -1.0)
            if self._r_init is not None:
                b.axpy(-1.0, self._r_init)
        return b

    def set_stabilization(self, s: float) -> float:
        """Switch the viscous stabilisation on (``s`` > 0) or off (0): a viscous stress
        ``s D_q (eps - eps_n)`` (``D_q`` the Newton tangent at each Gauss point, ``eps_n``
        the committed strain) acts beside the material's, so the residual gains
        ``s ∫ eps_m(v) . D_q eps_m(u - u_n) dx`` and the Jacobian is ``(1 + s)`` times
        the plain one. A step whose structure softens faster than the load can follow
        (a granular column collapsing) has no equilibrium near its committed state; with
        the viscous stress every point's response is monotone once ``s D_q`` exceeds its
        softening, the step has one, and the committed state carries the viscous
        stress's force (:meth:`stabilization_force_norm`). A stress on the strain
        increment, not a damper on the displacement: it does not favour long-wave
        modes over localised ones. Returns s."""
        if not (np.isfinite(s) and s >= 0):
            raise ValueError(f"stabilisation factor must be a finite number >= 0, got {s!r}")
        if float(s) != float(self._c_stab.value):
            self._c_stab.value = float(s)
            self._D_assembled = None               # refactorise J with the new factor
        return float(s)

    @property
    def stabilization(self) -> float:
        """The factor s of :meth:`set_stabilization` (0: off)."""
        return float(self._c_stab.value)

    def stabilization_force_norm(self) -> float:
        """||s ∫ eps_m(v) . D_q eps_m(u - u_n) dx|| over the free dofs: the force the
        viscous stress carries in the current iterate (0 when off)."""
        if self.stabilization == 0.0:
            return 0.0
        with self.timers("assembly"):
            f = fpetsc.assemble_vector(self._fstab)
            f.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        fpetsc.set_bc(f, self.dirichlet_bcs, alpha=0.0)
        nrm = f.norm()
        f.destroy()
        return nrm

    def internal_force_norm(self) -> float:
        """||∫ eps_m(v) . sigma_q dx|| over all dofs, reactions included (a force scale
        for the absolute tolerance that does not vanish in equilibrium)."""
        with self.timers("assembly"):
            f = fpetsc.assemble_vector(self._fint)
            f.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        nrm = f.norm()
        f.destroy()
        return nrm

    def boundary_force(self, tag: int, weight=None):
        """Force (per unit thickness) [N/m] that the boundary ``tag`` exerts on the body
        in the current state: the consistent reaction ``sum_i f_int,i w_i`` over the dofs
        on the boundary (``f_int = ∫ eps_m(v) . sigma_q dx``); at equilibrium
        ``∫_tag (sigma n) . w ds``, supports and applied tractions alike.

        ``weight=None``: the force vector (d,) (w = e_x, e_y[, e_z]). ``weight`` = callable
        ``w(x) -> (d, m)``: the scalar ``∫ (sigma n) . w ds`` (e.g. w = n for the normal
        force on a curved boundary)."""
        mesh, V = self.spaces.mesh, self.spaces.V
        fdim = mesh.topology.dim - 1
        facets = self.facet_tags.find(tag)
        f = fpetsc.assemble_vector(self._fint)
        f.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        n_owned = V.dofmap.index_map.size_local * V.dofmap.index_map_bs
        dofs = fem.locate_dofs_topological(V, fdim, facets)          # blocks
        bs = V.dofmap.index_map_bs
        dofs = (dofs[:, None] * bs + np.arange(bs)).ravel()
        dofs = dofs[dofs < n_owned]
        if weight is None:
            ws = [self._unit[c][2].x.array for c in range(self.dim)]
        else:
            w = fem.Function(V)
            w.interpolate(weight)
            ws = [w.x.array]
        out = np.array([np.dot(f.array[dofs], wc[dofs]) for wc in ws])
        f.destroy()
        out = mesh.comm.allreduce(out, op=MPI.SUM)
        return out if weight is None else float(out[0])

    def _assemble_jacobian(self) -> None:
        """Assemble J unless the tangent is unchanged since the last assembly (then the
        factorisation is reused: elastic, 'initial' or fixed tangents)."""
        same = (self._D_assembled is not None
                and np.array_equal(self._D_assembled, self.D.x.array))
        if self.spaces.mesh.comm.allreduce(same, op=MPI.LAND):
            return
        with self.timers("assembly"):
            self._A.zeroEntries()
            fpetsc.assemble_matrix(self._A, self._J, bcs=self.dirichlet_bcs)
            self._A.assemble()
        self.ksp.setOperators(self._A)
        self._D_assembled = self.D.x.array.copy()
        self.n_factorizations += 1

    def solve_linear(self, b) -> bool:
        """Factorise the Jacobian and solve J du = b; False (with ``last_failure``) if
        the factorisation or the solve fails, e.g. on the singular tangent of RVEs that
        lost their contacts."""
        try:
            self._assemble_jacobian()
            with self.timers("linear"):
                self.ksp.setUp()
            reason = self.ksp.getPC().getFailedReason()
            if reason:
                self.last_failure = f"factorisation of the tangent failed (PC reason {reason})"
                self._D_assembled = None
                return False
            with self.timers("linear"):
                self.ksp.solve(b, self.correction.x.petsc_vec)
        except PETSc.Error as err:
            # a PETSc error inside KSPSolve leaves b locked: use a fresh residual vector
            self._b = self._b.duplicate()
            self._D_assembled = None       # and refactorise next time
            self.last_failure = f"linear solve failed (PETSc error {err.ierr}: singular tangent?)"
            return False
        return True

    def load_values(self) -> np.ndarray:
        """Every load as now set (:meth:`set_loads`) as one array (Dirichlet values,
        tractions, pressures, body force)."""
        parts = [g.x.array for _, g, _ in self._dirichlet]
        parts += [np.atleast_1d(np.asarray(c.value, dtype=float))
                  for _, c in self._trac + self._pres]
        if self._body is not None:
            parts.append(np.asarray(self._body[1].value, dtype=float))
        return np.concatenate([np.ravel(a) for a in parts]) if parts else np.zeros(0)

    def commit(self) -> None:
        """Accept the current trial state (material and displacement)."""
        self.material.commit()
        self.u_n.x.array[:] = self.u.x.array
        self.committed_stress = np.array(self.last_response.stress, copy=True)
        self.equilibrated = True
        self.loads_committed = self.load_values()      # the loads it is in balance with



def _rigid_body_modes(V, d: int = 2) -> list:
    """Orthonormal (l2 of the dof vector) translations and rotations of V: 3 in 2D,
    6 in 3D."""
    def translation(c):
        return lambda x: np.vstack([np.full(x.shape[1], float(i == c)) for i in range(d)])

    def rotation(a, b):       # the rotation in the (a, b) plane: u_a = -x_b, u_b = x_a
        def f(x):
            u = np.zeros((d, x.shape[1]))
            u[a], u[b] = -x[b], x[a]
            return u
        return f

    planes = [(0, 1)] if d == 2 else [(0, 1), (1, 2), (2, 0)]
    modes = []
    for f in [translation(c) for c in range(d)] + [rotation(a, b) for a, b in planes]:
        g = fem.Function(V)
        g.interpolate(f)
        modes.append(g.x.petsc_vec.copy())
    out = []
    for z in modes:
        for q in out:
            z.axpy(-z.dot(q), q)
        z.scale(1.0 / z.norm())
        out.append(z)
    return out
