"""A failed load step leaves the whole scene exactly as before it (issue #11, item 1), a
zero increment converges at once (item 8), and Eq. 7 sub-stepping is capped (item 7).

The failing step: a benign pressure ramp up to t = 0.5 of the step, then a jump to
5e7 Pa that no RVE survives. Newton commits the sub-increments to t = 0.5, 0.75, ...
before it gives up; all of them must be undone."""

import numpy as np
import pytest

dem_kernel = pytest.importorskip("dem_kernel")
from fe2dem import ConvergenceError, Pressure, Roller, Scene, Temperature, ThermoElastic  # noqa: E402
from fe2dem.scene_options import HeatOptions, NewtonOptions, TimeStepping
from fe2dem.dem_material import DEMMaterial  # noqa: E402
from meshes import column  # noqa: E402

SIGMA0 = 2e4


@pytest.fixture(scope="module")
def packing():
    return dem_kernel.Packing.load(dem_kernel.packing_path("disks_random_100_20kPa.h5"))


def jump(t):
    """Confinement plus 2 kPa per unit time up to t = 0.5, then 5e7 Pa."""
    return SIGMA0 + 2e3 * t if t <= 0.5 else 5e7


def column_scene(material, top, **kw):
    mesh, _, ft = column.build(1)
    bcs = [Roller(column.LEFT, 0), Roller(column.BOTTOM, 1), Roller(column.RIGHT, 0),
           Pressure(column.TOP, top)]
    return Scene(mesh, ft, material, mechanical_bcs=bcs, stepping=TimeStepping(verbose=False),
                 newton=NewtonOptions(balance_initial_stress=True, tangent="material", **kw))


def committed_state(scene):
    m = scene.mechanics
    arrays = [m.u_n.x.array, m.u.x.array, m.committed_stress, scene.T.x.array,
              scene.material.committed().stress]
    batch = getattr(scene.material, "batch", None)
    if batch is not None:
        arrays += [np.asarray(a) for a in batch.committed.arrays()]
    return [np.array(a, copy=True) for a in arrays], (scene.t, scene.heat.t, scene.step_index)


def assert_same(a, b):
    (arr_a, clocks_a), (arr_b, clocks_b) = a, b
    assert clocks_a == clocks_b
    assert len(arr_a) == len(arr_b)
    for x, y in zip(arr_a, arr_b):
        assert x.shape == y.shape and np.array_equal(x, y)     # bit for bit


def dem_material(packing, n, **kw):
    return DEMMaterial(dem_kernel.RVEBatch.from_packing(packing, n, dem_kernel.DEMParams()),
                       **kw)


@pytest.mark.parametrize("warm_start", [False, True])
def test_failed_dem_step_leaves_every_part_as_before(packing, warm_start):
    scene = column_scene(lambda sp: dem_material(packing, sp.n_points, warm_start=warm_start),
                         jump, max_cuts=3, stall_tol=0.05)
    scene.step(0.2)                               # a benign step first: t = 0.2
    before = committed_state(scene)
    with pytest.raises(ConvergenceError):
        scene.step(0.8)                          # to t = 1: commits to 0.5, then fails
    assert_same(committed_state(scene), before)
    # the scene goes on as if the failed step had never been tried: bit for bit the
    # same as a twin scene that never saw it
    twin = column_scene(lambda sp: dem_material(packing, sp.n_points, warm_start=warm_start),
                        jump, max_cuts=3, stall_tol=0.05)
    twin.step(0.2)
    scene.step(0.2)
    twin.step(0.2)
    assert_same(committed_state(scene), committed_state(twin))


class Brittle(ThermoElastic):
    """Thermo-elastic until a compressive strain of 1e-3, then it fails (NaN stress)."""

    def update(self, grad_du, temperature, active=None):
        r = super().update(grad_du, temperature, active)
        if np.any(self.trial_state_["eps"][:, 1, 1] < -1e-3):
            r.stress[:] = np.nan
        return r


def test_failed_step_with_a_state_material_is_undone():
    """A material with state()/set_state() only (no snapshot) is rolled back through
    them."""
    scene = column_scene(Brittle(1e7, 0.3, 1e-5, initial_stress=-SIGMA0), jump, max_cuts=4)
    scene.step(0.2)
    before = committed_state(scene)
    with pytest.raises(ConvergenceError):
        scene.step(0.8)
    assert scene.history[-1].t == pytest.approx(0.2)
    assert_same(committed_state(scene), before)


