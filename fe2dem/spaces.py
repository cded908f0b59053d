"""Function spaces of the macro problem and the Gauss-point (quadrature) fields.

The displacement ``V`` (vector) and the temperature ``W`` (scalar) live on the same mesh
and use the same element family; the default is the paper's 8-node serendipity
quadrilateral (``("S", 2)``) with 2x2 Gauss points, and in 3D the 20-node serendipity
hexahedron with 2x2x2 points (Lagrange on tetrahedra and hexahedra as options). Every material quantity lives at the
Gauss points, in quadrature-space Functions built with
:func:`basix.ufl.quadrature_element` of the same degree and scheme as the measure
``dx`` used in every form that touches them.

Array layout of Gauss-point data exchanged with materials: ``(n_points, *shape)`` with
``n_points = n_owned_cells * points_per_cell``, cell-major (local cell order), then point,
then component. Values at Gauss points are obtained by evaluating
:class:`dolfinx.fem.Expression` on the owned cells, never by projection.
"""

from __future__ import annotations

import basix
import basix.ufl
import numpy as np
import ufl
from dolfinx import fem, mesh as dmesh
from mpi4py import MPI

#: Quadrature degree that gives the "natural" rule of each (cell, family, degree).
#: Serendipity 2 on quads: 2x2 Gauss points (the paper's pairing). Lagrange 2 on
#: quads (9 nodes) needs 3x3 points (degree 4) to avoid spurious modes (docs/physics.md).
_DEFAULT_QDEG = {
    ("quadrilateral", "S", 1): 2, ("quadrilateral", "S", 2): 2,
    ("quadrilateral", "Lagrange", 1): 2, ("quadrilateral", "Lagrange", 2): 4,
    ("quadrilateral", "Q", 1): 2, ("quadrilateral", "Q", 2): 4,
    ("triangle", "Lagrange", 1): 2, ("triangle", "Lagrange", 2): 2,
    ("triangle", "P", 1): 2, ("triangle", "P", 2): 2,
    # 3D: serendipity 2 on hexahedra with 2x2x2 points (as C3D20R), Lagrange 2 (27
    # nodes) with 3x3x3; tetrahedra: the exact rule of the stiffness
    ("hexahedron", "S", 1): 2, ("hexahedron", "S", 2): 2,
    ("hexahedron", "Lagrange", 1): 2, ("hexahedron", "Lagrange", 2): 4,
    ("hexahedron", "Q", 1): 2, ("hexahedron", "Q", 2): 4,
    ("tetrahedron", "Lagrange", 1): 2, ("tetrahedron", "Lagrange", 2): 2,
    ("tetrahedron", "P", 1): 2, ("tetrahedron", "P", 2): 2,
}


def default_quadrature_degree(cell: str, family: str, degree: int) -> int:
    """Quadrature degree used by default for ``family``/``degree`` on ``cell``."""
    try:
        return _DEFAULT_QDEG[(cell, family, degree)]
    except KeyError:
        return 2 * degree


