"""Quasi-static mechanics with a Gauss-point material: residual, Jacobian, Newton.

Residual and Jacobian (paper Eqs. 10, 20b-21d), with the stress and the tangent taken
from quadrature Functions in Mandel form (``eps_m(v) = [e_xx, e_yy, sqrt2 e_xy]``)::

    R(u; v)  = ∫ eps_m(v) . sigma_q dx - ∫ v . b dx - ∫ v . t_bar ds + ∫ p v . n ds
    J(du; v) = ∫ eps_m(v) . D_q eps_m(du) dx

Newton (hand-written, :mod:`dolfinx.fem.petsc` assembly, one direct LU solve per
iteration). Trial/commit (docs/physics.md §2): every iteration hands the material the whole
step increment ``grad(u_k - u_n)`` from the last converged state; the material is
committed only when the step converged. Convergence (Eq. 22): ``||R_k|| <= eps_f
||R_0||`` or ``||R_k|| <= atol``. ``R_0`` is the residual at the start of the step with the
Dirichlet increment lifted into it (so a displacement-driven step has a non-zero
reference). A step that diverges (non-finite values, ``max_iter`` reached or growth by
``divergence`` times ``R_0``) is retried with half the increment (loads at the
intermediate time, Gauss-point temperatures interpolated linearly), up to ``max_cuts``
times; then :class:`ConvergenceError` is raised.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import ufl
from dolfinx import fem
from dolfinx.fem import petsc as fpetsc
from mpi4py import MPI
from petsc4py import PETSc

from . import bcs as _bcs
from ._petsc import direct_solver
from .material import SQRT2, stress_to_mandel
from .spaces import Spaces, set_values
from .tangent import make_tangent


class ConvergenceError(RuntimeError):
    """Newton did not converge even after the allowed step cuts."""


@dataclass
class NewtonResult:
    """Outcome of one (possibly cut) load step."""
    iterations: int = 0                    # linear solves, all sub-increments together
    residuals: list = field(default_factory=list)   # ||R|| of the last sub-increment
    cuts: int = 0                          # how many times the increment was halved
    increments: int = 0                    # committed sub-increments
    stalled: bool = False                  # accepted by the stall test, not by Eq. 22

    @property
    def relative_residual(self) -> float:
        r = self.residuals
        return r[-1] / r[0] if r and r[0] > 0 else 0.0


def eps_mandel(v):
    """Symmetric gradient of ``v`` as a Mandel vector (xx, yy, sqrt2 xy)."""
    e = ufl.sym(ufl.grad(v))
    return ufl.as_vector([e[0, 0], e[1, 1], SQRT2 * e[0, 1]])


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
    body_force : 2-vector or callable(t), optional
        Body force per unit volume rho b [N/m^3].
    tangent : "material", "initial", "fd", callable or array
        See :mod:`fe2dem.tangent`.
    eps_f : float
        Eq. 22 tolerance on ||R||/||R0|| (paper: 0.01).
    atol : float, optional
        Absolute floor on ||R||; default ``atol_rel`` times the norm of the internal
        force vector at the start of the step, reactions included (or of R0 if larger).
    atol_rel : float
        See ``atol`` (1e-10: round-off for exact materials; a noisy DEM response may
        need e.g. 1e-6).
    max_iter, max_cuts : int
        Newton iteration cap per increment; how often an increment may be halved.
    stagnation : int or None
        End an attempt as failed (and cut the step) once this many iterations in a row
        brought ||R|| no lower than 90 % of its best before them, instead of running on
        to ``max_iter`` (default 8). A fixed tangent can fall into a two-state cycle of
        a frictional RVE's branches (heating/cooling reversals of the granular column:
        25 iterations at a constant residual); the halved step converges. None: off.
    divergence : float
        ||R|| > divergence * ||R0|| counts as divergence.
    balance_initial_stress : bool
        Subtract the residual of the initial state (committed stress, loads at t = 0)
        from every later residual, so that an initial stress slightly out of balance
        with the boundary loads (DEM RVEs consolidated to about -sigma0 I) causes no
        spurious deformation. Default False: the first step equilibrates it.
    t0 : float
        Start time (loads of the initial state).
    stall_tol, stall_window : float or None, int
        Noise floor of a DEM response. A DEM RVE's stress is not a smooth function of
        its strain at the level of its grain rearrangements, so ||R|| can stall above
        ``eps_f * ||R0||``. With ``stall_tol`` set, an iterate is also accepted when
        ``||R|| <= stall_tol * ||R0||`` and the last ``stall_window`` iterations did not
        bring ||R|| 10 % below its previous best: the best iterate is then taken (the
        step's ``NewtonResult.stalled`` is True). None (default): Eq. 22 only.
    stall_atol_rel : float, optional
        A force scale for the stall test: it also passes when the best ||R|| is below
        ``stall_atol_rel`` times the internal force norm of the start of the step (the
        scale of ``atol_rel``), whatever ||R0||. For steps whose R0 is itself at the
        DEM noise level (the hold phases of a thermal cycle), where no relative test can
        pass. Unlike an absolute floor (``atol_rel``), it accepts only once Newton has
        stopped making progress, so iterates that are still improving are not taken
        (docs/cases.md, granular column: an absolute floor of 1e-2 left the corner
        displacement 0.17 mm off the converged one). Either test may be used alone.
    predictor : bool
        Materials with a ``predict`` method (``DEMMaterial``): the first iterate of
        every increment takes the material's extrapolation through its committed tangent
        (no DEM run) instead of an update at the committed displacement, so the first
        real RVE update already sees a near-equilibrium strain. Saves one material update
        per increment; R0 of Eq. 22 is then the predicted residual. Default True
        (no effect on materials without ``predict``).
    acceleration : {None, "aitken"}
        None: plain (modified) Newton. "aitken": each correction is scaled by Aitken's
        dynamic relaxation factor, which restores fast convergence when the tangent is
        too stiff (the affine DEM stiffness, an element-test tangent at a smaller strain).
    """

    def __init__(self, spaces: Spaces, facet_tags, material, bcs: Sequence = (),
                 body_force=None, tangent="material", eps_f: float = 0.01,
                 atol: float | None = None, max_iter: int = 25, max_cuts: int = 6,
                 divergence: float = 1e8, petsc_options: dict | None = None,
                 atol_rel: float = 1e-10, balance_initial_stress: bool = False,
                 t0: float = 0.0, acceleration: str | None = None,
                 stall_tol: float | None = None, stall_window: int = 2,
                 predictor: bool = True, stall_atol_rel: float | None = None,
                 stagnation: int | None = 8):
        if acceleration not in (None, "aitken"):
            raise ValueError(f"acceleration must be None or 'aitken', got {acceleration!r}")
        self.acceleration = acceleration
        if stall_tol is not None and not (np.isfinite(stall_tol) and stall_tol > 0):
            raise ValueError(f"stall_tol must be a positive number or None, got {stall_tol!r}")
        if stall_atol_rel is not None and not (np.isfinite(stall_atol_rel)
                                               and stall_atol_rel > 0):
            raise ValueError("stall_atol_rel must be a positive number or None, got "
                             f"{stall_atol_rel!r}")
        self.stall_tol, self.stall_window = stall_tol, int(stall_window)
        self.stall_atol_rel = stall_atol_rel
        if stagnation is not None and int(stagnation) < 2:
            raise ValueError(f"stagnation must be >= 2 or None, got {stagnation!r}")
        self.stagnation = None if stagnation is None else int(stagnation)
        self.predictor = bool(predictor)
        self.spaces, self.material = spaces, material
        self.eps_f, self.atol, self.max_iter = float(eps_f), atol, int(max_iter)
        self.atol_rel = float(atol_rel)
        self.max_cuts, self.divergence = int(max_cuts), float(divergence)
        mesh, V = spaces.mesh, spaces.V
        comm = mesh.comm
        if getattr(material, "n_points", None) != spaces.n_points:
            raise ValueError(f"material serves {getattr(material, 'n_points', None)} points, "
                             f"the mesh has {spaces.n_points} on this process")
        self.displacement_bcs = [c for c in bcs if isinstance(
            c, (_bcs.Displacement, _bcs.DisplacementField))]
        self.tractions = [c for c in bcs if isinstance(c, _bcs.Traction)]
        self.pressures = [c for c in bcs if isinstance(c, _bcs.Pressure)]
        unknown = [c for c in bcs if not isinstance(
            c, (_bcs.Displacement, _bcs.DisplacementField, _bcs.Traction, _bcs.Pressure))]
        if unknown:
            raise TypeError(f"not a mechanical boundary condition: {unknown}")
        _bcs.check_tags(facet_tags, [c.tag for c in bcs], comm, "mechanical boundary condition")

        self.facet_tags = facet_tags
        self.u = fem.Function(V, name="u")
        self.u_n = fem.Function(V, name="u_n")
        self.sigma = spaces.quadrature_function((3,), "sigma_mandel")
        self.grad_du_q = spaces.quadrature_function((2, 2), "grad_du")
        self.temperature_q = spaces.quadrature_function((), "temperature")
        self.D = spaces.quadrature_function((3, 3), "tangent_mandel")
        self.tangent = make_tangent(tangent, material)
        resp = material.committed()
        set_values(spaces, self.sigma, stress_to_mandel(resp.stress))
        set_values(spaces, self.D, resp.tangent)
        self.committed_stress = np.array(resp.stress, copy=True)

        # Dirichlet data (Functions: serendipity dofs are not point values)
        fdim = mesh.topology.dim - 1
        self._unit = []
        for c in range(2):
            Vc, _ = V.sub(c).collapse()
            one = fem.Function(Vc)
            one.interpolate(lambda x: np.ones(x.shape[1]))
            e = fem.Function(V)
            e.interpolate(lambda x, c=c: np.vstack([np.full(x.shape[1], float(i == c))
                                                   for i in range(2)]))
            self._unit.append((Vc, one, e))
        self._dirichlet = []
        for c in self.displacement_bcs:
            facets = facet_tags.find(c.tag)
            if isinstance(c, _bcs.DisplacementField) or c.component is None:
                g = fem.Function(V)
                dofs = fem.locate_dofs_topological(V, fdim, facets)
                bc = fem.dirichletbc(g, dofs)
            elif c.component in (0, 1):
                Vc = self._unit[c.component][0]
                g = fem.Function(Vc)
                dofs = fem.locate_dofs_topological((V.sub(c.component), Vc), fdim, facets)
                bc = fem.dirichletbc(g, dofs, V.sub(c.component))
            else:
                raise ValueError(f"displacement component must be 0, 1 or None, got {c.component}")
            self._dirichlet.append((c, g, bc))
        self.dirichlet_bcs = [bc for _, _, bc in self._dirichlet]

        # Forms
        v, du = ufl.TestFunction(V), ufl.TrialFunction(V)
        dx = spaces.dx
        ds = ufl.Measure("ds", domain=mesh, subdomain_data=facet_tags)
        n = ufl.FacetNormal(mesh)
        F = ufl.inner(eps_mandel(v), self.sigma) * dx
        self._fint = fem.form(F)
        self._body = None
        if body_force is not None:
            bconst = fem.Constant(mesh, np.zeros(2))
            self._body = (body_force, bconst)
            F -= ufl.inner(v, bconst) * dx
        self._trac = []
        for c in self.tractions:
            tc = fem.Constant(mesh, np.zeros(2))
            self._trac.append((c, tc))
            F -= ufl.inner(v, tc) * ds(c.tag)
        self._pres = []
        for c in self.pressures:
            pc = fem.Constant(mesh, 0.0)
            self._pres.append((c, pc))
            F += pc * ufl.inner(v, n) * ds(c.tag)
        self._F = fem.form(F)
        self._J = fem.form(ufl.inner(eps_mandel(v), ufl.dot(self.D, eps_mandel(du))) * dx)
        self._b = fpetsc.create_vector(self._F)
        self._A = fpetsc.create_matrix(self._J)
        self._du = fem.Function(V)
        self._D_assembled = None
        self.n_factorizations = 0
        # A body held by tractions only (no Dirichlet condition anywhere) has rigid body
        # modes: let MUMPS detect the null pivots and remove the modes from each update.
        n_dir = comm.allreduce(sum(len(bc.dof_indices()[0]) for bc in self.dirichlet_bcs))
        self.rigid_body_modes = [] if n_dir else _rigid_body_modes(V)
        self.ksp = direct_solver(comm, "fe2dem_mech_", petsc_options)
        self.ksp.setOperators(self._A)
        if self.rigid_body_modes:
            self._A.setNullSpace(PETSc.NullSpace().create(vectors=self.rigid_body_modes))
            pc = self.ksp.getPC()
            if pc.getType() == "lu" and pc.getFactorSolverType() == "mumps":
                pc.setFactorSetUpSolverType()
                pc.getFactorMatrix().setMumpsIcntl(24, 1)     # null pivot detection
        self._grad_du = spaces.expression(ufl.grad(self.u - self.u_n))
        self.last_response = resp
        self.last_failure = None
        self.t = float(t0)
        self.set_loads(self.t)
        self._loads_committed = self._load_values()
        self._r_init = None
        self.broken = None          # why the problem cannot go on (see solve_step)
        # is the committed state an equilibrium? (a zero increment is then accepted)
        self.equilibrated = bool(balance_initial_stress)
        if balance_initial_stress:
            r = self.assemble_residual().copy()
            fpetsc.set_bc(r, self.dirichlet_bcs, alpha=0.0)    # free rows only
            self._r_init = r

    # -- loads ---------------------------------------------------------------------
    def set_loads(self, t: float) -> None:
        """Evaluate every boundary/body load at time ``t`` (refusing NaN/inf)."""
        for c, g, _ in self._dirichlet:
            if isinstance(c, _bcs.DisplacementField):
                _bcs.interpolate_field(g, c, t, "displacement")
            elif c.component is None:
                v = _bcs.evaluate(c.value, t, f"displacement on tag {c.tag}", (2,))
                g.x.array[:] = v[0] * self._unit[0][2].x.array + v[1] * self._unit[1][2].x.array
            else:
                v = _bcs.evaluate(c.value, t, f"displacement u_{'xy'[c.component]} on tag {c.tag}")
                g.x.array[:] = v * self._unit[c.component][1].x.array
        for c, tc in self._trac:
            tc.value = _bcs.evaluate(c.value, t, f"traction on tag {c.tag}", (2,))
        for c, pc in self._pres:
            pc.value = _bcs.evaluate(c.value, t, f"pressure on tag {c.tag}")
        if self._body is not None:
            f, bc = self._body
            bc.value = _bcs.evaluate(f, t, "body force", (2,))

    # -- assembly ------------------------------------------------------------------
    def _material_update(self, T: np.ndarray, predict: bool = False):
        """Trial response for grad(u - u_n) and T (``predict``: the material's cheap
        ``predict`` instead of ``update``); raises FloatingPointError on every process if
        the material failed (ArithmeticError) or gave non-finite values on any."""
        grad_du = self._grad_du()
        set_values(self.spaces, self.grad_du_q, grad_du)
        set_values(self.spaces, self.temperature_q, T)
        try:
            if predict:     # through the Newton tangent of the committed state
                D_c = self.tangent(self.material.committed(), grad_du, T)
                resp = self.material.predict(grad_du, T, tangent=D_c)
            else:
                resp = self.material.update(grad_du, T)
            D = self.tangent(resp, grad_du, T)
            ok = bool(np.all(np.isfinite(resp.stress)) and np.all(np.isfinite(D)))
            why = "non-finite stress or tangent"
        except (ArithmeticError, ValueError) as err:   # e.g. det(I + grad_du) <= 0
            ok, why = False, f"{type(err).__name__}: {err}"
        if not self.spaces.mesh.comm.allreduce(ok, op=MPI.LAND):
            self.last_failure = why if not ok else "material failed on another process"
            raise FloatingPointError(f"material failed ({self.last_failure})")
        set_values(self.spaces, self.sigma, stress_to_mandel(resp.stress))
        set_values(self.spaces, self.D, D)
        self.last_response = resp
        return resp

    def assemble_residual(self) -> PETSc.Vec:
        """R(u) with the Dirichlet increment lifted in (rows of Dirichlet dofs: u - g)."""
        b = self._b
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

    def internal_force_norm(self) -> float:
        """||∫ eps_m(v) . sigma_q dx|| over all dofs, reactions included (a force scale
        for the absolute tolerance that does not vanish in equilibrium)."""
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

        ``weight=None``: the force vector (2,) (w = e_x, e_y). ``weight`` = callable
        ``w(x) -> (2, m)``: the scalar ``∫ (sigma n) . w ds`` (e.g. w = n for the normal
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
            ws = [self._unit[c][2].x.array for c in range(2)]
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
        self._A.zeroEntries()
        fpetsc.assemble_matrix(self._A, self._J, bcs=self.dirichlet_bcs)
        self._A.assemble()
        self.ksp.setOperators(self._A)
        self._D_assembled = self.D.x.array.copy()
        self.n_factorizations += 1

    # -- Newton ----------------------------------------------------------------------
    def _newton(self, t: float, T: np.ndarray, result: NewtonResult) -> bool:
        """Newton for the loads at ``t`` and Gauss-point temperatures ``T`` from the
        committed state; True if converged (material not yet committed)."""
        self.set_loads(t)
        self.u.x.array[:] = self.u_n.x.array
        discard = getattr(self.material, "discard", None)
        if discard is not None:          # a new attempt starts from the committed state
            discard()
        residuals = []
        result.residuals = residuals
        self.last_failure = None
        atol, stall_floor = self.atol, 0.0
        omega, previous = 1.0, None          # Aitken relaxation of the corrections
        best = (np.inf, None)                # lowest residual so far and its iterate
        predictor = self.predictor and hasattr(self.material, "predict")
        for it in range(self.max_iter + 1):
            predicted = predictor and it == 0
            try:
                self._material_update(T, predict=predicted)
            except ArithmeticError:
                return False
            b = self.assemble_residual()
            nrm = b.norm()
            residuals.append(nrm)
            if not np.isfinite(nrm):
                self.last_failure = "non-finite residual"
                return False
            if it == 0 and (atol is None or self.stall_atol_rel is not None):
                fint = max(self.internal_force_norm(), nrm)
                atol = self.atol_rel * fint if atol is None else atol
                stall_floor = (self.stall_atol_rel or 0.0) * fint
            if predicted:
                pass            # a prediction is never accepted: always correct it once
            elif nrm <= atol or (it > 0 and nrm <= self.eps_f * residuals[0]):
                return True
            elif nrm < best[0]:
                best = (nrm, self.u.x.array.copy())
            if self._stalled(residuals, stall_floor):
                if nrm > best[0]:       # go back to the best iterate (one more update)
                    self.u.x.array[:] = best[1]
                    self._material_update(T)
                    residuals.append(best[0])
                result.stalled = True
                return True
            if self._stagnated(residuals):
                self.last_failure = f"no progress in {self.stagnation} iterations"
                return False
            if it == self.max_iter or nrm > self.divergence * max(residuals[0], atol):
                self.last_failure = ("iteration cap" if it == self.max_iter
                                     else "residual growth")
                return False
            if not self._solve(b):
                return False
            result.iterations += 1
            if self.ksp.getConvergedReason() < 0:
                self.last_failure = f"linear solve failed ({self.ksp.getConvergedReason()})"
                return False
            du = self._du.x.petsc_vec
            for z in self.rigid_body_modes:
                du.axpy(-du.dot(z), z)
            if self.acceleration == "aitken":
                omega, previous = self._aitken(du, previous, omega)
                du.scale(omega)
            self._du.x.scatter_forward()
            self.u.x.array[:] -= self._du.x.array
        return False

    def _solve(self, b) -> bool:
        """Factorise the Jacobian and solve J du = b; False (with ``last_failure``) if
        the factorisation or the solve fails, e.g. on the singular tangent of RVEs that
        lost their contacts."""
        try:
            self._assemble_jacobian()
            self.ksp.setUp()
            reason = self.ksp.getPC().getFailedReason()
            if reason:
                self.last_failure = f"factorisation of the tangent failed (PC reason {reason})"
                self._D_assembled = None
                return False
            self.ksp.solve(b, self._du.x.petsc_vec)
        except PETSc.Error as err:
            # a PETSc error inside KSPSolve leaves b locked: use a fresh residual vector
            self._b = self._b.duplicate()
            self._D_assembled = None       # and refactorise next time
            self.last_failure = f"linear solve failed (PETSc error {err.ierr}: singular tangent?)"
            return False
        return True

    def _stalled(self, residuals, floor: float = 0.0) -> bool:
        """The stall test of ``stall_tol`` and ``stall_atol_rel`` (``floor``: the
        latter times the internal force norm; see the class docstring)."""
        scale = max(self.stall_tol * residuals[0] if self.stall_tol else 0.0, floor)
        return (scale > 0.0 and self._no_progress(residuals, self.stall_window)
                and min(residuals[1:]) <= scale)

    def _stagnated(self, residuals) -> bool:
        """The stagnation test (see the class docstring)."""
        return self.stagnation is not None and self._no_progress(residuals, self.stagnation)

    @staticmethod
    def _no_progress(residuals, w: int) -> bool:
        """The last ``w`` residuals all above 90 % of the best before them (the first
        residual, a prediction or the committed state, is not counted)."""
        return len(residuals) >= w + 2 and min(residuals[-w:]) > 0.9 * min(residuals[1:-w])

    @staticmethod
    def _aitken(du, previous, omega):
        """Aitken's dynamic relaxation factor for the correction ``du`` (Irons & Tuck):
        ``omega_k = -omega_{k-1} du_{k-1}.(du_k - du_{k-1}) / |du_k - du_{k-1}|^2``.

        With a tangent that is too stiff (the affine Eq. 18 stiffness of a disordered
        packing) Newton converges linearly; this scales each correction so that the
        dominant error mode is removed, at the cost of two dot products. The first
        correction is taken whole (it carries the Dirichlet increments)."""
        current = du.copy()
        if previous is not None:
            diff = current.copy()
            diff.axpy(-1.0, previous)
            den = diff.dot(diff)
            if den > 0:
                omega = float(np.clip(-omega * previous.dot(diff) / den, 0.05, 20.0))
            previous.destroy()
            diff.destroy()
        return omega, current

    def solve_step(self, t_old: float, t_new: float, T_old: np.ndarray,
                   T_new: np.ndarray) -> NewtonResult:
        """Advance from the committed state at ``t_old`` (Gauss temperatures ``T_old``) to
        ``t_new`` (``T_new``), cutting the increment on divergence; commits.

        All or nothing: if the step fails (:class:`ConvergenceError`, or any other
        exception) after some of its sub-increments were committed, those commits are
        undone — displacement, committed stress, clock and the material's state (through
        its ``snapshot``/``restore``, or ``state``/``set_state``) are exactly those of
        the start of the step. A material with neither cannot be rolled back: the
        problem is then marked ``broken`` (and refuses further steps) instead of going
        on from a state that mixes two times.

        A zero increment (the same temperatures and loads as the committed state, which
        is in equilibrium) is accepted at once, without a material update: a DEM RVE
        re-relaxed under an unchanged load only returns its noise.
        """
        if self.broken:
            raise RuntimeError(f"this problem cannot go on: {self.broken}")
        T_old = np.broadcast_to(np.asarray(T_old, dtype=float), (self.spaces.n_points,))
        T_new = np.broadcast_to(np.asarray(T_new, dtype=float), (self.spaces.n_points,))
        result = NewtonResult()
        if self._zero_increment(t_new, T_old, T_new):
            return self._hold(t_new, result)
        saved = None
        try:
            s, ds = 0.0, 1.0
            while s < 1.0:
                s_new = min(1.0, s + ds)
                t = t_old + s_new * (t_new - t_old)
                T = T_old + s_new * (T_new - T_old)
                if self._newton(t, T, result):
                    if s_new < 1.0 and saved is None:    # the first partial commit
                        saved = self._save_committed()
                    self.commit(t)
                    s = s_new
                    result.increments += 1
                    continue
                result.cuts += 1
                self.u.x.array[:] = self.u_n.x.array
                if result.cuts > self.max_cuts:
                    res = ", ".join(f"{r:.3e}" for r in result.residuals)
                    raise ConvergenceError(
                        f"Newton did not converge from t = {t_old:g} to t = {t_new:g}: "
                        f"{result.cuts - 1} step cuts down to a fraction {ds:g} of the "
                        f"increment (eps_f = {self.eps_f:g}, max_iter = {self.max_iter}); "
                        f"last failure: {self.last_failure}; last residuals: [{res}]")
                ds *= 0.5
        except BaseException:
            self._undo(saved)
            raise
        return result

    # -- zero increments and roll-back ----------------------------------------------
    def _load_values(self) -> np.ndarray:
        """Every load as now set (:meth:`set_loads`) as one array (Dirichlet values,
        tractions, pressures, body force)."""
        parts = [g.x.array for _, g, _ in self._dirichlet]
        parts += [np.atleast_1d(np.asarray(c.value, dtype=float))
                  for _, c in self._trac + self._pres]
        if self._body is not None:
            parts.append(np.asarray(self._body[1].value, dtype=float))
        return np.concatenate([np.ravel(a) for a in parts]) if parts else np.zeros(0)

    def _zero_increment(self, t_new: float, T_old: np.ndarray, T_new: np.ndarray) -> bool:
        """True (on every process) if the step changes neither temperatures nor loads
        and the committed state is an equilibrium (a converged step, or an initial
        state balanced by ``balance_initial_stress``)."""
        same = self.equilibrated and bool(np.array_equal(T_old, T_new))
        if same:
            self.set_loads(t_new)
            same = bool(np.array_equal(self._loads_committed, self._load_values()))
        return bool(self.spaces.mesh.comm.allreduce(same, op=MPI.LAND))

    def _hold(self, t_new: float, result: NewtonResult) -> NewtonResult:
        """Accept the committed state at ``t_new`` (a zero increment)."""
        self.set_loads(t_new)
        self.u.x.array[:] = self.u_n.x.array
        set_values(self.spaces, self.sigma, stress_to_mandel(self.committed_stress))
        result.residuals = [self.assemble_residual().norm()]
        result.increments = 1
        self.t = t_new
        return result

    def _save_committed(self):
        """What :meth:`_undo` needs to return to the committed state."""
        m = self.material
        if hasattr(m, "snapshot") and hasattr(m, "restore"):
            mat = ("snapshot", m.snapshot())
        elif hasattr(m, "state") and hasattr(m, "set_state"):
            mat = ("state", {k: np.array(v, copy=True) for k, v in m.state().items()})
        else:
            mat = None
        return (self.u_n.x.array.copy(), self.committed_stress.copy(), self.t,
                self.last_response, self.equilibrated, self._loads_committed, mat)

    def _undo(self, saved) -> None:
        """Back to the state of the start of the step (``saved``: None if nothing was
        committed since)."""
        discard = getattr(self.material, "discard", None)
        if saved is not None:
            u_n, stress, t, response, equilibrated, loads, mat = saved
            if mat is None:
                self.broken = (f"a failed step left the material "
                               f"{type(self.material).__name__} at t = {self.t:g} while the "
                               f"scene went back to t = {t:g}; give it snapshot()/restore() "
                               "or state()/set_state() to make failed steps undoable")
                return
            getattr(self.material, "restore" if mat[0] == "snapshot" else "set_state")(mat[1])
            self.u_n.x.array[:] = u_n
            self.committed_stress, self.t = stress, t
            self.last_response, self.equilibrated = response, equilibrated
            self._loads_committed = loads
        elif discard is not None:
            discard()
        self.u.x.array[:] = self.u_n.x.array
        set_values(self.spaces, self.sigma, stress_to_mandel(self.committed_stress))
        self.set_loads(self.t)

    def commit(self, t: float) -> None:
        """Accept the current trial state (material and displacement)."""
        self.material.commit()
        self.u_n.x.array[:] = self.u.x.array
        self.committed_stress = np.array(self.last_response.stress, copy=True)
        self.t = t
        self.equilibrated = True
        self._loads_committed = self._load_values()      # the loads it is in balance with


def _rigid_body_modes(V) -> list:
    """Orthonormal (l2 of the dof vector) translations and rotation of V (2D)."""
    modes = []
    for f in (lambda x: np.vstack([np.ones(x.shape[1]), np.zeros(x.shape[1])]),
              lambda x: np.vstack([np.zeros(x.shape[1]), np.ones(x.shape[1])]),
              lambda x: np.vstack([-x[1], x[0]])):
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
