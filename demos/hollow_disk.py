# # Thermo-mechanics of a thick-walled hollow disk (placeholder)
#
# The full FEM x DEM demo is under construction. This placeholder proves the stack:
# it solves the steady heat conduction of the paper's hollow disk (Eq. 28) on a DOLFINx
# quadrilateral mesh and says so.

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np
import ufl
from dolfinx import fem, mesh
from dolfinx.fem.petsc import LinearProblem
from mpi4py import MPI

r0, r1, T0 = 0.5, 5.0, 50.0
n = 32
# A polar grid mapped from the unit square: x = r cos(theta), y = r sin(theta) on a quarter.
msh = mesh.create_rectangle(MPI.COMM_WORLD, [[0, 0], [1, 1]], [n, n], mesh.CellType.quadrilateral)
xg = msh.geometry.x
r = r0 * (r1 / r0) ** xg[:, 0]
th = 0.5 * np.pi * xg[:, 1]
xg[:, 0], xg[:, 1] = r * np.cos(th), r * np.sin(th)

V = fem.functionspace(msh, ("Lagrange", 2))
T, v = ufl.TrialFunction(V), ufl.TestFunction(V)
a = ufl.inner(ufl.grad(T), ufl.grad(v)) * ufl.dx
L = fem.Constant(msh, 0.0) * v * ufl.dx
msh.topology.create_connectivity(1, 2)


def on(rr):
    return lambda x: np.isclose(np.hypot(x[0], x[1]), rr)


bcs = [fem.dirichletbc(fem.Constant(msh, val), fem.locate_dofs_geometrical(V, on(rr)), V)
       for rr, val in ((r0, T0), (r1, 0.0))]
Th = LinearProblem(a, L, bcs=bcs, petsc_options={"ksp_type": "preonly", "pc_type": "lu"}).solve()
x = ufl.SpatialCoordinate(msh)
T_exact = T0 * ufl.ln(r1 / ufl.sqrt(x[0] ** 2 + x[1] ** 2)) / np.log(r1 / r0)  # Eq. 28
e = fem.assemble_scalar(fem.form((Th - T_exact) ** 2 * ufl.dx))
nrm = fem.assemble_scalar(fem.form(T_exact ** 2 * ufl.dx))
e, nrm = (msh.comm.allreduce(v, op=MPI.SUM) for v in (e, nrm))
if msh.comm.rank == 0:
    print("placeholder demo: steady heat conduction in the hollow disk (Eq. 28), "
          f"{n}x{n} quadrilaterals on a quarter, P2")
    print(f"relative L2 error of T: {np.sqrt(e / nrm):.3e}")
