"""A tagged rectangle [0, lx] x [0, ly]: the mesh of a user's own scene in one call.

    from meshes import rectangle
    mesh, cells, facets = rectangle.build(8, 8, 1.0, 1.0)
    Temperature(rectangle.LEFT, 50.0), Roller(rectangle.BOTTOM, 1), ...

Structured (transfinite) quadrilaterals, or each split into two triangles, made by gmsh
on rank 0 and distributed by DOLFINx (:func:`meshes._gmsh.to_dolfinx`). The facet tags
are exact: each side of the rectangle is its own gmsh curve.
"""

from __future__ import annotations

from mpi4py import MPI

from ._gmsh import gmsh_model, structured_rectangle, to_dolfinx

#: facet tags: x = 0, x = lx, y = 0, y = ly
LEFT, RIGHT, BOTTOM, TOP = 1, 2, 3, 4
TAGS = {"LEFT": LEFT, "RIGHT": RIGHT, "BOTTOM": BOTTOM, "TOP": TOP}


def build(nx: int, ny: int, lx: float = 1.0, ly: float = 1.0, order: int = 1,
          comm: MPI.Comm = MPI.COMM_WORLD, cell: str = "quadrilateral", name: str = "rectangle"):
    """Mesh ``nx`` x ``ny`` cells on [0, lx] x [0, ly] [m].

    Parameters
    ----------
    nx, ny : int
        Cells along x and y, >= 1.
    lx, ly : float
        Side lengths [m], > 0.
    order : int
        Geometry order (2: nine-node quadrilaterals).
    comm : MPI.Comm
        The mesh's communicator (collective).
    cell : str
        ``"quadrilateral"`` or ``"triangle"``.
    name : str
        Name of the gmsh model.

    Returns
    -------
    (mesh, cell_tags, facet_tags)
        A DOLFINx mesh, its cell tags (1 everywhere) and facet tags LEFT=1 (x = 0),
        RIGHT=2 (x = lx), BOTTOM=3 (y = 0), TOP=4 (y = ly).
    """
    if int(nx) != nx or int(ny) != ny or nx < 1 or ny < 1:
        raise ValueError(f"rectangle needs integers nx, ny >= 1, got nx = {nx}, ny = {ny}")
    if not (lx > 0 and ly > 0):
        raise ValueError(f"rectangle needs side lengths lx, ly > 0, got {lx}, {ly}")
    with gmsh_model(name, comm) as gmsh:
        if gmsh is not None:
            structured_rectangle(gmsh, lx, ly, int(nx), int(ny), TAGS, order, cell)
        return to_dolfinx(comm)
