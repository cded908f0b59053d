"""Poisson problem -div(grad u) = f on the unit square with serendipity degree-2 elements.

Usable as a module (``solve_poisson``) and as a script (``mpirun -n 2 python poisson_s2.py 8``
prints ``error=...``).
"""

import sys

import numpy as np
import ufl
from dolfinx import fem, mesh
from dolfinx.fem.petsc import LinearProblem
from mpi4py import MPI


def solve_poisson(comm, n):
    """Return the L2 error of S2 for the exact solution sin(pi x) sin(pi y) on n x n quads."""
    msh = mesh.create_unit_square(comm, n, n, mesh.CellType.quadrilateral)
    V = fem.functionspace(msh, ("S", 2))
    x = ufl.SpatialCoordinate(msh)
    u_exact = ufl.sin(ufl.pi * x[0]) * ufl.sin(ufl.pi * x[1])
    f = 2 * ufl.pi**2 * u_exact
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    a = ufl.inner(ufl.grad(u), ufl.grad(v)) * ufl.dx
    L = f * v * ufl.dx
    msh.topology.create_connectivity(1, 2)
    facets = mesh.exterior_facet_indices(msh.topology)
    dofs = fem.locate_dofs_topological(V, 1, facets)
    zero = fem.Function(V)  # serendipity dofs are not point values: no Constant BC
    bc = fem.dirichletbc(zero, dofs)
    uh = LinearProblem(a, L, bcs=[bc], petsc_options={"ksp_type": "preonly", "pc_type": "lu"}).solve()
    err2 = fem.assemble_scalar(fem.form((uh - u_exact) ** 2 * ufl.dx(metadata={"quadrature_degree": 8})))
    return float(np.sqrt(comm.allreduce(err2, op=MPI.SUM)))


if __name__ == "__main__":
    e = solve_poisson(MPI.COMM_WORLD, int(sys.argv[1]) if len(sys.argv) > 1 else 8)
    if MPI.COMM_WORLD.rank == 0:
        print(f"error={e:.17e}")
