"""Shared gmsh plumbing: start/stop gmsh on rank 0 and hand the model to DOLFINx."""

from __future__ import annotations

import contextlib

from mpi4py import MPI


@contextlib.contextmanager
def gmsh_model(name: str, comm: MPI.Comm, verbose: bool = False):
    """Yield the gmsh module on rank 0 (None elsewhere) with a fresh model ``name``;
    finalize afterwards only if this context initialised gmsh."""
    import gmsh
    started = False
    if comm.rank == 0:
        if not gmsh.isInitialized():
            gmsh.initialize(interruptible=False)
            started = True
        gmsh.option.setNumber("General.Terminal", 1 if verbose else 0)
        gmsh.model.add(name)
        gmsh.model.setCurrent(name)
    try:
        yield gmsh if comm.rank == 0 else None
    finally:
        if comm.rank == 0:
            gmsh.model.remove()
            if started:
                gmsh.finalize()


def to_dolfinx(comm: MPI.Comm, partition=None, gdim: int = 2):
    """Distribute the current gmsh model (built on rank 0) as a DOLFINx mesh of
    dimension ``gdim``.

    ``partition``: ``None`` (DOLFINx's graph partitioner) or a factory
    ``partition(nodes) -> partitioner`` from :mod:`meshes.partition`; ``nodes`` are the
    gmsh node coordinates on rank 0 (``None`` elsewhere)."""
    import gmsh
    from dolfinx.io import gmshio
    model = gmsh.model if comm.rank == 0 else None
    partitioner = None
    if partition is not None:
        nodes = gmshio.extract_geometry(model) if comm.rank == 0 else None
        partitioner = partition(nodes)
    mesh, cell_tags, facet_tags = gmshio.model_to_mesh(model, comm, 0, gdim=gdim,
                                                       partitioner=partitioner)
    mesh.topology.create_connectivity(mesh.topology.dim - 1, mesh.topology.dim)
    return mesh, cell_tags, facet_tags


def check_cell(cell: str) -> bool:
    """True for quadrilaterals (recombine), False for triangles; refuse anything else."""
    if cell not in ("quadrilateral", "triangle"):
        raise ValueError(f"cell must be 'quadrilateral' or 'triangle', got {cell!r}")
    return cell == "quadrilateral"


def structured_rectangle(gmsh, lx: float, ly: float, nx: int, ny: int, tags: dict,
                         order: int = 1, cell: str = "quadrilateral"):
    """Transfinite mesh of [0, lx] x [0, ly] (quadrilaterals, or each split into 2
    triangles) with physical facet groups ``tags`` = {"LEFT": i, "RIGHT": j,
    "BOTTOM": k, "TOP": l} and cell group 1."""
    recombine = check_cell(cell)
    geo = gmsh.model.geo
    p = [geo.addPoint(0, 0, 0), geo.addPoint(lx, 0, 0), geo.addPoint(lx, ly, 0),
         geo.addPoint(0, ly, 0)]
    bottom, right = geo.addLine(p[0], p[1]), geo.addLine(p[1], p[2])
    top, left = geo.addLine(p[2], p[3]), geo.addLine(p[3], p[0])
    loop = geo.addCurveLoop([bottom, right, top, left])
    surf = geo.addPlaneSurface([loop])
    for c, n in ((bottom, nx), (top, nx), (left, ny), (right, ny)):
        geo.mesh.setTransfiniteCurve(c, n + 1)
    geo.mesh.setTransfiniteSurface(surf, "Left", p)
    if recombine:
        geo.mesh.setRecombine(2, surf)
    geo.synchronize()
    gmsh.model.addPhysicalGroup(2, [surf], 1, name="domain")
    for name, curve in (("LEFT", left), ("RIGHT", right), ("BOTTOM", bottom), ("TOP", top)):
        gmsh.model.addPhysicalGroup(1, [curve], tags[name], name=name)
    gmsh.model.mesh.generate(2)
    if order > 1:
        gmsh.model.mesh.setOrder(order)