class Spaces:
    """Displacement and temperature spaces plus Gauss-point bookkeeping.

    Parameters
    ----------
    mesh : dolfinx.mesh.Mesh
        2D mesh of quadrilaterals or triangles, or 3D mesh of hexahedra or tetrahedra
        (any geometry order).
    family : str
        ``"S"`` (serendipity, quadrilaterals and hexahedra only) or ``"Lagrange"``.
    degree : int
        Polynomial degree of ``u`` and ``T``.
    quadrature_degree : int, optional
        Degree of the Gauss rule; default from :func:`default_quadrature_degree`.

    Attributes
    ----------
    dim : int
        Geometric (and topological) dimension, 2 or 3.
    V, W : dolfinx.fem.FunctionSpace
        Displacement (vector) and temperature (scalar) spaces.
    dx : ufl.Measure
        Cell measure with the Gauss rule of the quadrature spaces.
    n_cells, points_per_cell, n_points : int
        Owned cells, Gauss points per cell and owned Gauss points of this process.
    """

    def __init__(self, mesh: dmesh.Mesh, family: str = "S", degree: int = 2,
                 quadrature_degree: int | None = None):
        self.mesh = mesh
        cell = mesh.topology.cell_name()
        if family == "S" and cell not in ("quadrilateral", "hexahedron"):
            raise ValueError("serendipity elements need a quadrilateral or hexahedral mesh")
        self.family, self.degree, self.cell = family, degree, cell
        gdim = mesh.geometry.dim
        if gdim not in (2, 3) or gdim != mesh.topology.dim:
            raise ValueError(f"fe2dem needs a 2D or 3D mesh whose geometric and topological "
                             f"dimensions agree, got {gdim} and {mesh.topology.dim}")
        self.dim = gdim
        self.V = fem.functionspace(mesh, (family, degree, (gdim,)))
        self.W = fem.functionspace(mesh, (family, degree))
        self.quadrature_degree = (default_quadrature_degree(cell, family, degree)
                                  if quadrature_degree is None else quadrature_degree)
        bcell = getattr(basix.CellType, cell)
        self.points, self.weights = basix.make_quadrature(bcell, self.quadrature_degree)
        self.points_per_cell = self.points.shape[0]
        tdim = mesh.topology.dim
        self.n_cells = mesh.topology.index_map(tdim).size_local
        self.cells = np.arange(self.n_cells, dtype=np.int32)
        self.n_points = self.n_cells * self.points_per_cell
        self.dx = ufl.Measure("dx", domain=mesh, metadata={
            "quadrature_degree": self.quadrature_degree, "quadrature_scheme": "default"})
        self._Q: dict[tuple, fem.FunctionSpace] = {}
        self._x = None
        mesh.topology.create_connectivity(tdim - 1, tdim)

    # -- quadrature functions ------------------------------------------------------
    def quadrature_space(self, shape: tuple = ()) -> fem.FunctionSpace:
        """Quadrature space of value ``shape`` (cached)."""
        shape = tuple(shape)
        if shape not in self._Q:
            el = basix.ufl.quadrature_element(self.cell, value_shape=shape,
                                              scheme="default",
                                              degree=self.quadrature_degree)
            self._Q[shape] = fem.functionspace(self.mesh, el)
        return self._Q[shape]

    def quadrature_function(self, shape: tuple = (), name: str | None = None,
                            value: np.ndarray | float | None = None) -> fem.Function:
        """New Function at the Gauss points; ``value`` (n_points, *shape) or broadcastable."""
        f = fem.Function(self.quadrature_space(shape), name=name)
        if value is not None:
            set_values(self, f, np.broadcast_to(np.asarray(value, dtype=float),
                                                (self.n_points,) + tuple(shape)))
        return f

    # -- evaluation at Gauss points ------------------------------------------------
    def evaluate(self, expr: ufl.core.expr.Expr) -> np.ndarray:
        """Values of the UFL expression at the owned Gauss points, (n_points, *shape)."""
        shape = tuple(expr.ufl_shape)
        e = fem.Expression(expr, self.points)
        vals = e.eval(self.mesh, self.cells)
        return vals.reshape((self.n_points,) + shape)

    def expression(self, expr: ufl.core.expr.Expr) -> "GaussExpression":
        """Compiled expression to evaluate repeatedly (avoids re-compilation)."""
        return GaussExpression(self, expr)

    def gauss_points(self) -> np.ndarray:
        """Physical coordinates of the owned Gauss points, (n_points, d) (computed once;
        the mesh geometry must not move afterwards)."""
        if self._x is None:
            self._x = self.evaluate(ufl.SpatialCoordinate(self.mesh))
        return self._x.copy()

    def gauss_weights(self) -> np.ndarray:
        """Quadrature weight times |det J| at the owned Gauss points (area in 2D, volume
        in 3D), (n_points,)."""
        detJ = self.evaluate(abs(ufl.JacobianDeterminant(self.mesh)))
        return detJ * np.tile(self.weights, self.n_cells)

    def min_edge_length(self) -> float:
        """Global minimum edge length (chord between vertices) of the mesh [m]."""
        m = self.mesh
        m.topology.create_entities(1)
        m.topology.create_connectivity(1, m.topology.dim)
        n_edges = m.topology.index_map(1).size_local
        h = m.h(1, np.arange(n_edges, dtype=np.int32)) if n_edges else np.array([np.inf])
        return float(m.comm.allreduce(np.min(h), op=MPI.MIN))