class Stateless(Brittle):
    state = set_state = None           # hides ThermoElastic's: nothing to restore with

    def __getattribute__(self, name):
        if name in ("state", "set_state"):
            raise AttributeError(name)
        return super().__getattribute__(name)


def test_failed_step_without_material_state_marks_the_scene_broken():
    scene = column_scene(Stateless(1e7, 0.3, 1e-5, initial_stress=-SIGMA0), jump, max_cuts=4)
    with pytest.raises(ConvergenceError):
        scene.step(1.0)
    assert scene.mechanics.broken and "snapshot" in scene.mechanics.broken
    with pytest.raises(RuntimeError, match="cannot go on"):
        scene.step(0.1)


@pytest.mark.parametrize("tangent", ["material", "element"])
@pytest.mark.parametrize("balance", [True, False])
def test_hold_step_converges_at_once(packing, tangent, balance):
    """A step whose load equals the confinement: with the balanced initial state, or
    after a first step has equilibrated it, the hold step is a zero increment: no
    Newton iteration, no DEM step, nothing moves. (The equilibrating first step of an
    unbalanced state is a real step: with the affine Eq. 18 tangent, several times too
    stiff, it converges linearly and needs more than the default 25 iterations.)"""
    from fe2dem.tangent import isotropic_mandel
    tan = isotropic_mandel(3e6, 1.5e6) if tangent == "element" else "material"
    mesh, _, ft = column.build(1)
    bcs = [Roller(column.LEFT, 0), Roller(column.BOTTOM, 1), Pressure(column.RIGHT, SIGMA0),
           Pressure(column.TOP, SIGMA0)]
    scene = Scene(mesh, ft, lambda sp: dem_material(packing, sp.n_points),
                  stepping=TimeStepping(verbose=False), mechanical_bcs=bcs,
                  newton=NewtonOptions(balance_initial_stress=balance, tangent=tan, stall_tol=0.05, stall_atol_rel=1e-2, max_iter=60))
    if not balance:
        scene.step()                             # equilibrates the initial imbalance
    before = committed_state(scene)
    steps = scene.material.total_steps
    info = scene.step()
    assert info.newton.iterations == 0 and info.newton.cuts == 0
    assert scene.material.total_steps == steps
    (arr_a, _), (arr_b, _) = committed_state(scene), before
    for x, y in zip(arr_a, arr_b):
        assert np.array_equal(x, y)
    assert scene.t == pytest.approx(before[1][0] + 1.0)


def test_a_temperature_change_is_not_a_zero_increment(packing):
    mesh, _, ft = column.build(1)
    scene = Scene(mesh, ft, lambda sp: dem_material(packing, sp.n_points),
                  stepping=TimeStepping(verbose=False),
                  mechanical_bcs=[Roller(column.LEFT, 0), Roller(column.BOTTOM, 1),
                                  Roller(column.RIGHT, 0), Pressure(column.TOP, SIGMA0)],
                  thermal_bcs=[Temperature(column.TOP, 1.0)],
                  newton=NewtonOptions(balance_initial_stress=True, stall_tol=0.05, stall_atol_rel=1e-2),
                  heat_options=HeatOptions(mode="steady"))
    info = scene.step()
    assert info.newton.iterations >= 1 and scene.material.total_steps > 0


def test_substeps_are_capped_before_any_work():
    """A time step a billion times Eq. 7's limit is refused when the scene is built,
    naming the critical step and the sub-step count, not sub-stepped for hours."""
    mesh, _, ft = column.build(2)
    mat = ThermoElastic(1e7, 0.3, 1e-5, conductivity=2.4, heat_capacity=2e6)
    probe = Scene(mesh, ft, mat, thermal_bcs=[Temperature(column.RIGHT, 1.0)],
                  stepping=TimeStepping(verbose=False))
    dt_m = probe.heat.critical_time_step()
    with pytest.raises(ValueError, match=r"sub-steps.*Eq\. 7.*max_substeps"):
        Scene(mesh, ft, ThermoElastic(1e7, 0.3, 1e-5, conductivity=2.4, heat_capacity=2e6),
              thermal_bcs=[Temperature(column.RIGHT, 1.0)],
              stepping=TimeStepping(dt=1e9 * dt_m, verbose=False))
    probe.heat.max_substeps = 5
    with pytest.raises(ValueError, match="would need 7 sub-steps"):
        probe.step(6.5 * dt_m)
    assert probe.t == 0.0 and probe.step_index == 0
    assert probe.step(4.5 * dt_m).heat_substeps == 5
