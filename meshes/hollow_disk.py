"""The thick-walled hollow disk of the paper's §3.2 (r0 = 0.5 m, r1 = 5 m, full disk).

Structured quadrilaterals: ``n_circ`` cells around, ``n_radial`` cells through the wall,
graded geometrically so that the radial size grows by the factor ``grading`` from the
inner to the outer surface (finest at r0). The defaults give the paper's 400 cells
(radial x circumferential 0.11 x 0.08 m at r0 to 1.09 x 0.79 m at r1; the paper's
unstructured mesh: 0.06 x 0.09 m to 0.58 x 1.33 m); they reproduce the errors quoted in
docs/physics.md §2 (T: 3.3e-3 straight, 2.6e-4 curved).
``order=2`` gives curved (second-order, 9-node) cells whose nodes lie on the circles.
"""

from __future__ import annotations

import numpy as np
from mpi4py import MPI

from ._gmsh import check_cell, gmsh_model, to_dolfinx
from .partition import sectors

INNER, OUTER = 1, 2
TAGS = {"INNER": INNER, "OUTER": OUTER}


def build(n_radial: int = 10, n_circ: int = 40, r0: float = 0.5, r1: float = 5.0,
          order: int = 1, grading: float = 0.58 / 0.06, comm: MPI.Comm = MPI.COMM_WORLD,
          cell: str = "quadrilateral", partition: str = "sectors"):
    """Return (mesh, cell_tags, facet_tags) with facet tags INNER=1 (r = r0) and
    OUTER=2 (r = r1); ``n_radial * n_circ`` quadrilaterals (or twice as many triangles
    with ``cell="triangle"``), ``n_circ >= 3``.

    ``partition``: "sectors" (default) gives each MPI rank an angular sector of equal
    cell count, hence the same share of every radius and the same DEM work
    (:func:`meshes.partition.sectors`); "graph": DOLFINx's graph partitioner."""
    if n_circ < 3 or n_radial < 1:
        raise ValueError("hollow disk needs n_circ >= 3 and n_radial >= 1")
    if partition not in ("sectors", "graph"):
        raise ValueError(f"partition must be 'sectors' or 'graph', got {partition!r}")
    with gmsh_model("hollow_disk", comm) as gmsh:
        if gmsh is not None:
            _geometry(gmsh, n_radial, n_circ, r0, r1, order, grading, cell)
        return to_dolfinx(comm, sectors() if partition == "sectors" else None)


def _geometry(gmsh, n_radial, n_circ, r0, r1, order, grading, cell):
    recombine = check_cell(cell)
    geo = gmsh.model.geo
    n_sec = 4 if n_circ >= 4 else 3                 # every arc spans less than pi
    counts = np.full(n_sec, n_circ // n_sec)
    counts[: n_circ % n_sec] += 1
    angles = np.concatenate([[0.0], np.cumsum(counts)]) * 2 * np.pi / n_circ
    c = geo.addPoint(0, 0, 0)
    pin = [geo.addPoint(r0 * np.cos(a), r0 * np.sin(a), 0) for a in angles[:-1]]
    pout = [geo.addPoint(r1 * np.cos(a), r1 * np.sin(a), 0) for a in angles[:-1]]
    q = grading ** (1.0 / max(n_radial - 1, 1)) if n_radial > 1 else 1.0
    radial = [geo.addLine(pin[i], pout[i]) for i in range(n_sec)]
    inner, outer, surfs = [], [], []
    for i in range(n_sec):
        j = (i + 1) % n_sec
        a_in = geo.addCircleArc(pin[i], c, pin[j])
        a_out = geo.addCircleArc(pout[i], c, pout[j])
        loop = geo.addCurveLoop([radial[i], a_out, -radial[j], -a_in])
        s = geo.addPlaneSurface([loop])
        for a in (a_in, a_out):
            geo.mesh.setTransfiniteCurve(a, int(counts[i]) + 1)
        inner.append(a_in)
        outer.append(a_out)
        surfs.append((s, [pin[i], pout[i], pout[j], pin[j]]))
    for r in radial:
        geo.mesh.setTransfiniteCurve(r, n_radial + 1, "Progression", q)
    for s, corners in surfs:
        geo.mesh.setTransfiniteSurface(s, "Left", corners)
        if recombine:
            geo.mesh.setRecombine(2, s)
    geo.synchronize()
    gmsh.model.addPhysicalGroup(2, [s for s, _ in surfs], 1, name="domain")
    gmsh.model.addPhysicalGroup(1, inner, INNER, name="INNER")
    gmsh.model.addPhysicalGroup(1, outer, OUTER, name="OUTER")
    gmsh.model.mesh.generate(2)
    if order > 1:
        gmsh.model.mesh.setOrder(order)
