"""The one Mandel module (dem_kernel.mandel, re-exported by fe2dem.material) against the
fourth-order tensors it stands for."""

import numpy as np
import pytest

from dem_kernel import mandel

rng = np.random.default_rng(7)
I2 = np.eye(2)


def contract(D, eps):
    """sigma_ij = D_ijkl eps_kl for stacks (..., 2, 2, 2, 2) and (..., 2, 2)."""
    return np.einsum("...ijkl,...kl->...ij", D, eps)


def minor_symmetric(D):
    return 0.25 * (D + D.swapaxes(-4, -3) + D.swapaxes(-2, -1)
                   + D.swapaxes(-4, -3).swapaxes(-2, -1))


def sym(a):
    return 0.5 * (a + a.swapaxes(-1, -2))


def test_matrix_is_the_linear_map_of_the_tensor_on_symmetric_strains():
    D = rng.normal(size=(5, 2, 2, 2, 2))        # no symmetry at all (a DEM Eq. 18 tensor
    eps = sym(rng.normal(size=(5, 2, 2)))       # has minor symmetries only approximately)
    M = mandel.tensor_to_mandel(D)
    lhs = np.einsum("nab,nb->na", M, mandel.stress_to_mandel(eps))
    assert np.allclose(lhs, mandel.stress_to_mandel(contract(D, eps)), rtol=1e-13)
    assert not np.allclose(M, M.swapaxes(1, 2))     # no major symmetrisation


def test_tangent_to_mandel_is_the_major_symmetric_part():
    D = minor_symmetric(rng.normal(size=(4, 2, 2, 2, 2)))
    M = mandel.tensor_to_mandel(D)
    assert np.allclose(mandel.tangent_to_mandel(D), 0.5 * (M + M.swapaxes(1, 2)))
    Dmaj = 0.5 * (D + np.einsum("nijkl->nklij", D))    # major-symmetric: both agree
    assert np.allclose(mandel.tangent_to_mandel(Dmaj), mandel.tensor_to_mandel(Dmaj),
                       rtol=1e-14, atol=0)


def test_isotropic_tensor_and_products():
    K, G = 3.0, 1.5
    Iden = 0.5 * (np.einsum("ik,jl->ijkl", I2, I2) + np.einsum("il,jk->ijkl", I2, I2))
    C = K * np.einsum("ij,kl->ijkl", I2, I2) + 2 * G * (Iden - 0.5 * np.einsum("ij,kl->ijkl",
                                                                              I2, I2))
    from fe2dem.tangent import isotropic_mandel
    assert np.allclose(mandel.tensor_to_mandel(C), isotropic_mandel(K, G), rtol=1e-15)
    a, b = sym(rng.normal(size=(2, 2))), sym(rng.normal(size=(2, 2)))
    assert np.isclose(mandel.stress_to_mandel(a) @ mandel.stress_to_mandel(b), np.sum(a * b))
    assert np.allclose(mandel.mandel_to_stress(mandel.stress_to_mandel(a)), a, rtol=1e-15)
    skew = np.array([[0.0, 1.0], [-1.0, 0.0]])
    assert np.allclose(mandel.stress_to_mandel(a + skew), mandel.stress_to_mandel(a))


def test_fe2dem_and_dem_kernel_share_the_module():
    fm = pytest.importorskip("fe2dem.material")
    import dem_kernel
    from dem_kernel import batch
    for name in ("SQRT2", "stress_to_mandel", "mandel_to_stress", "tensor_to_mandel",
                 "tangent_to_mandel"):
        assert getattr(fm, name) is getattr(mandel, name)
    assert batch.stress_to_mandel is dem_kernel.stress_to_mandel is mandel.stress_to_mandel
    assert batch.tangent_to_mandel is mandel.tangent_to_mandel


def test_response_mandel_properties_of_a_batch_match_the_module():
    """The batch's tangent_mandel is the major-symmetric one; DEMMaterial's tangent (what
    Newton assembles) the minor-symmetrised tensor, as before the modules were merged."""
    import dem_kernel
    packing = dem_kernel.Packing.load(dem_kernel.packing_path("disks_random_100_20kPa.h5"))
    r = dem_kernel.RVEBatch.from_packing(packing, 1, dem_kernel.DEMParams()).committed_response()
    assert np.array_equal(r.tangent_mandel, mandel.tangent_to_mandel(r.tangent))
    M = mandel.tensor_to_mandel(r.tangent)
    assert np.allclose(r.tangent_mandel, M, rtol=0, atol=1e-6 * np.abs(M).max())


def _old_fe2dem_tensor_to_mandel(D):
    """fe2dem.material.tensor_to_mandel before the merge, verbatim."""
    Ds = 0.25 * (D + D.swapaxes(-4, -3) + D.swapaxes(-2, -1)
                 + D.swapaxes(-4, -3).swapaxes(-2, -1))
    idx = [(0, 0), (1, 1), (0, 1)]
    w = np.array([1.0, 1.0, np.sqrt(2.0)])
    M = np.empty(D.shape[:-4] + (3, 3))
    for a, (i, j) in enumerate(idx):
        for b, (k, l) in enumerate(idx):
            M[..., a, b] = w[a] * w[b] * Ds[..., i, j, k, l]
    return M


def _old_batch_tangent_to_mandel(D):
    """dem_kernel.batch.tangent_to_mandel before the merge, verbatim."""
    import math
    Ds = 0.25 * (D + D.swapaxes(-4, -3) + D.swapaxes(-2, -1)
                 + D.swapaxes(-4, -3).swapaxes(-2, -1))
    idx = [(0, 0), (1, 1), (0, 1)]
    w = [1.0, 1.0, math.sqrt(2.0)]
    M = np.empty(D.shape[:-4] + (3, 3))
    for a, (i, j) in enumerate(idx):
        for b, (k, l) in enumerate(idx):
            M[..., a, b] = w[a] * w[b] * Ds[..., i, j, k, l]
    return 0.5 * (M + M.swapaxes(-1, -2))


def test_bit_for_bit_the_two_implementations_it_replaces():
    """So that no figure of the suite changes: the merged functions give the old ones'
    bits (fe2dem: minor only; dem_kernel: minor and major)."""
    D = rng.normal(size=(6, 2, 2, 2, 2)) * 1e7
    assert np.array_equal(mandel.tensor_to_mandel(D), _old_fe2dem_tensor_to_mandel(D))
    assert np.array_equal(mandel.tangent_to_mandel(D), _old_batch_tangent_to_mandel(D))
    s = rng.normal(size=(6, 2, 2))
    old = np.stack([s[..., 0, 0], s[..., 1, 1],
                    np.sqrt(2.0) * 0.5 * (s[..., 0, 1] + s[..., 1, 0])], axis=-1)
    assert np.array_equal(mandel.stress_to_mandel(s), old)
