"""The granular column of the paper's §4: 1 m x 1 m, 8 x 8 quadrilaterals."""

from __future__ import annotations

from mpi4py import MPI

from . import rectangle
from .rectangle import BOTTOM, LEFT, RIGHT, TAGS, TOP  # noqa: F401 - the column's tag names


def build(n: int = 8, width: float = 1.0, height: float = 1.0, order: int = 1,
          comm: MPI.Comm = MPI.COMM_WORLD, cell: str = "quadrilateral"):
    """Structured n x n quadrilateral mesh of the column; returns (mesh, cell_tags,
    facet_tags) with LEFT=1, RIGHT=2, BOTTOM=3, TOP=4 (:func:`meshes.rectangle.build`)."""
    return rectangle.build(n, n, width, height, order, comm, cell, name="column")
