"""Two disks by hand: contact force, Love stress (Eq. 17), stiffness (Eq. 18),
conductivity (Eq. 13 rebuilt), heat capacity."""
import numpy as np
import pytest

from dem_kernel import DEMParams, Packing, RVEBatch

R1, R2, DELTA, L, ZP = 4e-3, 3e-3, 1e-4, 0.05, 0.1


def _pair(angle=0.3, ft=0.0):
    d = R1 + R2 - DELTA
    n = np.array([np.cos(angle), np.sin(angle)])
    pos = np.array([[0.02, 0.02], [0.02, 0.02] + d * n])
    return Packing(cell=np.diag([L, L]), positions=pos, radius=[R1, R2], z_p=ZP,
                   pairs=[[0, 1]], ft=[ft]), n, d


def test_love_stress_stiffness_conductivity_by_hand():
    p, n, d = _pair()
    prm = DEMParams(kn=1e6, kt=5e5, mu=0.5, eta=2e3, rho_s=2000.0, c_s=700.0)
    r = RVEBatch.from_packing(p, 1, prm).committed_response()
    V = L * L * ZP
    fn = 1e6 * DELTA
    l = d * n
    # force on particle 0 from 1 is -fn n; sigma_ij = (1/V) f_i l_j: compression negative
    assert np.allclose(r.stress[0], np.outer(-fn * n, l) / V, rtol=1e-12)
    assert np.trace(r.stress[0]) < 0
    t = np.array([-n[1], n[0]])
    D = (1e6 * np.einsum("i,j,k,l->ijkl", n, l, n, l)
         + 5e5 * np.einsum("i,j,k,l->ijkl", t, l, t, l)) / V
    assert np.allclose(r.tangent[0], D, rtol=1e-12)
    Rc = 2e3 * d                      # |d_pc| + |d_qc| = |l| for disks
    assert np.allclose(r.conductivity[0], np.outer(l, l) / Rc / V, rtol=1e-12)
    solid = np.pi * (R1 ** 2 + R2 ** 2)
    assert r.heat_capacity[0] == pytest.approx(2000.0 * 700.0 * solid / (L * L))


def test_sliding_contact_has_no_tangential_stiffness():
    p, n, d = _pair(angle=0.0, ft=0.5 * 1e6 * DELTA)       # |ft| = mu fn: sliding
    prm = DEMParams(kn=1e6, kt=1e6, mu=0.5)
    r = RVEBatch.from_packing(p, 1, prm).committed_response()
    V = L * L * ZP
    assert r.tangent[0, 1, 0, 1, 0] == pytest.approx(0.0, abs=1e-9)
    assert r.tangent[0, 0, 0, 0, 0] == pytest.approx(1e6 * d * d / V)
    # tangential force enters the Love stress: f on 0 from 1 has component -ft t
    assert r.stress[0, 1, 0] == pytest.approx(-0.5 * 1e6 * DELTA * d / V)


def test_two_disks_relax_apart():
    """Free, overlapping pair: the DEM pushes them apart to zero force."""
    p, n, d = _pair()
    b = RVEBatch.from_packing(p, 1, DEMParams(ftol=1e-6, uniform_mass=False))
    r = b.apply(np.zeros((1, 2, 2)), np.zeros(1))
    assert np.abs(r.stress[0]).max() < 1e-9
    assert r.converged[0]
    b.commit()
    pk = b.to_packing()
    gap = np.linalg.norm(pk.positions[1] - pk.positions[0]) - (R1 + R2)
    assert gap >= 0.0
    # momentum: the centre of mass did not move
    m = np.array([R1 ** 2, R2 ** 2])
    assert np.allclose(m @ pk.positions / m.sum(), m @ p.positions / m.sum(), atol=1e-12)
