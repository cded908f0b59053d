"""Cell partitioners that balance the DEM work between MPI ranks.

In FEM x DEM nearly all of the run time is spent in the RVEs, and an RVE's cost grows
with its loading: in the hollow disk the RVEs at the hot inner wall take 3-6 times the
DEM steps of those near the outer one. A graph partitioner gives every rank the same
number of cells but may give one rank more of the inner wall than another.

:func:`sectors` is a geometric partitioner for scenes that are (nearly) axisymmetric:
cells are sorted by the polar angle of their vertex mean about a centre and cut into
pieces of equal cell count, so that every rank holds the same share of every radius and
therefore the same DEM work, whatever the radial profile of the loading. The cuts are
radial lines, ``n_radial`` facets each: as few as a graph partitioner's for a thick ring.

A partitioner is handed to :func:`meshes._gmsh.to_dolfinx` as a factory
``factory(nodes) -> partitioner``: ``nodes`` are the gmsh node coordinates (rank 0 only,
``None`` elsewhere), in the numbering the cells use when DOLFINx calls the partitioner.
"""

from __future__ import annotations

import numpy as np


def sectors(centre=(0.0, 0.0)):
    """Factory of the angular-sector partitioner about ``centre`` (see the module
    docstring).

    Returns
    -------
    callable
        ``factory(nodes)`` giving a DOLFINx cell partitioner
        ``(comm, nparts, cell_types, cells) -> AdjacencyList_int32`` (one owner per
        cell, no ghosts).
    """
    cx, cy = (float(c) for c in centre)

    def factory(nodes):
        def partition(comm, nparts, cell_types, cells):
            from dolfinx.cpp.graph import AdjacencyList_int32
            from dolfinx.cpp.mesh import cell_num_vertices
            nv = cell_num_vertices(cell_types[0])
            topo = np.asarray(cells[0], dtype=np.int64).reshape(-1, nv)
            n = topo.shape[0]
            dest = np.zeros(n, dtype=np.int32)
            if n:
                if nodes is None:
                    raise RuntimeError("sectors partitioner: cells on a rank without the "
                                       "node coordinates (the mesh must come from rank 0)")
                mid = nodes[topo, :2].mean(axis=1)
                angle = np.arctan2(mid[:, 1] - cy, mid[:, 0] - cx)
                order = np.lexsort((np.arange(n), angle))     # stable: ties by cell index
                dest[order] = (np.arange(n, dtype=np.int64) * nparts // n).astype(np.int32)
            return AdjacencyList_int32(dest.reshape(-1, 1))
        return partition

    return factory
