"""Rigid rotation of an RVE rotates its stress: invariants unchanged (objectivity)."""
import numpy as np
import pytest

from dem_kernel import DEMParams, RVEBatch


def _rot(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s], [s, c]])


@pytest.mark.parametrize("angle", [0.05, 0.6])
def test_rigid_rotation_rotates_stress(random100, angle):
    prm = DEMParams(mu=0.3)     # frictional: tangential history must not be disturbed
    b = RVEBatch.from_packing(random100, 1, prm)
    # shear it first so that the stress is anisotropic and contacts carry friction
    g = np.zeros((1, 2, 2))
    g[0, 0, 1] = 2e-4
    r = b.apply(g, np.zeros(1))
    assert r.converged[0]
    b.commit()
    s0 = b.committed_response().stress[0]
    th0 = b.committed.th.copy()
    Q = _rot(angle)
    r = b.apply((Q - np.eye(2))[None], np.zeros(1))
    s1 = r.stress[0]
    scale = np.abs(s0).max()
    assert np.allclose(s1, Q @ s0 @ Q.T, atol=1e-6 * scale)
    assert np.trace(s1) == pytest.approx(np.trace(s0), rel=1e-6)
    assert np.linalg.det(s1) == pytest.approx(np.linalg.det(s0), rel=1e-6)
    D0 = b.committed_response().tangent[0]
    D1 = r.tangent[0]
    assert np.allclose(D1, np.einsum("ia,jb,kc,ld,abcd->ijkl", Q, Q, Q, Q, D0),
                       atol=1e-6 * np.abs(D0).max())
    # grains turned with the spin
    b.commit()
    assert np.allclose(b.committed.th - th0, angle, atol=1e-6)


def test_strain_with_superposed_rotation(random100):
    """F = R (I + eps) gives R sigma(eps) R^T: the rotation ramp and the slip kinematics
    do not mix rotation into the constitutive response."""
    prm = DEMParams(mu=0.3)
    b = RVEBatch.from_packing(random100, 2, prm)
    eps = np.array([[-1e-4, 4e-5], [4e-5, 3e-5]])
    Q = _rot(0.3)
    g = np.stack([eps, Q @ (np.eye(2) + eps) - np.eye(2)])
    r = b.apply(g, np.zeros(2))
    assert r.converged.all()
    s1, s2 = r.stress
    assert np.allclose(s2, Q @ s1 @ Q.T, atol=2e-3 * np.abs(s1).max())
