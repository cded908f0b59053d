"""Periodic cell: polar decomposition, rigid ramp, minimum image in sheared cells."""
import numpy as np
import pytest

from dem_kernel import DEMParams, Packing, RVEBatch
from dem_kernel.cell import polar2, ramp_F


def test_polar_decomposition_and_rigid_ramp():
    a = 0.7
    R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    U = np.array([[1.01, 0.002], [0.002, 0.995]])
    th, U2 = polar2(R @ U)
    assert th == pytest.approx(a)
    assert np.allclose(U2, U)
    out = np.empty((2, 2))
    for f in (0.25, 0.5, 1.0):
        ramp_F(a, np.eye(2), f, out)          # pure rotation stays a rotation midway
        assert np.allclose(out.T @ out, np.eye(2), atol=1e-14)
    ramp_F(a, U, 1.0, out)
    assert np.allclose(out, R @ U)


@pytest.mark.parametrize("shear", [1, -2])
def test_same_packing_in_sheared_cell_basis(random100, shear):
    """A unimodular change of cell basis describes the same periodic packing: the
    minimum image and the cell list must find the same contacts in the sheared cell."""
    p = random100
    M = np.array([[1.0, shear], [0.0, 1.0]])
    q = Packing(cell=p.cell @ M, positions=p.positions, radius=p.radius, z_p=p.z_p,
                pairs=p.pairs, ft=p.ft)
    prm = DEMParams(mu=0.3)
    bp = RVEBatch.from_packing(p, 1, prm)
    bq = RVEBatch.from_packing(q, 1, prm)
    rp, rq = bp.committed_response(), bq.committed_response()
    assert np.allclose(rp.stress, rq.stress, rtol=1e-10, atol=1e-8)
    assert np.allclose(rp.tangent, rq.tangent, rtol=1e-10, atol=1e-4)
    assert bp.outputs()["coordination"][0] == bq.outputs()["coordination"][0]
    g = np.zeros((1, 2, 2))
    g[0, 0, 1] = 1e-4
    g[0, 1, 1] = -5e-5
    sp = bp.apply(g, np.zeros(1)).stress
    sq = bq.apply(g, np.zeros(1)).stress
    assert np.allclose(sp, sq, rtol=0, atol=1e-3 * np.abs(sp).max())


def test_verlet_list_misses_no_contact(random100):
    """After a large sheared, heated increment, the pair list holds every touching pair
    (brute force over all pairs, minimum image)."""
    prm = DEMParams(beta=1e-4, mu=0.3)
    b = RVEBatch.from_packing(random100, 1, prm)
    g = np.array([[[-2e-3, 4e-3], [0.0, 1e-3]]])
    b.apply(g, np.array([30.0]))
    tr = b.trial
    h = tr.h[0]
    a = 1 + 1e-4 * 30.0
    s = tr.s[:100]
    ds = s[None, :, :] - s[:, None, :]
    ds -= np.round(ds)
    l = ds @ h.T
    d = np.linalg.norm(l, axis=-1)
    r = a * b.rx[:100]
    touch = (d < r[:, None] + r[None, :]) & np.triu(np.ones((100, 100), bool), 1)
    m = int(tr.npair[0])
    listed = set(zip(tr.pi[:m].tolist(), tr.pj[:m].tolist()))
    brute = set(zip(*np.nonzero(touch)))
    assert len(brute) > 100
    assert brute <= listed
    z = b.outputs(trial=True)["coordination"][0]
    assert z == pytest.approx(2 * len(brute) / 100)
