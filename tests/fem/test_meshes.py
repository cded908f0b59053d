"""Mesh generators: cell counts, tags, grading, curved geometry."""

import numpy as np

from meshes import bar, column, hollow_disk


def _n_cells(mesh):
    return mesh.comm.allreduce(mesh.topology.index_map(2).size_local)


def test_bar_and_column():
    mesh, _, ft = bar.build()
    assert _n_cells(mesh) == 10 and set(ft.values) == {1, 2, 3, 4}
    x = mesh.geometry.x
    assert np.isclose(x[:, 0].max(), 1.0) and np.isclose(x[:, 1].max(), 0.1)
    mesh, _, ft = column.build()
    assert _n_cells(mesh) == 64 and len(ft.find(column.RIGHT)) == 8


def test_hollow_disk_grading_and_curvature():
    mesh, _, ft = hollow_disk.build()
    assert _n_cells(mesh) == 400
    assert len(ft.find(hollow_disk.INNER)) == 40 and len(ft.find(hollow_disk.OUTER)) == 40
    r = np.sort(np.unique(np.round(np.hypot(*mesh.geometry.x[:, :2].T), 9)))
    dr = np.diff(r)
    assert np.all(dr[1:] > dr[:-1])                    # finest at r0, growing outward
    assert np.isclose(dr[-1] / dr[0], 0.58 / 0.06, rtol=1e-6)
    curved, _, _ = hollow_disk.build(3, 7, order=2)     # n_circ not divisible by 4
    assert curved.geometry.cmap.degree == 2
    rc = np.hypot(*curved.geometry.x[:, :2].T)
    on_inner = np.isclose(rc, 0.5, atol=1e-3)
    assert on_inner.sum() == 14                        # 7 vertices + 7 edge nodes on the circle
    assert np.allclose(rc[on_inner], 0.5, atol=1e-12)


def test_hollow_disk_partitions_give_the_same_mesh():
    """Serial: the sector and graph partitioners distribute the same cells (the
    partition only changes ownership); an unknown partition is refused."""
    import pytest
    a, _, fa = hollow_disk.build(3, 8, partition="sectors")
    b, _, fb = hollow_disk.build(3, 8, partition="graph")
    xa = np.sort(np.round(a.geometry.x[:, :2], 12), axis=0)
    xb = np.sort(np.round(b.geometry.x[:, :2], 12), axis=0)
    assert np.array_equal(xa, xb) and len(fa.find(hollow_disk.INNER)) == 8
    with pytest.raises(ValueError, match="partition"):
        hollow_disk.build(3, 8, partition="metis")
