"""Staggered coupling: conductivity from the committed material state, constant-volume
heating, the column's square wave."""

import numpy as np

from fe2dem import Pressure, Roller, Scene, Temperature, ThermoElastic
from fe2dem.scene_options import HeatOptions, TimeStepping
from meshes import column

E, NU, BETA = 8.8e6, 0.372, 1e-4
SIDES = (column.LEFT, column.RIGHT, column.BOTTOM, column.TOP)


class StrainConductive(ThermoElastic):
    """k = k0 (1 - 100 tr(eps)) of the committed state: compaction raises k."""

    def committed(self):
        r = super().committed()
        tr = self.committed_state["eps"][:, 0, 0] + self.committed_state["eps"][:, 1, 1]
        r.conductivity = r.conductivity * (1 - 100 * tr)[:, None, None]
        return r


def test_conductivity_follows_committed_state():
    mesh, _, ft = column.build(2)
    mat = StrainConductive(E, NU, 0.0, conductivity=1.0, heat_capacity=1e5)  # no expansion
    scene = Scene(mesh, ft, mat, stepping=TimeStepping(dt=100.0, verbose=False),
                  thermal_bcs=[Temperature(column.RIGHT, 10.0)],
                  mechanical_bcs=[Roller(column.LEFT, 0), Roller(column.BOTTOM, 1),
                                  Pressure(column.TOP, lambda t: 1e4 * (t > 150))])
    scene.run(2)                    # heat matrix: step 1 and 2 same k (nothing compacted)
    assert scene.heat.n_assemblies == 1
    scene.run(1)                    # t = 300: k from the compaction of step 2
    assert scene.heat.n_assemblies == 2
    k = scene.heat.conductivity.x.array.reshape(-1, 2, 2)[:, 0, 0]
    assert np.all(k > 1.0)


def test_constant_volume_uniform_heating():
    """Rollers on all sides, uniform dT: sigma = -2 K beta dT I (2D law)."""
    mesh, _, ft = column.build(3)
    mat = ThermoElastic(E, NU, BETA, conductivity=2.4, heat_capacity=1.7e6, initial_stress=-2e4)
    dT = 40.0
    scene = Scene(mesh, ft, mat, heat_options=HeatOptions(mode="steady"),
                  thermal_bcs=[Temperature(s, dT) for s in SIDES],
                  mechanical_bcs=[Roller(column.LEFT, 0), Roller(column.RIGHT, 0),
                                  Roller(column.BOTTOM, 1), Roller(column.TOP, 1)],
                  stepping=TimeStepping(verbose=False))
    scene.step()
    assert np.allclose(scene.stress, (-2e4 - 2 * mat.K * BETA * dT) * np.eye(2), rtol=1e-10)


def test_column_square_wave():
    """CSR-like column, elastic: square-wave heating of the right side with 3 h steps
    (under Eq. 7's limit for k = 2.4, rho c = 1.7e6, refused otherwise): the right-side
    normal stress grows while heating, the heat matrix is assembled once."""
    mesh, _, ft = column.build(4)
    dt = 3 * 3600.0
    wave = lambda t: 100.0 if int(np.floor(t / (10 * dt) - 1e-9)) % 2 == 0 else 0.0
    mat = ThermoElastic(E, NU, 1e-5, conductivity=2.4, heat_capacity=1.7e6, initial_stress=-2e4)
    thermal = [Temperature(column.RIGHT, wave)] + [
        Temperature(s, 0.0) for s in (column.LEFT, column.BOTTOM, column.TOP)]
    scene = Scene(mesh, ft, mat, stepping=TimeStepping(dt=dt, verbose=False), thermal_bcs=thermal,
                  heat_options=HeatOptions(dt_policy="refuse"),
                  mechanical_bcs=[Roller(column.LEFT, 0), Roller(column.RIGHT, 0),
                                  Roller(column.BOTTOM, 1), Pressure(column.TOP, 2e4)])
    assert scene.heat.critical_time_step() > dt
    nsr = []
    scene.run(10, callback=lambda sc, info: nsr.append(-sc.mean_normal_stress(column.RIGHT)))
    assert np.all(np.diff(nsr) > 0)          # heating on the right: horizontal stress grows
    scene.run(60)                            # cool down (and 2 more cycles)
    assert all(s.newton.iterations == 1 for s in scene.history)
    assert scene.heat.n_assemblies == 1


def test_boundary_reactions_nsr_nst():
    """Constant stress on top, rollers elsewhere, uniform heating: the reactions give the
    mean normal stresses (NSR = NSL = sigma_xx, NST = -20 kPa)."""
    mesh, _, ft = column.build(3)
    mat = ThermoElastic(E, NU, BETA, initial_stress=-2e4)
    dT = 40.0
    scene = Scene(mesh, ft, mat, heat_options=HeatOptions(mode="steady"),
                  thermal_bcs=[Temperature(s, dT) for s in SIDES],
                  mechanical_bcs=[Roller(column.LEFT, 0), Roller(column.RIGHT, 0),
                                  Roller(column.BOTTOM, 1), Pressure(column.TOP, 2e4)],
                  stepping=TimeStepping(verbose=False))
    scene.step()
    assert np.isclose(scene.mean_normal_stress(column.TOP), -2e4, rtol=1e-9)
    nsr = scene.mean_normal_stress(column.RIGHT)
    assert np.isclose(nsr, scene.stress[:, 0, 0].mean(), rtol=1e-9)
    assert np.isclose(scene.mean_normal_stress(column.LEFT), nsr, rtol=1e-9)
    assert np.allclose(scene.boundary_traction(column.RIGHT), [nsr, 0.0], atol=1e-6)
    # laterally confined, vertically free under constant top pressure (2D law):
    # d(sigma_xx) = -2 K beta dT * 2 G / (K + G)
    K, G = mat.K, mat.G
    assert np.isclose(nsr, -2e4 - 2 * K * BETA * dT * 2 * G / (K + G), rtol=1e-9)
    # top-right corner moves up by eps_yy * H, eps_yy = 2 K beta dT / (K + G)
    u = scene.displacement_at([[1.0, 1.0], [0.5, 0.5], [3.0, 3.0]])
    assert np.allclose(u[0], [0.0, 2 * K * BETA * dT / (K + G)], atol=1e-12)
    assert np.allclose(u[1], [0.0, 0.5 * 2 * K * BETA * dT / (K + G)], atol=1e-12)
    assert np.all(np.isnan(u[2]))
