"""Square lattice (paper §3.1 bar RVE): analytical stress and Eq. 18 in closed form."""
import numpy as np
import pytest

from dem_kernel import DEMParams, RVEBatch, square_packing


def test_square_lattice_stress_and_closed_form_stiffness(square400):
    p = square400
    prm = DEMParams(kn=1e6, kt=1e6, mu=0.001)
    r = RVEBatch.from_packing(p, 1, prm).committed_response()
    assert p.n == 400 and p.z_p == pytest.approx(0.125)
    assert np.allclose(r.stress[0], -100e3 * np.eye(2), rtol=1e-10, atol=1e-6)
    D = r.tangent[0]
    zp = p.z_p
    assert D[0, 0, 0, 0] == pytest.approx(1e6 / zp, rel=1e-12)   # kn / z_p
    assert D[1, 1, 1, 1] == pytest.approx(1e6 / zp, rel=1e-12)
    assert D[1, 0, 1, 0] == pytest.approx(1e6 / zp, rel=1e-12)   # kt / z_p
    assert D[0, 1, 0, 1] == pytest.approx(1e6 / zp, rel=1e-12)
    assert abs(D[0, 0, 1, 1]) < 1e-9 * D[0, 0, 0, 0]            # D_1122 = 0
    expect = np.zeros((2, 2, 2, 2))
    expect[0, 0, 0, 0] = expect[1, 1, 1, 1] = expect[1, 0, 1, 0] = expect[0, 1, 0, 1] = 1e6 / zp
    assert np.allclose(D, expect, rtol=1e-12, atol=1e-6)
    out = RVEBatch.from_packing(p, 1, prm).outputs()
    assert out["coordination"][0] == pytest.approx(4.0)
    assert np.allclose(out["fabric"][0], 0.5 * np.eye(2))


def test_square_lattice_uniaxial_response_matches_tangent(square400):
    b = RVEBatch.from_packing(square400, 1, DEMParams())
    s0 = b.committed_response().stress[0]
    e = 1e-4
    g = np.zeros((1, 2, 2))
    g[0, 0, 0] = -e
    r = b.apply(g, np.zeros(1))
    assert r.converged[0]
    ds = r.stress[0] - s0
    # sigma_11 = -kn delta / (l_y z_p) with delta growing by l_x e: exactly D_1111 = kn/z_p
    assert ds[0, 0] / -e == pytest.approx(1e6 / 0.125, rel=1e-8)
    # D_1122 = 0: sigma_22 changes only through the volume, sigma_22 * e
    assert ds[1, 1] == pytest.approx(s0[1, 1] * e, rel=1e-3)


def test_square_packing_generator_overlap():
    p = square_packing(n=5, radius=2e-3, stress=50e3, kn=2e6, z_p=0.05)
    r = RVEBatch.from_packing(p, 1, DEMParams(kn=2e6)).committed_response()
    assert np.allclose(r.stress[0], -50e3 * np.eye(2), rtol=1e-10)
