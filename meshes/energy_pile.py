"""A quarter of an energy pile in a cylinder of soil (x, y >= 0, ground surface z = 0).

The pile (radius ``r_pile``, length ``length``) and the soil around and below it (radius
``r_soil``, depth ``depth``) are meshed in hexahedra by extruding a quarter-disk "O-grid"
downwards: a square core of side ``core r_pile``, two curved blocks up to the pile's
surface and two blocks of soil out to ``r_soil`` (``n_soil`` cells, graded finer near the
pile); ``n_core`` cells along the core's edges and each quarter arc. Layers: ``n_pile``
through the pile's length and ``n_below`` below its toe (graded finer at the toe).

Cell tags: PILE (the pile's cells) and SOIL. Facet tags: TOP (the ground surface z = 0
around the pile), BOTTOM (z = -depth),
OUTER (r = r_soil), X0 (x = 0) and Y0 (y = 0) where symmetry rollers hold the quarter,
SHAFT (the pile-soil interface r = r_pile, -length < z < 0, an interior surface) and
HEAD (the pile's top, z = 0, r < r_pile).
"""

from __future__ import annotations

import math

from mpi4py import MPI

from ._gmsh import gmsh_model, to_dolfinx

PILE, SOIL = 1, 2
TOP, BOTTOM, OUTER, X0, Y0, SHAFT, HEAD = 1, 2, 3, 4, 5, 6, 7
TAGS = {"TOP": TOP, "BOTTOM": BOTTOM, "OUTER": OUTER, "X0": X0, "Y0": Y0, "SHAFT": SHAFT,
        "HEAD": HEAD}


def build(r_pile: float = 0.5, length: float = 10.0, r_soil: float = 5.0, depth: float = 15.0,
          n_core: int = 2, n_soil: int = 4, n_pile: int = 5, n_below: int = 2,
          order: int = 1, comm: MPI.Comm = MPI.COMM_WORLD):
    """Return (mesh, cell_tags, facet_tags) with the tags of the module doc:
    ``(3 n_core^2 + 2 n_core n_soil) (n_pile + n_below)`` hexahedra (the defaults: 196,
    60 of them in the pile)."""
    if not (0 < r_pile < r_soil and 0 < length < depth):
        raise ValueError("energy pile needs 0 < r_pile < r_soil and 0 < length < depth, got "
                         f"r_pile={r_pile}, r_soil={r_soil}, length={length}, depth={depth}")
    if min(n_core, n_soil, n_pile, n_below) < 1:
        raise ValueError("energy pile needs n_core, n_soil, n_pile, n_below >= 1")
    with gmsh_model("energy_pile", comm) as gmsh:
        if gmsh is not None:
            _geometry(gmsh, r_pile, length, r_soil, depth, (n_core, n_soil, n_pile, n_below),
                      order)
        return to_dolfinx(comm, gdim=3)


def _quarter_disk(geo, r_pile, r_soil, n_core, n_soil):
    """The O-grid of the quarter disk at z = 0: (pile surfaces, soil surfaces, shaft
    curves, outer curves, x0 curves, y0 curves)."""
    a = 0.5 * r_pile                                   # the core square's side
    c45 = math.cos(math.pi / 4)
    o = geo.addPoint(0, 0, 0)
    core = [geo.addPoint(a, 0, 0), geo.addPoint(a, a, 0), geo.addPoint(0, a, 0)]
    ring = [[geo.addPoint(r, 0, 0), geo.addPoint(r * c45, r * c45, 0), geo.addPoint(0, r, 0)]
            for r in (r_pile, r_soil)]
    line = geo.addLine
    c_x, c_d, c_y = line(o, core[0]), line(core[0], core[1]), line(core[1], core[2])
    c_y0 = line(core[2], o)
    arcs = [[geo.addCircleArc(p[0], o, p[1]), geo.addCircleArc(p[1], o, p[2])] for p in ring]
    spokes = [[line(core[k], ring[0][k]) for k in range(3)],
              [line(ring[0][k], ring[1][k]) for k in range(3)]]
    q = (r_soil / r_pile) ** (1.0 / n_soil) if n_soil > 1 else 1.0
    for curve in (c_x, c_d, c_y, c_y0, *arcs[0], *arcs[1], *spokes[0]):
        geo.mesh.setTransfiniteCurve(curve, n_core + 1)
    for curve in spokes[1]:
        geo.mesh.setTransfiniteCurve(curve, n_soil + 1, "Progression", q)
    surf = lambda loop: geo.addPlaneSurface([geo.addCurveLoop(loop)])    # noqa: E731
    pile = [surf([c_x, c_d, c_y, c_y0]),
            surf([spokes[0][0], arcs[0][0], -spokes[0][1], -c_d]),
            surf([spokes[0][1], arcs[0][1], -spokes[0][2], -c_y])]
    soil = [surf([spokes[1][0], arcs[1][0], -spokes[1][1], -arcs[0][0]]),
            surf([spokes[1][1], arcs[1][1], -spokes[1][2], -arcs[0][1]])]
    for s in pile + soil:
        geo.mesh.setTransfiniteSurface(s)
        geo.mesh.setRecombine(2, s)
    return pile, soil


