"""3D random sphere packing (500 spheres, 20 kPa): objectivity under a finite rigid
rotation, free thermal expansion, element test, conductivity calibration."""
import numpy as np
import pytest

from dem_kernel import DEMParams, RVEBatch3D, calibrate_eta, random_sphere_packing
from dem_kernel.cell3d import rotation_matrix
from dem_kernel.element_test3d import element_test3d

BETA = 1e-4


def _rot(w):
    Q = np.zeros((3, 3))
    rotation_matrix(*w, Q)
    return Q


@pytest.fixture(scope="module")
def sheared(spheres500):
    """The packing after a frictional shear-compression, committed (anisotropic stress,
    contacts carrying tangential history)."""
    b = RVEBatch3D.from_packing(spheres500, 1, DEMParams(mu=0.3))
    g = np.zeros((1, 3, 3))
    g[0, 0, 1] = 2e-4
    g[0, 2, 2] = -1e-4
    r = b.apply(g, np.zeros(1))
    assert r.converged[0]
    b.commit()
    return b.to_packing(0)


def test_finite_rigid_rotation_rotates_stress_and_tangent(sheared):
    b = RVEBatch3D.from_packing(sheared, 1, DEMParams(mu=0.3))
    c = b.committed_response()
    assert np.abs(b.committed.ft).max() > 0
    Q = _rot(np.array([0.4, -0.7, 0.5]))                  # ~53 degrees
    r = b.apply((Q - np.eye(3))[None], np.zeros(1))
    s0, D0 = c.stress[0], c.tangent[0]
    scale = np.abs(s0).max()
    assert np.abs(s0 - s0.T).max() < 1e-3 * scale
    assert np.allclose(r.stress[0], Q @ s0 @ Q.T, rtol=0, atol=1e-6 * scale)
    D_rot = np.einsum("ia,jb,kc,ld,abcd->ijkl", Q, Q, Q, Q, D0)
    # (a contact or two within SLIP_TOL of the Coulomb limit may flip stick / slip)
    assert np.allclose(r.tangent[0], D_rot, rtol=0, atol=2e-3 * np.abs(D0).max())
    # the tangential history turned with the cell
    m = b.trial.npair[0]
    assert np.linalg.norm(b.trial.ft[:m]) == pytest.approx(np.linalg.norm(b.committed.ft[:m]),
                                                           rel=1e-6)


def test_strain_with_superposed_rotation(sheared):
    """F = R (I + eps) gives R sigma(eps) R^T."""
    b = RVEBatch3D.from_packing(sheared, 2, DEMParams(mu=0.3))
    eps = np.array([[-1e-4, 3e-5, 0.0], [3e-5, 2e-5, -2e-5], [0.0, -2e-5, 4e-5]])
    Q = _rot(np.array([0.0, 0.3, 0.2]))
    r = b.apply(np.stack([eps, Q @ (np.eye(3) + eps) - np.eye(3)]), np.zeros(2))
    assert r.converged.all()
    s1, s2 = r.stress
    assert np.allclose(s2, Q @ s1 @ Q.T, rtol=0, atol=5e-4 * np.abs(s1).max())


def test_free_thermal_expansion_recovers_beta_dT(spheres500):
    """Heating by dT with the cell stretched by beta dT is a homothety of the packing
    (still in equilibrium, stress / a); under zero stress change the free strain is
    beta dT (to the tiny sigma/K correction)."""
    dT = 20.0
    b = RVEBatch3D.from_packing(spheres500, 1, DEMParams(beta=BETA))
    c = b.committed_response()
    s0 = c.stress[0]
    a = 1 + BETA * dT
    r = b.apply(((a - 1) * np.eye(3))[None], np.full(1, dT))
    assert r.converged[0]
    assert np.allclose(r.stress[0], s0 / a, rtol=0, atol=2e-5 * np.abs(s0).max())
    D = c.tangent[0]
    K = np.einsum("iijj", D) / 9.0
    e = 0.0
    for it in range(20):
        r = b.apply((e * np.eye(3))[None], np.full(1, dT))
        dsm = np.trace(r.stress[0] - s0) / 3.0
        if abs(dsm) < 1e-4 * abs(np.trace(s0) / 3.0):
            break
        e -= 0.8 * dsm / (3 * K)
    assert e == pytest.approx(BETA * dT, rel=0.01)
    # heated at constant cell: compression grows
    r = b.apply(np.zeros((1, 3, 3)), np.full(1, dT))
    assert np.trace(r.stress[0]) < np.trace(s0)


def test_element_test_is_sane(spheres500):
    et = element_test3d(spheres500, DEMParams(mu=0.001), strain=1e-4)
    assert et.converged
    assert et.K > 0 and et.G > 0 and et.E > 0
    assert 0.0 < et.nu < 0.5
    assert np.ptp(et.M_axes) < 0.2 * et.M                 # isotropic preparation
    assert et.G_shear == pytest.approx(et.G, rel=0.5)


def test_eta_calibration_3d(spheres500):
    prm = DEMParams()
    eta = calibrate_eta(spheres500, 2.4, prm)
    prm.eta = eta
    k = RVEBatch3D.from_packing(spheres500, 1, prm).committed_response().conductivity[0]
    assert np.trace(k) / 3 == pytest.approx(2.4, rel=1e-12)
    assert np.all(np.linalg.eigvalsh(k) > 0)


def test_random_sphere_packing_reaches_the_target_stress():
    p = random_sphere_packing(n=60, stress=20e3, seed=3)
    assert p.dim == 3 and p.n == 60
    r = RVEBatch3D.from_packing(p, 1, DEMParams(mu=0.0)).committed_response()
    sig = 0.5 * (r.stress[0] + r.stress[0].T)
    assert np.abs(sig + 20e3 * np.eye(3)).max() < 0.01 * 20e3     # servo tolerance 0.5 %
    assert 0.3 < 1 - 1 / (1 + p.void_ratio()) < 0.7               # solid fraction
    q = random_sphere_packing(n=60, stress=20e3, seed=3)
    assert np.array_equal(p.positions, q.positions)                # deterministic
