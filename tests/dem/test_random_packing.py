"""Random polydisperse packings: stress at target, conductivity tensor, generator."""
import numpy as np
import pytest

from dem_kernel import DEMParams, RVEBatch, calibrate_eta, random_disk_packing


@pytest.mark.parametrize("name", ["random100", "random400"])
def test_shipped_packing_at_target_stress(name, request):
    p = request.getfixturevalue(name)
    r = RVEBatch.from_packing(p, 1, DEMParams(mu=p.meta["mu_test"])).committed_response()
    s = 0.5 * (r.stress[0] + r.stress[0].T)
    target = p.meta["target_stress"]
    assert target == 20e3
    assert np.abs(s + target * np.eye(2)).max() < 0.02 * target
    assert 2.0 * 2.5e-3 <= 2 * p.radius.min() and p.radius.max() <= 5e-3


def test_shipped_packing_survives_test_friction(random100):
    """Loaded with its test friction and relaxed, the packing stays at its stress."""
    b = RVEBatch.from_packing(random100, 1, DEMParams(mu=0.001))
    r = b.apply(np.zeros((1, 2, 2)), np.zeros(1))
    assert r.converged[0]
    assert np.abs(r.stress[0] + 20e3 * np.eye(2)).max() < 0.02 * 20e3


def test_conductivity_symmetric_positive_isotropic(random400):
    prm = DEMParams(eta=1.5e5)
    k = RVEBatch.from_packing(random400, 1, prm).committed_response().conductivity[0]
    assert np.allclose(k, k.T, rtol=1e-12)
    w = np.linalg.eigvalsh(k)
    assert w.min() > 0
    assert (w.max() - w.min()) / w.mean() < 0.10
    # docs/physics.md §1: about 0.01 W/(m K) with the paper's eta
    assert 3e-3 < w.mean() < 3e-2
    eta = calibrate_eta(random400, 2.4, prm)
    k2 = RVEBatch.from_packing(random400, 1, DEMParams(eta=eta)).committed_response().conductivity[0]
    assert 0.5 * np.trace(k2) == pytest.approx(2.4, rel=1e-10)


def test_generator_deterministic_and_on_target():
    kw = dict(n=40, stress=20e3, mu_prep=0.1, seed=7)
    p1 = random_disk_packing(**kw)
    p2 = random_disk_packing(**kw)
    assert np.array_equal(p1.positions, p2.positions)
    assert np.array_equal(p1.cell, p2.cell)
    r = RVEBatch.from_packing(p1, 1, DEMParams(mu=0.1)).committed_response()
    s = 0.5 * (r.stress[0] + r.stress[0].T)
    assert np.abs(s + 20e3 * np.eye(2)).max() < 0.02 * 20e3
    assert p1.meta["mu_prep"] == 0.1


def test_save_load_roundtrip(tmp_path, random100):
    path = tmp_path / "p.h5"
    random100.save(path)
    from dem_kernel import Packing
    q = Packing.load(path)
    for name in ("cell", "positions", "radius", "orientation", "pairs", "ft"):
        assert np.array_equal(getattr(q, name), getattr(random100, name))
    assert q.z_p == random100.z_p and q.meta == random100.meta


def test_generator_names_an_unknown_preparation_keyword():
    with pytest.raises(TypeError, match="'mu_perp'.*mu_prep"):
        random_disk_packing(n=40, mu_perp=0.1)