def _geometry(gmsh, r_pile, length, r_soil, depth, counts, order):
    n_core, n_soil, n_pile, n_below = counts
    geo = gmsh.model.geo
    pile, soil = _quarter_disk(geo, r_pile, r_soil, n_core, n_soil)
    below = depth - length
    # graded layers below the toe: finest at the toe
    q = 2.0 ** (1.0 / max(n_below - 1, 1))
    h = [q ** k for k in range(n_below)]
    heights = [sum(h[: k + 1]) / sum(h) for k in range(n_below)]
    faces = {"top": [], "bottom": [], "outer": [], "x0": [], "y0": [], "shaft": [],
             "head": list(pile)}
    faces["top"] = list(soil)
    # all blocks extruded together, so that neighbouring blocks share their side faces
    upper = geo.extrude([(2, s) for s in pile + soil], 0, 0, -length, [n_pile], recombine=True)
    ends = [upper[k - 1] for k, (d, _) in enumerate(upper) if d == 3]
    lower = geo.extrude(ends, 0, 0, -below, [1] * n_below, heights, recombine=True)
    up_vol = [t for d, t in upper if d == 3]
    vol = {"pile": up_vol[: len(pile)],
           "soil": up_vol[len(pile):] + [t for d, t in lower if d == 3]}
    faces["bottom"] = [lower[k - 1][1] for k, (d, _) in enumerate(lower) if d == 3]
    geo.synchronize()
    model = gmsh.model
    _tag_faces(model, faces, r_pile, r_soil, length)
    model.addPhysicalGroup(3, vol["pile"], PILE, name="PILE")
    model.addPhysicalGroup(3, vol["soil"], SOIL, name="SOIL")
    model.addPhysicalGroup(2, faces["top"], TOP, name="TOP")
    model.addPhysicalGroup(2, faces["head"], HEAD, name="HEAD")
    for key, tag in (("bottom", BOTTOM), ("outer", OUTER), ("x0", X0), ("y0", Y0),
                     ("shaft", SHAFT)):
        model.addPhysicalGroup(2, faces[key], tag, name=key.upper())
    model.mesh.generate(3)
    if order > 1:
        model.mesh.setOrder(order)


def _tag_faces(model, faces, r_pile, r_soil, length):
    """Sort the side surfaces of the extruded blocks by where they lie."""
    tol = 1e-6 * r_soil
    known = {t for v in faces.values() for t in v}
    for _, s in model.getEntities(2):
        if s in known:
            continue
        x0, y0, z0, x1, y1, z1 = model.getBoundingBox(2, s)
        radii = _corner_radii(model, s)
        if max(abs(x0), abs(x1)) < tol:
            faces["x0"].append(s)
        elif max(abs(y0), abs(y1)) < tol:
            faces["y0"].append(s)
        elif max(abs(r - r_soil) for r in radii) < tol:
            faces["outer"].append(s)
        elif max(abs(r - r_pile) for r in radii) < tol and z0 > -length - tol:
            faces["shaft"].append(s)


def _corner_radii(model, s) -> list:
    """Distances to the z axis of the corner points of surface ``s``."""
    pts = model.getBoundary([(2, s)], combined=False, recursive=True)
    return [math.hypot(*model.getValue(0, t, [])[:2]) for _, t in pts]
