"""The granular bar of the paper's §3.1: 1 m x 0.1 m, 10 x 1 quadrilaterals."""

from __future__ import annotations

from mpi4py import MPI

from . import rectangle
from .rectangle import BOTTOM, LEFT, RIGHT, TAGS, TOP  # noqa: F401 - the bar's tag names


def build(nx: int = 10, ny: int = 1, length: float = 1.0, height: float = 0.1,
          order: int = 1, comm: MPI.Comm = MPI.COMM_WORLD, cell: str = "quadrilateral"):
    """Structured quadrilateral (or ``cell="triangle"``) mesh of the bar; returns
    (mesh, cell_tags, facet_tags) with facet tags LEFT=1 (x=0), RIGHT=2 (x=length),
    BOTTOM=3, TOP=4 (:func:`meshes.rectangle.build`)."""
    return rectangle.build(nx, ny, length, height, order, comm, cell, name="bar")