def evaluate_at_points(f: fem.Function, points: np.ndarray) -> np.ndarray:
    """Values of ``f`` at physical ``points`` (m, d) (collective; each point evaluated
    in one cell of the process that finds it first, results shared): (m, *value_shape).
    Points outside the mesh give NaN."""
    from dolfinx import geometry
    mesh = f.function_space.mesh
    d = mesh.geometry.dim
    points = np.asarray(points, dtype=float).reshape(-1, d)
    pts = np.zeros((len(points), 3))
    pts[:, :d] = points
    tree = geometry.bb_tree(mesh, mesh.topology.dim,
                            np.arange(mesh.topology.index_map(mesh.topology.dim).size_local,
                                      dtype=np.int32))
    cells = geometry.compute_colliding_cells(mesh, geometry.compute_collisions_points(tree, pts),
                                             pts)
    size = int(np.prod(f.ufl_shape)) if f.ufl_shape else 1
    vals = np.zeros((len(pts), size))
    found = np.zeros(len(pts))
    for i in range(len(pts)):
        c = cells.links(i)
        if len(c):
            vals[i] = f.eval(pts[i], c[:1])
            found[i] = 1.0
    comm = mesh.comm
    first = np.zeros(len(pts))
    rank_found = np.where(found > 0, comm.rank, comm.size)
    owner = np.empty_like(rank_found)
    comm.Allreduce(rank_found, owner, op=MPI.MIN)      # element-wise (buffer) minimum
    first[:] = (owner == comm.rank)
    vals = comm.allreduce(vals * first[:, None], op=MPI.SUM)
    vals[owner == comm.size] = np.nan
    return vals.reshape((len(pts),) + tuple(f.ufl_shape))


class GaussExpression:
    """A UFL expression compiled once and evaluated at the owned Gauss points."""

    def __init__(self, spaces: Spaces, expr):
        self.spaces = spaces
        self.shape = tuple(expr.ufl_shape)
        self._e = fem.Expression(expr, spaces.points)

    def __call__(self) -> np.ndarray:
        s = self.spaces
        return self._e.eval(s.mesh, s.cells).reshape((s.n_points,) + self.shape)


def _block_dofs(spaces: Spaces, f: fem.Function) -> np.ndarray:
    """Indices into ``f.x.array`` of owned-cell values, in (cell, point, comp) order."""
    Q = f.function_space
    bs = Q.dofmap.bs
    cell_dofs = Q.dofmap.list[: spaces.n_cells]            # (n_cells, points)
    idx = (cell_dofs[:, :, None] * bs + np.arange(bs)[None, None, :])
    return idx.reshape(-1)


def set_values(spaces: Spaces, f: fem.Function, values: np.ndarray) -> None:
    """Copy ``values`` (n_points, *shape) into the quadrature Function ``f``; ghost values
    are updated by ``scatter_forward``."""
    values = np.asarray(values, dtype=f.x.array.dtype)
    idx = _block_dofs(spaces, f)
    if values.size != idx.size:
        raise ValueError(f"expected {idx.size} values for {f.name!r} "
                         f"({spaces.n_points} points), got shape {values.shape}")
    f.x.array[idx] = values.reshape(-1)
    f.x.scatter_forward()


def get_values(spaces: Spaces, f: fem.Function) -> np.ndarray:
    """Values of the quadrature Function ``f`` at the owned Gauss points,
    (n_points, *value_shape)."""
    shape = tuple(f.ufl_shape)
    return f.x.array[_block_dofs(spaces, f)].reshape((spaces.n_points,) + shape).copy()
