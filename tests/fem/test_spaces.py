"""Spaces, quadrature layout and Gauss-point helpers."""

import numpy as np
import pytest
import ufl

from fe2dem import Spaces
from fe2dem.spaces import default_quadrature_degree, get_values, set_values
from meshes import bar, column, hollow_disk


def test_default_rules():
    assert default_quadrature_degree("quadrilateral", "S", 2) == 2
    assert default_quadrature_degree("quadrilateral", "Lagrange", 2) == 4
    mesh, _, _ = column.build(2)
    assert Spaces(mesh).points_per_cell == 4                       # 2x2 Gauss points
    assert Spaces(mesh, "Lagrange", 2).points_per_cell == 9
    assert Spaces(mesh).n_points == 16
    with pytest.raises(ValueError, match="quadrilateral"):
        from dolfinx.mesh import create_unit_square, CellType
        from mpi4py import MPI
        Spaces(create_unit_square(MPI.COMM_WORLD, 2, 2, CellType.triangle), "S", 2)


def test_triangles_lagrange():
    from dolfinx.mesh import create_unit_square, CellType
    from mpi4py import MPI
    s = Spaces(create_unit_square(MPI.COMM_WORLD, 3, 3, CellType.triangle), "Lagrange", 2)
    assert s.points_per_cell == 3 and s.gauss_weights().sum() == pytest.approx(1.0)


def test_roundtrip_and_layout():
    mesh, _, _ = bar.build(5, 1)
    s = Spaces(mesh)
    rng = np.random.default_rng(0)
    for shape in [(), (3,), (3, 3), (2, 2)]:
        a = rng.standard_normal((s.n_points,) + shape)
        f = s.quadrature_function(shape, value=a)
        assert np.array_equal(get_values(s, f), a)
    # the layout is the one Expression.eval gives: cell-major, then point
    x = s.gauss_points()
    fx = s.quadrature_function((2,), value=x)
    xq = s.evaluate(ufl.SpatialCoordinate(mesh))
    assert np.allclose(get_values(s, fx), xq)
    # interpolating an expression into the quadrature space puts it at the same points
    from dolfinx import fem
    g = s.quadrature_function((2,))
    g.interpolate(fem.Expression(ufl.SpatialCoordinate(mesh), s.points))
    assert np.allclose(get_values(s, g), x)
    with pytest.raises(ValueError, match="expected"):
        set_values(s, g, np.zeros((s.n_points + 1, 2)))


def test_gauss_points_and_weights_on_curved_cells():
    mesh, _, _ = hollow_disk.build(4, 12, order=2)
    s = Spaces(mesh)
    area = np.pi * (5.0 ** 2 - 0.5 ** 2)
    err_curved = abs(s.gauss_weights().sum() / area - 1)
    mesh1, _, _ = hollow_disk.build(4, 12, order=1)
    err_straight = abs(Spaces(mesh1).gauss_weights().sum() / area - 1)
    assert err_curved < 3e-4 and err_straight > 30 * err_curved, (err_curved, err_straight)
    r = np.hypot(*s.gauss_points().T)
    assert r.min() > 0.5 and r.max() < 5.0
