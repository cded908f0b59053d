"""The granular column of the paper's §4: 1 m x 1 m, 8 x 8 quadrilaterals."""

from __future__ import annotations

from mpi4py import MPI

from ._gmsh import gmsh_model, structured_rectangle, to_dolfinx

LEFT, RIGHT, BOTTOM, TOP = 1, 2, 3, 4
TAGS = {"LEFT": LEFT, "RIGHT": RIGHT, "BOTTOM": BOTTOM, "TOP": TOP}


def build(n: int = 8, width: float = 1.0, height: float = 1.0, order: int = 1,
          comm: MPI.Comm = MPI.COMM_WORLD, cell: str = "quadrilateral"):
    """Structured n x n quadrilateral mesh of the column; returns (mesh, cell_tags,
    facet_tags) with LEFT=1, RIGHT=2, BOTTOM=3, TOP=4."""
    with gmsh_model("column", comm) as gmsh:
        if gmsh is not None:
            structured_rectangle(gmsh, width, height, n, n, TAGS, order, cell)
        return to_dolfinx(comm)
