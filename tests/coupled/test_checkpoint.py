"""Checkpoint and restart: a run stopped, saved and resumed in a new scene gives the
results of the uninterrupted run (elastic material to round-off, DEM RVEs exactly, since
the RVE state — positions, contacts, spring histories — is restored whole)."""

import numpy as np
import pytest

from fe2dem import Pressure, Roller, Scene, Temperature, ThermoElastic
from fe2dem.scene_options import NewtonOptions, TimeStepping
from fe2dem.checkpoint import load_checkpoint, save_checkpoint
from meshes import column

DT = 3 * 3600.0


def wave(t):
    """Square wave on the right side: 100 °C for two steps, then 0."""
    return 100.0 if int(np.floor(t / (2 * DT) - 1e-9)) % 2 == 0 else 0.0


def build(material, n=2, **options):
    mesh, _, ft = column.build(n)
    thermal = [Temperature(column.RIGHT, wave)] + [
        Temperature(s, 0.0) for s in (column.LEFT, column.BOTTOM, column.TOP)]
    return Scene(mesh, ft, material, stepping=TimeStepping(dt=DT, verbose=False),
                 thermal_bcs=thermal, newton=NewtonOptions(**options),
                 mechanical_bcs=[Roller(column.LEFT, 0), Roller(column.RIGHT, 0),
                                 Roller(column.BOTTOM, 1), Pressure(column.TOP, 2e4)])


def state(scene):
    return (scene.u.x.array.copy(), scene.T.x.array.copy(), scene.stress.copy(), scene.t)


def resumed_equals_uninterrupted(make_material, tmp_path, n_before, n_after, **options):
    full = build(make_material(), **options)
    full.run(n_before + n_after)
    first = build(make_material(), **options)
    first.run(n_before)
    save_checkpoint(first, tmp_path / "ckpt")
    second = build(make_material(), **options)   # a fresh scene, as in a new process
    load_checkpoint(second, tmp_path / "ckpt")
    assert second.step_index == n_before and second.t == first.t
    second.run(n_after)
    return state(full), state(second)


def test_elastic_restart_matches_uninterrupted(tmp_path):
    make = lambda: ThermoElastic(8.8e6, 0.372, 1e-5, conductivity=2.4, heat_capacity=1.7e6,
                                 initial_stress=-2e4)
    (u1, T1, s1, t1), (u2, T2, s2, t2) = resumed_equals_uninterrupted(make, tmp_path, 3, 3)
    assert t1 == t2
    assert np.abs(T1).max() > 1.0 and np.abs(u1).max() > 0
    # the restart is exact: bit for bit
    assert np.array_equal(u1, u2) and np.array_equal(T1, T2) and np.array_equal(s1, s2)


def test_dem_restart_matches_uninterrupted(tmp_path):
    dem_kernel = pytest.importorskip("dem_kernel")
    from fe2dem.dem_material import DEMMaterial
    packing = dem_kernel.Packing.load(dem_kernel.packing_path("disks_random_100_20kPa.h5"))
    params = dem_kernel.DEMParams(beta=5e-5)

    def make():
        return lambda sp: DEMMaterial(dem_kernel.RVEBatch.from_packing(packing, sp.n_points,
                                                                       params))
    (u1, T1, s1, _), (u2, T2, s2, _) = resumed_equals_uninterrupted(
        make, tmp_path, 2, 2, acceleration="aitken")
    assert np.abs(s1 - s1.mean(axis=0)).max() > 0       # the RVEs did diverge
    assert np.array_equal(u1, u2) and np.array_equal(s1, s2)      # bit for bit


def test_wrong_checkpoint_is_refused(tmp_path):
    mat = lambda: ThermoElastic(8.8e6, 0.372, 1e-5, conductivity=2.4, heat_capacity=1.7e6)
    small = build(mat(), n=2)
    save_checkpoint(small, tmp_path / "ckpt")
    with pytest.raises(ValueError, match="Gauss points"):
        load_checkpoint(build(mat(), n=3), tmp_path / "ckpt")
    with pytest.raises(FileNotFoundError, match="no checkpoint"):
        load_checkpoint(small, tmp_path / "other")
