"""Thermal expansion of grains (Eq. 14-16 rebuilt): free and constrained heating."""
import warnings

import numpy as np
import pytest

from dem_kernel import DEMParams, RVEBatch



BETA = 1e-4


def test_free_heating_expands_by_beta_dT_at_zero_stress_change(random100):
    dT = 20.0
    b = RVEBatch.from_packing(random100, 1, DEMParams(beta=BETA))
    s0 = b.committed_response().stress[0]
    r = b.apply(iso(1, BETA * dT), np.full(1, dT))
    assert r.converged[0]
    assert np.allclose(r.stress[0], s0, atol=1e-3 * np.abs(s0).max())
    # stress control: Newton on the strain at zero stress change finds beta dT
    e = 0.0
    D = b.committed_response().tangent[0]
    M = 0.5 * (D[0, 0, 0, 0] + D[0, 0, 1, 1] + D[1, 1, 0, 0] + D[1, 1, 1, 1])
    for it in range(30):
        r = b.apply(iso(1, e), np.full(1, dT))
        dsm = 0.5 * np.trace(r.stress[0] - s0)
        if abs(dsm) < 1e-4 * abs(0.5 * np.trace(s0)):
            break
        e -= 0.8 * dsm / M
    assert e == pytest.approx(BETA * dT, rel=0.01)


def test_constrained_heating_square_lattice_equals_D_beta_dT(square400):
    dT = 10.0
    b = RVEBatch.from_packing(square400, 1, DEMParams(beta=BETA))
    c = b.committed_response()
    r = b.apply(np.zeros((1, 2, 2)), np.full(1, dT))
    assert r.converged[0]
    ds = r.stress[0] - c.stress[0]
    expect = -np.einsum("ijkl,kl->ij", c.tangent[0], BETA * dT * np.eye(2))
    # lattice: d f = kn 2 r beta dT vs D:(beta dT I) = kn l beta dT: ratio 2r/l
    l = square400.cell[0, 0] / 20
    assert np.allclose(ds, expect * (2 * 5e-3 / l), rtol=1e-6, atol=1e-6)
    assert ds[0, 0] < 0                              # heating a confined RVE: compression


def test_constrained_heating_random_packing(random100):
    """Confined heating equals (by similarity) an isotropic compression by beta dT, and is
    close to D:(beta dT I) with the affine tangent of Eq. 18."""
    dT = 5.0
    prm = DEMParams(beta=BETA)
    b = RVEBatch.from_packing(random100, 2, prm)
    c = b.committed_response()
    a = 1 + BETA * dT
    g = iso(2, 0.0)
    g[1] = (1 / a - 1) * np.eye(2)                  # compress the cell by 1/a, no heating
    T = np.array([dT, 0.0])
    r = b.apply(g, T)
    assert r.converged.all()
    ds_heat = r.stress[0] - c.stress[0]
    ds_comp = r.stress[1] - c.stress[1]
    # heating = compression by 1/a then scaling all lengths by a: forces x a, stress same
    assert np.allclose(ds_heat, ds_comp, atol=0.02 * np.abs(ds_heat).max())
    lin = -np.einsum("ijkl,kl->ij", c.tangent[0], BETA * dT * np.eye(2))
    assert np.trace(ds_heat) < 0
    assert np.trace(ds_heat) == pytest.approx(np.trace(lin), rel=0.35)
    # with the relaxed tangent (finite perturbations) the agreement is close
    Dr = RVEBatch.from_packing(random100, 1, prm).relaxed_tangent(strain=BETA * dT)
    lin_r = -np.einsum("ijkl,kl->ij", Dr[0], BETA * dT * np.eye(2))
    print(f"\nconstrained heating dT={dT}: d sigma_m = {0.5 * np.trace(ds_heat):.1f} Pa, "
          f"-D18:(beta dT I) -> {0.5 * np.trace(lin):.1f} Pa, relaxed D -> "
          f"{0.5 * np.trace(lin_r):.1f} Pa")
    assert np.trace(ds_heat) == pytest.approx(np.trace(lin_r), rel=0.05)


def iso(n, e):
    g = np.zeros((n, 2, 2))
    g[:, 0, 0] = e
    g[:, 1, 1] = e
    return g


def test_thermal_cycle_under_constant_volume_relaxes_stress():
    """Paper §4.1 (qualitative): a heating-cooling cycle of a confined frictional RVE
    leaves it with less compression than before (irreversible sliding while heated)."""
    import os
    from dem_kernel import Packing, packing_path
    path = packing_path("disks_random_400_20kPa_mu05.h5")
    if not os.path.exists(path):
        pytest.skip("packing missing")
    b = RVEBatch.from_packing(Packing.load(path), 1, DEMParams(mu=0.5, beta=1e-5))
    s0 = 0.5 * np.trace(b.committed_response().stress[0])
    r = b.apply(np.zeros((1, 2, 2)), np.array([100.0]))
    b.commit()
    s_hot = 0.5 * np.trace(r.stress[0])
    r = b.apply(np.zeros((1, 2, 2)), np.array([0.0]))
    b.commit()
    s1 = 0.5 * np.trace(r.stress[0])
    assert s_hot < s0 < s1 < 0          # heating compresses more, cooling ends looser


def test_constant_volume_cycling_at_five_beta0_unjams_the_column_packing():
    """Paper §4.1 at 5 beta0, constant volume: the shipped mu = 0.5 column packing (solid
    fraction 0.79, below frictionless jamming; friction holds it) relaxes with each
    0 <-> 100 °C cycle, and at 5 beta0 its second cooling leaves it without stress: the
    grains shrink by 0.5 % into a cell that does not follow them (why the paper-size
    constant-volume columns stop in their third cooling, docs/cases.md §3). At beta0
    the relaxation saturates. The unjammed RVE is a gas of colliding grains whose
    unbalanced-force ratio never falls below ftol: it ends by ``gas_tol`` (stress-free),
    and without that test it runs to ``max_steps``."""
    import os
    from dem_kernel import Packing, packing_path
    path = packing_path("disks_random_400_20kPa_mu05.h5")
    if not os.path.exists(path):
        pytest.skip("packing missing")
    pk = Packing.load(path)
    ends = {}
    for beta, gas_tol in ((1e-5, 1e-5), (5e-5, 1e-5), (5e-5, 0.0)):
        b = RVEBatch.from_packing(pk, 1, DEMParams(mu=0.5, beta=beta, gas_tol=gas_tol,
                                                   max_steps=20_000))
        p0 = -0.5 * np.trace(b.committed_response().stress[0])
        after = []
        for _ in range(2):
            for T in (100.0, 0.0):
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", RuntimeWarning)   # max_steps, gas_tol 0
                    r = b.apply(np.zeros((1, 2, 2)), np.array([T]))
                b.commit()
            after.append(-0.5 * np.trace(r.stress[0]))
        ends[beta, gas_tol] = after, int(r.steps[0]), bool(r.converged[0])
    b0, _, ok0 = ends[1e-5, 1e-5]
    assert 0.75 * p0 < b0[1] < b0[0] < p0 and ok0            # beta0: relaxes a little
    b5, steps5, ok5 = ends[5e-5, 1e-5]
    assert b5[0] < 0.8 * p0                                  # 5 beta0: a lot, then
    assert b5[1] < 2e-3 * p0 and ok5 and steps5 < 20_000     # no confinement left
    _, steps_off, ok_off = ends[5e-5, 0.0]
    assert not ok_off and steps_off == 20_000                # the gas never settles
