"""An octant of the thick-walled hollow sphere (r0 <= r <= r1, x, y, z >= 0) in hexahedra.

The 3D counterpart of :mod:`meshes.hollow_disk`. The octant of each sphere is cut into
three curved quadrilateral patches (the "cubed sphere": the radial projections of the
three faces x = 1, y = 1, z = 1 of the unit cube's corner), each with ``n_circ x n_circ``
cells, and the wall into ``n_radial`` layers graded geometrically (finest at r0): ``3
n_circ^2 n_radial`` hexahedra. Every patch edge is a great-circle arc, so the sides of the
three blocks are planes (x = y, y = z, x = z or a coordinate plane). ``order=2`` gives
curved 27-node cells whose nodes lie on the spheres.

Facet tags: INNER (r = r0), OUTER (r = r1) and the symmetry planes X0 (x = 0), Y0, Z0,
where rollers hold the normal displacement.
"""

from __future__ import annotations

import numpy as np
from mpi4py import MPI

from ._gmsh import gmsh_model, to_dolfinx

INNER, OUTER, X0, Y0, Z0 = 1, 2, 3, 4, 5
TAGS = {"INNER": INNER, "OUTER": OUTER, "X0": X0, "Y0": Y0, "Z0": Z0}

#: corners of the three patches on the unit cube's corner faces: patch a is the face
#: x_a = 1, its corners (cube points) in order around it
_PATCHES = (((1, 0, 0), (1, 1, 0), (1, 1, 1), (1, 0, 1)),
            ((0, 1, 0), (0, 1, 1), (1, 1, 1), (1, 1, 0)),
            ((0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)))


def build(n_radial: int = 12, n_circ: int = 4, r0: float = 0.5, r1: float = 5.0,
          order: int = 2, grading: float = 12.0, comm: MPI.Comm = MPI.COMM_WORLD):
    """Return (mesh, cell_tags, facet_tags) of the octant (``3 n_circ^2 n_radial``
    hexahedra; the defaults give 576, graded for T ~ 1/r: T to 8e-4 and the thermal
    stresses to 1.2e-3 of their maximum with 20-node hexahedra) with the facet tags of
    the module doc.

    ``grading``: ratio of the outer to the inner radial cell size."""
    if n_radial < 1 or n_circ < 1:
        raise ValueError("hollow sphere needs n_radial >= 1 and n_circ >= 1")
    if not (0 < r0 < r1):
        raise ValueError(f"hollow sphere needs 0 < r0 < r1, got r0={r0}, r1={r1}")
    if order not in (1, 2):
        raise ValueError(f"order must be 1 or 2, got {order}")
    with gmsh_model("hollow_sphere", comm) as gmsh:
        if gmsh is not None:
            _geometry(gmsh, n_radial, n_circ, r0, r1, order, grading)
        return to_dolfinx(comm, gdim=3)


def _geometry(gmsh, n_radial, n_circ, r0, r1, order, grading):
    geo = gmsh.model.geo
    centre = geo.addPoint(0, 0, 0)
    cube = sorted({c for patch in _PATCHES for c in patch})
    pts = {}                                       # (cube point, shell) -> gmsh point
    for c in cube:
        u = np.array(c, dtype=float) / np.linalg.norm(c)
        for shell, r in enumerate((r0, r1)):
            pts[c, shell] = geo.addPoint(*(r * u))
    arcs, radial = {}, {}

    def arc(a, b, shell):                          # great-circle arc, oriented a -> b
        key = (min(a, b), max(a, b), shell)
        if key not in arcs:
            arcs[key] = geo.addCircleArc(pts[key[0], shell], centre, pts[key[1], shell])
            geo.mesh.setTransfiniteCurve(arcs[key], n_circ + 1)
        return arcs[key] if (a, b) == key[:2] else -arcs[key]

    q = grading ** (1.0 / max(n_radial - 1, 1)) if n_radial > 1 else 1.0
    for c in cube:
        radial[c] = geo.addLine(pts[c, 0], pts[c, 1])
        geo.mesh.setTransfiniteCurve(radial[c], n_radial + 1, "Progression", q)
    sides, shells, volumes = {}, {0: [], 1: []}, []
    for patch in _PATCHES:
        faces = []
        for shell in (0, 1):
            loop = geo.addCurveLoop([arc(patch[k], patch[(k + 1) % 4], shell)
                                     for k in range(4)])
            s = geo.addSurfaceFilling([loop], sphereCenterTag=centre)
            geo.mesh.setTransfiniteSurface(s, "Left", [pts[c, shell] for c in patch])
            geo.mesh.setRecombine(2, s)
            shells[shell].append(s)
            faces.append(s)
        for k in range(4):
            a, b = patch[k], patch[(k + 1) % 4]
            key = (min(a, b), max(a, b))
            if key not in sides:
                loop = geo.addCurveLoop([arc(a, b, 0), radial[b], -arc(a, b, 1), -radial[a]])
                sides[key] = geo.addPlaneSurface([loop])
                geo.mesh.setTransfiniteSurface(sides[key], "Left",
                                               [pts[a, 0], pts[b, 0], pts[b, 1], pts[a, 1]])
                geo.mesh.setRecombine(2, sides[key])
            faces.append(sides[key])
        vol = geo.addVolume([geo.addSurfaceLoop(faces)])
        geo.mesh.setTransfiniteVolume(vol, [pts[c, 0] for c in patch] + [pts[c, 1] for c in patch])
        geo.mesh.setRecombine(3, vol)
        volumes.append(vol)
    geo.synchronize()
    gmsh.model.addPhysicalGroup(3, volumes, 1, name="domain")
    gmsh.model.addPhysicalGroup(2, shells[0], INNER, name="INNER")
    gmsh.model.addPhysicalGroup(2, shells[1], OUTER, name="OUTER")
    for axis, tag, name in ((0, X0, "X0"), (1, Y0, "Y0"), (2, Z0, "Z0")):
        on = [s for (a, b), s in sides.items() if a[axis] == 0 and b[axis] == 0]
        gmsh.model.addPhysicalGroup(2, on, tag, name=name)
    gmsh.model.mesh.generate(3)
    if order > 1:
        gmsh.model.mesh.setOrder(order)
