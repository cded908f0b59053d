"""meshes.rectangle: a tagged rectangle of any size, and the public API of a user scene."""

import numpy as np
import pytest

pytest.importorskip("dolfinx")

import fe2dem  # noqa: E402
from meshes import bar, column, rectangle  # noqa: E402


def test_rectangle_sides_are_tagged_exactly():
    mesh, cells, facets = rectangle.build(3, 2, 2.0, 0.5)
    assert mesh.comm.allreduce(mesh.topology.index_map(2).size_local) == 6
    assert set(cells.values) == {1}
    x = mesh.geometry.x
    mesh.topology.create_connectivity(1, 0)
    f2v = mesh.topology.connectivity(1, 0)
    for tag, axis, value, count in ((rectangle.LEFT, 0, 0.0, 2), (rectangle.RIGHT, 0, 2.0, 2),
                                    (rectangle.BOTTOM, 1, 0.0, 3), (rectangle.TOP, 1, 0.5, 3)):
        found = facets.find(tag)
        assert len(found) == count
        vertices = np.concatenate([f2v.links(f) for f in found])
        assert np.allclose(x[vertices, axis], value)


def test_rectangle_triangles_and_second_order():
    mesh, _, facets = rectangle.build(2, 2, cell="triangle", order=2)
    assert mesh.comm.allreduce(mesh.topology.index_map(2).size_local) == 8
    assert mesh.geometry.cmap.degree == 2 and len(facets.find(rectangle.TOP)) == 2


@pytest.mark.parametrize("args, match", [((0, 2), "nx, ny >= 1"), ((2, 1.5), "nx, ny >= 1"),
                                         ((2, 2, -1.0, 1.0), "lx, ly > 0")])
def test_rectangle_refuses_bad_sizes(args, match):
    with pytest.raises(ValueError, match=match):
        rectangle.build(*args)


def test_bar_and_column_are_rectangles_with_the_same_tags():
    for module in (bar, column):
        assert (module.LEFT, module.RIGHT, module.BOTTOM, module.TOP) == (1, 2, 3, 4)
    a, _, fa = column.build(3)
    b, _, fb = rectangle.build(3, 3)
    assert np.array_equal(a.geometry.x, b.geometry.x)
    assert np.array_equal(fa.values, fb.values) and np.array_equal(fa.indices, fb.indices)


def test_public_api_names_all_resolve():
    for name in fe2dem.__all__:
        assert getattr(fe2dem, name) is not None, name
    assert fe2dem.rectangle is rectangle and fe2dem.TOP == rectangle.TOP
    with pytest.raises(AttributeError):
        fe2dem.no_such_name
