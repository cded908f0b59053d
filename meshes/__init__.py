"""Gmsh mesh generators for the paper's cases, importable as functions.

``rectangle.build(nx, ny, lx, ly)`` meshes any tagged rectangle (LEFT, RIGHT, BOTTOM,
TOP); ``bar``, ``column`` and ``hollow_disk`` are the paper's. Each module has a
``build(...) -> (mesh, cell_tags, facet_tags)`` function (collective on ``comm``; the
gmsh model is built on rank 0 and distributed by :func:`dolfinx.io.gmshio.model_to_mesh`)
and names its physical facet tags as module constants.
"""
