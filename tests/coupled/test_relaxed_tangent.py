"""DEMMaterial(tangent="relaxed"): the Mandel tangent of update() and committed() is the
relaxed consistent tangent of each RVE (dem_kernel.stiffness), and the macro Newton of a
frictional column converges in fewer iterations with it than with Eq. 18 (issue #12)."""

import numpy as np
import pytest

dem_kernel = pytest.importorskip("dem_kernel")
from fe2dem import Pressure, Roller, Scene, Temperature  # noqa: E402
from fe2dem.scene_options import HeatOptions, NewtonOptions, TimeStepping
from fe2dem.dem_material import DEMMaterial  # noqa: E402
from fe2dem.material import tensor_to_mandel  # noqa: E402
from meshes import column  # noqa: E402


@pytest.fixture(scope="module")
def packing():
    return dem_kernel.Packing.load(dem_kernel.packing_path("disks_random_100_20kPa.h5"))


def make(packing, n, mu=0.5, **kw):
    prm = dem_kernel.DEMParams(mu=mu, beta=5e-5)
    return DEMMaterial(dem_kernel.RVEBatch.from_packing(packing, n, prm), **kw)


def test_relaxed_tangent_of_committed_and_trial_states(packing):
    m = make(packing, 2, tangent="relaxed")
    a = make(packing, 2)                                  # default: Eq. 18
    c = m.committed()
    assert np.allclose(c.tangent, tensor_to_mandel(m.batch.stiffness_tangent()))
    assert np.allclose(a.committed().tangent,
                       tensor_to_mandel(a.batch.committed_response().tangent))
    assert np.all(np.linalg.eigvalsh(c.tangent) > 0)
    assert np.trace(c.tangent[0]) < 0.9 * np.trace(a.committed().tangent[0])   # softer
    g = np.zeros((2, 2, 2))
    g[0, 0, 0] = -3e-4
    r = m.update(g, np.zeros(2))
    assert np.allclose(r.tangent, tensor_to_mandel(m.batch.stiffness_tangent(trial=True)))
    assert not np.allclose(r.tangent[0], c.tangent[0])
    snap = m.snapshot()
    m.commit()
    assert np.array_equal(m.committed().tangent, r.tangent)
    m.restore(snap)
    assert np.array_equal(m.committed().tangent, c.tangent)


def test_tangent_choice_validated(packing):
    with pytest.raises(ValueError, match="'affine' or 'relaxed'"):
        make(packing, 1, tangent="secant")
    ell = dem_kernel.Packing.load(dem_kernel.packing_path("ellipses_random_400_20kPa.h5"))
    with pytest.raises(ValueError, match="needs disk RVEs"):
        DEMMaterial(dem_kernel.RVEBatch.from_packing(ell, 1, dem_kernel.DEMParams(mu=0.5)),
                    tangent="relaxed")


def newton_iterations(packing, tangent):
    """Two steps of a 2 x 2-cell frictional column (mu = 0.5) heated on the right."""
    mesh, _, ft = column.build(2)
    scene = Scene(mesh, ft, lambda sp: make(packing, sp.n_points, tangent=tangent),
                  stepping=TimeStepping(verbose=False),
                  newton=NewtonOptions(tangent="material", balance_initial_stress=True, max_iter=60, stall_tol=0.05, stall_atol_rel=1e-2),
                  heat_options=HeatOptions(mode="steady"),
                  mechanical_bcs=[Roller(column.LEFT, 0), Roller(column.RIGHT, 0),
                                  Roller(column.BOTTOM, 1), Pressure(column.TOP, 2e4)],
                  thermal_bcs=[Temperature(column.RIGHT, 100.0),
                               Temperature(column.LEFT, 0.0)])
    its = [scene.step().newton.iterations for _ in range(2)]
    assert scene.material.tangent_fallbacks == 0
    return its


def test_relaxed_tangent_speeds_up_newton_on_a_frictional_column(packing):
    """Measured: Eq. 18 7 + 22 iterations, relaxed 4 + 10."""
    affine = newton_iterations(packing, "affine")
    relaxed = newton_iterations(packing, "relaxed")
    assert relaxed[0] <= 6 and sum(relaxed) <= 16
    assert sum(relaxed) < 0.75 * sum(affine)
