"""Relaxation schemes after the load ramp: damped leapfrog and FIRE reach the same
equilibrium; FIRE needs fewer steps (issue #6, cost per Gauss point)."""
import numpy as np
import pytest

from dem_kernel import DEMParams, RVEBatch


def test_fire_and_damped_reach_the_same_equilibrium(random100):
    n = 3
    g = np.zeros((n, 2, 2))
    g[:, 0, 0] = [-5e-4, -2e-4, 3e-4]
    g[:, 1, 1] = -2e-4
    g[:, 0, 1] = g[:, 1, 0] = [1e-4, 0.0, -2e-4]
    T = np.array([0.0, 20.0, -10.0])
    out = {}
    for scheme in ("damped", "fire"):
        b = RVEBatch.from_packing(random100, n, DEMParams(relaxation=scheme, ftol=1e-5))
        r = b.apply(g, T)
        assert r.converged.all() and np.all(r.unbalanced < 1e-5)
        out[scheme] = r
    s0 = RVEBatch.from_packing(random100, 1).committed_response().stress[0]
    change = np.abs(out["damped"].stress - s0).max()
    # the same equilibrium within the path dependence of a near-frictionless packing
    assert np.abs(out["fire"].stress - out["damped"].stress).max() < 0.05 * change
    assert out["fire"].steps.sum() < 0.8 * out["damped"].steps.sum()


def test_fire_parameters_are_validated():
    with pytest.raises(ValueError, match="relaxation"):
        DEMParams(relaxation="cg").validate()
    with pytest.raises(ValueError, match="critical"):
        DEMParams(fire_dt_max=4.0).validate()          # 4 x 0.3 > 1: above critical
