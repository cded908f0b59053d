"""Stability stress tests through the whole stack (issue #6): each ends in a correct
result or a clear error, never in NaNs or a corrupted committed state."""

import numpy as np
import pytest

dem_kernel = pytest.importorskip("dem_kernel")
from fe2dem import ConvergenceError, Displacement, Roller, Scene, Temperature  # noqa: E402
from fe2dem.scene_options import HeatOptions, NewtonOptions, TimeStepping
from fe2dem.dem_material import DEMMaterial  # noqa: E402
from meshes import column  # noqa: E402


@pytest.fixture(scope="module")
def packing():
    return dem_kernel.Packing.load(dem_kernel.packing_path("disks_random_100_20kPa.h5"))


def dem(packing, n, **kw):
    return DEMMaterial(dem_kernel.RVEBatch.from_packing(packing, n,
                                                        dem_kernel.DEMParams(**kw)))


def test_rve_heated_by_hundreds_of_kelvin_in_one_step(packing):
    """Confined (zero strain) RVE heated by 300 K at once (3 % growth of every grain, 30
    times its contact overlaps): the load is ramped inside the DEM, the RVE reaches
    equilibrium and its pressure rises by about the elastic thermal stress."""
    m = dem(packing, 1, beta=1e-4)
    c0 = m.committed()
    r = m.update(np.zeros((1, 2, 2)), np.array([300.0]))
    assert m.batch.apply(np.zeros((1, 2, 2)), np.array([300.0])).converged.all()
    for a in (r.stress, r.tangent, r.conductivity):
        assert np.isfinite(a).all()
    p0, p1 = -np.trace(c0.stress[0]) / 2, -np.trace(r.stress[0]) / 2
    K_affine = 0.25 * (c0.tangent[0, 0, 0] + c0.tangent[0, 1, 1] + 2 * c0.tangent[0, 0, 1])
    dp_affine = 2 * K_affine * 1e-4 * 300          # upper bound (affine)
    assert 0.3 * dp_affine < p1 - p0 < 1.05 * dp_affine
    # nothing committed yet
    assert np.allclose(m.committed().stress, c0.stress)


def test_rve_losing_all_contacts_has_zero_stress_and_tangent(packing):
    """Isotropic extension of 2 %: the grains separate; stress, stiffness and conductivity
    vanish (the tangent becomes singular) without NaN."""
    m = dem(packing, 1)
    g = 0.02 * np.eye(2)[None]
    r = m.update(g, np.zeros(1))
    for a in (r.stress, r.tangent, r.conductivity):
        assert np.isfinite(a).all()
        assert np.abs(a).max() < 1e-9 * max(1.0, np.abs(m.committed().tangent).max())
    assert m.batch.outputs(trial=True)["coordination"][0] == 0


def test_granular_body_pulled_apart_ends_stress_free(packing):
    """Displacement-controlled separation of the column (5 %): every RVE loses its
    contacts, the tangent vanishes, and the converged state is the correct one — zero
    stress everywhere, no NaN."""
    mesh, _, ft = column.build(2)
    scene = Scene(mesh, ft, lambda sp: dem(packing, sp.n_points), stepping=TimeStepping(verbose=False),
                  mechanical_bcs=[Roller(column.LEFT, 0), Roller(column.BOTTOM, 1),
                                  Displacement(column.RIGHT, 0.05, component=0),
                                  Displacement(column.TOP, 0.05, component=1)])
    scene.step()
    assert np.isfinite(scene.u.x.array).all()
    assert np.abs(scene.stress).max() < 1e-3 * 20e3          # from 20 kPa to ~0
    assert np.abs(scene.material.committed().tangent).max() < 1e-2 * np.abs(
        dem(packing, 1).committed().tangent).max()


def test_tension_a_granular_body_cannot_carry_stops_cleanly(packing, tmp_path):
    """A tensile traction larger than the confinement: the packing opens, its tangent
    becomes singular and no equilibrium exists. Newton must stop with a clear error
    after step cutting, and the scene keep its committed state (no NaN written, the RVEs
    as they were)."""
    from fe2dem import Traction
    mesh, _, ft = column.build(2)
    scene = Scene(mesh, ft, lambda sp: dem(packing, sp.n_points), stepping=TimeStepping(verbose=False),
                  output=str(tmp_path / "pulled"),
                  newton=NewtonOptions(max_cuts=2, max_iter=8),
                  mechanical_bcs=[Roller(column.LEFT, 0), Roller(column.RIGHT, 0),
                                  Roller(column.BOTTOM, 1), Traction(column.TOP, (0.0, 5e4))])
    u0, s0 = scene.u.x.array.copy(), scene.stress.copy()
    committed0 = scene.material.committed().stress.copy()
    with pytest.raises(ConvergenceError, match="did not converge"):
        scene.step()
    assert np.array_equal(scene.u.x.array, u0)
    assert np.array_equal(scene.stress, s0)
    assert np.allclose(scene.material.committed().stress, committed0)
    scene.close()
    import h5py
    with h5py.File(tmp_path / "pulled.h5") as f:
        f.visit(lambda name: None)
        for name in f["Function"]:
            for step in f["Function"][name]:
                assert np.isfinite(f["Function"][name][step][()]).all()


def test_time_step_far_above_eq7_with_dem_conductivity(packing):
    """With the DEM's own conductivity (eta calibrated to 2.4 W/(m K)) a step 1000 times
    Eq. 7's limit is refused with a message naming Eq. 7, or sub-stepped on request."""
    eta = dem_kernel.calibrate_eta(packing, 2.4)
    mesh, _, ft = column.build(2)

    def make(policy):
        return Scene(mesh, ft, lambda sp: dem(packing, sp.n_points, eta=eta),
                     stepping=TimeStepping(verbose=False, dt=1.0),
                     heat_options=HeatOptions(dt_policy=policy),
                     thermal_bcs=[Temperature(column.RIGHT, 1.0), Temperature(column.LEFT, 0.0)],
                     mechanical_bcs=[Roller(column.LEFT, 0), Roller(column.RIGHT, 0),
                                     Roller(column.BOTTOM, 1), Roller(column.TOP, 1)])
    scene = make("refuse")
    k = scene.material.committed().conductivity
    assert np.allclose(0.5 * np.trace(k, axis1=1, axis2=2), 2.4, rtol=0.02)
    dt = 1000 * scene.heat.critical_time_step()
    with pytest.raises(ValueError, match="Eq. 7"):
        scene.step(dt)
    assert scene.step_index == 0 and scene.t == 0.0
    sub = make("substep")
    sub.heat.set_material(k, sub.material.committed().heat_capacity)
    assert sub.heat.advance(dt) >= 1000
    assert np.isfinite(sub.T.x.array).all()
