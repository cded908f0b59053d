"""Element test on the paper's RVE (400 disks, 20 kPa): K+G, K-G, nu, E.

Paper (hollow disk, §3.2): nu ~ 0.372, E ~ 8.8 MPa. Our frictionless-prepared packing
tested at mu = 0.001 is near isostatic (z ~ 4), so G << K and nu is much higher; we
assert sane ranges and print the values (see the report for the numbers).
"""
import numpy as np

from dem_kernel import DEMParams, RVEBatch


def elastic_constants(p, mu=0.001, eps=1e-4):
    b = RVEBatch.from_packing(p, 2, DEMParams(mu=mu))
    s0 = b.committed_response().stress
    g = np.zeros((2, 2, 2))
    g[0, 0, 0] = -eps            # uniaxial compression
    g[1, 0, 0] = eps             # uniaxial extension
    r = b.apply(g, np.zeros(2))
    assert r.converged.all()
    ds = r.stress - s0
    KpG = 0.5 * (ds[0, 0, 0] / -eps + ds[1, 0, 0] / eps)   # d s11 / d e11 = K + G
    KmG = 0.5 * (ds[0, 1, 1] / -eps + ds[1, 1, 1] / eps)   # d s22 / d e11 = K - G
    nu = KmG / KpG
    K = 0.5 * (KpG + KmG)
    E = 2 * K * (1 - nu)
    return KpG, KmG, nu, E, r


def test_element_test_random400(random400):
    KpG, KmG, nu, E, r = elastic_constants(random400)
    print(f"\nelement test 400 disks @20 kPa, mu=0.001: K+G={KpG:.4g} Pa K-G={KmG:.4g} Pa "
          f"nu={nu:.4f} E={E:.4g} Pa (paper: nu=0.372, E=8.8e6)")
    assert 0 < KmG < KpG                  # 0 < nu < 1 (2D)
    assert 0.0 < nu < 1.0
    assert 5e5 < E < 5e7
    # the affine Eq. 18 tangent is an upper bound of the relaxed response
    assert KpG < r.tangent[0, 0, 0, 0, 0]


def test_element_test_module(random400, square400):
    from dem_kernel.element_test import element_test
    et = element_test(random400, DEMParams(mu=0.001), strain=1e-4)
    print(f"\nelement_test 400 disks: K={et.K:.4g} G={et.G:.4g} G_shear={et.G_shear:.4g} "
          f"nu={et.nu:.4f} E={et.E:.4g} anisotropy={100 * et.anisotropy():.1f}% steps={et.steps}")
    assert et.converged
    assert 0 < et.nu < 1 and 5e5 < et.E < 5e7
    assert et.anisotropy() < 0.15
    assert 0.3 < et.G_shear / et.G < 3
    sq = element_test(square400, DEMParams(mu=0.001), strain=1e-4)
    assert abs(sq.KpG_x / (1e6 / 0.125) - 1) < 1e-6 and abs(sq.KpG_y / (1e6 / 0.125) - 1) < 1e-6
    assert sq.anisotropy() < 1e-9


def test_element_test_square_lattice(square400):
    KpG, KmG, nu, E, r = elastic_constants(square400)
    assert abs(KpG / (1e6 / 0.125) - 1) < 1e-6
    assert abs(nu) < 2e-2                   # D_1122 = 0 up to the geometric term


def test_relaxed_tangent(random100, square400):
    b = RVEBatch.from_packing(square400, 1, DEMParams())
    D = b.relaxed_tangent()
    assert abs(D[0, 0, 0, 0, 0] / (1e6 / 0.125) - 1) < 1e-6
    b = RVEBatch.from_packing(random100, 2, DEMParams())
    c = b.committed_response()
    D = b.relaxed_tangent(active=np.array([True, False]))
    assert np.all(D[1] == 0)
    KpG, KmG, nu, E, r = elastic_constants(random100, eps=1e-5)
    assert abs(D[0, 0, 0, 0, 0] / KpG - 1) < 0.05      # same experiment (compression)
    assert abs(D[0, 1, 1, 0, 0] / KmG - 1) < 0.05
    # softer than the affine Eq. 18 tangent, and nothing left to commit
    assert D[0, 0, 0, 0, 0] < c.tangent[0, 0, 0, 0, 0]
    b.commit()
    assert np.array_equal(b.committed_response().stress, c.stress)


def test_symmetric_element_test(random100, square400):
    """Averaging compression and extension: the same as compression alone for a linear
    (square-lattice) RVE; for a random packing past its elastic range, the mean of the
    compression test and an extension test run by hand."""
    from dem_kernel.element_test import element_test
    prm = DEMParams(mu=0.001)
    a, b = (element_test(square400, prm, strain=1e-4, symmetric=s) for s in (False, True))
    assert abs(b.KpG_x / a.KpG_x - 1) < 1e-6 and abs(b.E / a.E - 1) < 1e-6
    a, b = (element_test(random100, prm, strain=1e-3, symmetric=s) for s in (False, True))
    assert len(b.steps) == 5 and b.converged
    batch = RVEBatch.from_packing(random100, 1, prm)
    s0 = batch.committed_response().stress[0]
    ext = (batch.apply(1e-3 * np.diag([1.0, 0.0])[None], np.zeros(1)).stress[0] - s0) / 1e-3
    assert abs(b.KpG_x - 0.5 * (a.KpG_x + ext[0, 0])) < 1e-6 * a.KpG_x
    assert abs(b.KmG_x - 0.5 * (a.KmG_x + ext[1, 1])) < 1e-6 * a.KpG_x
