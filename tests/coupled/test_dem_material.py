"""The DEM adapter behind the Gauss-point material door: Mandel conversion of Eq. 18,
trial/commit, and skipping of idle Gauss points (issue #6)."""

import numpy as np
import pytest

dem_kernel = pytest.importorskip("dem_kernel")
from fe2dem.dem_material import DEMMaterial  # noqa: E402
from fe2dem.material import tensor_to_mandel  # noqa: E402


@pytest.fixture(scope="module")
def packing():
    return dem_kernel.Packing.load(dem_kernel.packing_path("disks_random_100_20kPa.h5"))


def make(packing, n, **kw):
    return DEMMaterial(dem_kernel.RVEBatch.from_packing(packing, n, dem_kernel.DEMParams()), **kw)


def test_committed_response_is_consolidated_and_mandel_tangent_symmetric(packing):
    m = make(packing, 2)
    c = m.committed()
    p = np.trace(c.stress, axis1=1, axis2=2) / 2
    assert np.allclose(p, -20e3, rtol=0.02)                      # compression: negative
    assert np.allclose(c.tangent, c.tangent.swapaxes(1, 2))
    D = m.batch.committed_response().tangent
    assert np.allclose(c.tangent, tensor_to_mandel(D))
    assert np.all(np.linalg.eigvalsh(c.tangent) > 0)


def test_update_restarts_from_committed_state(packing):
    m = make(packing, 2)
    g = np.zeros((2, 2, 2))
    g[:, 0, 0] = -1e-4
    T = np.zeros(2)
    s1 = m.update(g, T).stress
    s2 = m.update(g, T).stress                 # a second Newton iteration, same input
    assert np.allclose(s1, s2, rtol=0, atol=1e-9 * np.abs(s1).max())
    assert np.allclose(m.committed().stress, m.batch.committed_response().stress)
    m.commit()
    assert np.allclose(m.committed().stress, s1)
    s3 = m.update(np.zeros((2, 2, 2)), T).stress  # zero increment from the new state
    assert np.allclose(s3, s1, rtol=0, atol=1e-3 * np.abs(s1).max())


def test_idle_points_skip_dem_and_catch_up(packing):
    """Points loaded below skip_tol run no DEM and answer through the tangent; their
    skipped loading is applied, whole, once it exceeds the tolerance. The result stays
    close to running DEM at every step."""
    n, steps = 4, 8
    tol = 1e-5
    ref, skip = make(packing, n), make(packing, n, skip_tol=tol)
    g = np.zeros((n, 2, 2))
    g[:2, 0, 0] = -3e-6          # below tol per step: skipped until accumulated
    g[2:, 0, 0] = -2e-5          # above tol: always computed
    T = np.zeros(n)
    s_ref0 = ref.committed().stress.copy()
    ran = []
    for _ in range(steps):
        ref.update(g, T)
        ref.commit()
        skip.update(g, T)
        ran.append(skip.last_steps > 0)
        skip.commit()
    ran = np.array(ran)
    assert ran[:, 2:].all()                              # loaded points always ran
    assert not ran[0, :2].any() and ran[:, :2].any()     # idle ones ran only when due
    assert skip.skipped > 0
    ds_ref = ref.committed().stress - s_ref0
    ds_skip = skip.committed().stress - s_ref0
    scale = np.abs(ds_ref[:, 0, 0]).max()
    assert np.abs(ds_skip - ds_ref).max() < 0.1 * scale


def test_skip_tolerance_validated(packing):
    with pytest.raises(ValueError, match="skip_tol"):
        make(packing, 1, skip_tol=-1.0)


def test_unstable_rve_is_a_failed_trial_not_a_result(packing):
    """An RVE whose dynamics blow up (huge compression applied at once) makes the update
    raise an ArithmeticError — Newton then cuts the step — and commits nothing."""
    m = DEMMaterial(dem_kernel.RVEBatch.from_packing(
        packing, 1, dem_kernel.DEMParams(strain_per_step=1.0, max_steps=50)))
    s0 = m.committed().stress.copy()
    with pytest.warns(RuntimeWarning), pytest.raises(ArithmeticError, match="unstable"):
        m.update(-0.6 * np.eye(2)[None], np.zeros(1))
    m.commit()
    assert np.array_equal(m.committed().stress, s0)


def test_predict_extrapolates_through_the_tangent_and_runs_no_dem(packing):
    """``predict`` = committed stress + D : (eps - beta dT I), no DEM, nothing to commit."""
    from fe2dem.tangent import isotropic_mandel
    m = make(packing, 2)
    c = m.committed()
    D = isotropic_mandel(2e6, 1e6)
    g = np.zeros((2, 2, 2))
    g[:, 0, 0], g[:, 0, 1] = -2e-4, 1e-4
    T = np.array([0.0, 10.0])
    r = m.predict(g, T, tangent=D)
    eps = np.array([-2e-4, 0.0, np.sqrt(2) * 0.5e-4])
    for k in range(2):
        e = eps - m.beta * T[k] * np.array([1.0, 1.0, 0.0])
        ds = D @ e
        expect = c.stress[k] + np.array([[ds[0], ds[2] / np.sqrt(2)], [ds[2] / np.sqrt(2), ds[1]]])
        assert np.allclose(r.stress[k], expect, rtol=1e-12, atol=1e-9)
    assert m.total_steps == 0
    m.commit()
    assert np.array_equal(m.committed().stress, c.stress)


def _compressed_column(packing, warm=False, **kw):
    from fe2dem import Displacement, Roller, Scene
    from fe2dem.tangent import isotropic_mandel
    from meshes import column
    mesh, _, ft = column.build(2)
    scene = Scene(mesh, ft, lambda sp: make(packing, sp.n_points, warm_start=warm),
                  tangent=isotropic_mandel(5e6, 2e6), stall_tol=0.03, verbose=False,
                  mechanical_bcs=[Roller(column.LEFT, 0), Roller(column.BOTTOM, 1),
                                  Displacement(column.TOP, -1e-3, component=1)], **kw)
    scene.step()
    return scene


def test_warm_start_and_predictor_save_dem_steps_same_answer(packing):
    """A column compressed by 0.1 %: continuing the RVEs between Newton iterations and
    predicting the first iterate from the tangent give the stress of the plain Newton
    loop (within the DEM's noise floor) for fewer DEM steps and material updates."""
    plain = _compressed_column(packing)
    fast = _compressed_column(packing, warm=True, predictor=True)
    s0 = make(packing, 1).committed().stress[0]
    ds = np.abs(plain.stress - s0).max()                  # the stress change of the step
    assert np.abs(fast.stress - plain.stress).max() < 0.05 * ds
    steps = [s.material.total_steps for s in (plain, fast)]
    assert steps[1] < 0.7 * steps[0], steps
