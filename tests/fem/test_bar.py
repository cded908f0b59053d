"""The granular bar of §3.1 with the thermo-elastic material: Eqs. 26-27.

Exact 1D setting: u_x = 0 at both ends, rollers (u_y = 0) on top and bottom, nu = 0
(a square lattice has D_1122 = 0), Kx = D_1111; k/(rho c) = 1, dt = 0.01 (= Eq. 7's limit
on the 10 x 1 mesh), initial stress -100 kPa I.
"""

import numpy as np
import pytest
from mpi4py import MPI

from fe2dem import Pressure, Roller, Scene, Temperature, ThermoElastic
from fe2dem.scene_options import HeatOptions, TimeStepping
from fe2dem import analytical as an
from meshes import bar

E, BETA, SIGMA0 = 1e7, 1e-4, 100e3


def run_bar(case, t_end, nx=10, dt=0.01, confined=True, nu=0.0, policy="substep"):
    mesh, _, ft = bar.build(nx, 1)
    mat = ThermoElastic(E, nu, BETA, conductivity=1.0, heat_capacity=1.0,
                        initial_stress=-SIGMA0)
    thermal = [Temperature(bar.LEFT, 0.0 if case == 1 else 100.0),
               Temperature(bar.RIGHT, 100.0)]
    mech = [Roller(bar.LEFT, 0), Roller(bar.RIGHT, 0)]
    if confined:
        mech += [Roller(bar.TOP, 1), Roller(bar.BOTTOM, 1)]
    else:   # the paper's setting: 100 kPa on top and bottom
        mech += [Pressure(bar.TOP, SIGMA0), Pressure(bar.BOTTOM, SIGMA0), Roller(bar.BOTTOM, 1)]
    scene = Scene(mesh, ft, mat, thermal_bcs=thermal, mechanical_bcs=mech,
                  stepping=TimeStepping(dt=dt, verbose=False),
                  heat_options=HeatOptions(dt_policy=policy))
    scene.run(int(round(t_end / dt)))
    x = scene.gauss_points()[:, 0]
    gmax = lambda a: mesh.comm.allreduce(float(np.max(a)) if a.size else 0.0, op=MPI.MAX)
    T_err = gmax(np.abs(scene.T_gauss - an.bar_temperature(x, scene.t, case))) / 100
    ux = scene.spaces.evaluate(scene.u[0])
    u_err = gmax(np.abs(ux - an.bar_displacement(x, scene.t, case, BETA))) / (BETA * 100)
    sx = scene.stress[:, 0, 0] + SIGMA0
    s_ex = an.bar_thermal_stress(scene.t, case, BETA, mat.D1111)
    s_err = gmax(np.abs(sx - s_ex)) / (mat.D1111 * BETA * 100)
    return scene, T_err, u_err, s_err


@pytest.mark.parametrize("case", [1, 2])
def test_bar_against_eqs_26_27(case):
    for t_end, tol in ((0.05, 0.04), (0.5, 0.004)):
        scene, eT, eu, es = run_bar(case, t_end)
        assert eT < tol and eu < tol and es < tol, (t_end, eT, eu, es)
        assert all(s.newton.iterations == 1 for s in scene.history)   # linear: 1 solve
        assert all(s.heat_substeps == 1 for s in scene.history)       # dt = dt_m
    # the exact solution has no shear and uniform sigma_x
    assert np.ptp(scene.stress[:, 0, 0]) < 1e-6 * SIGMA0


def test_bar_backward_euler_first_order():
    errs = [run_bar(1, 0.1, nx=40, dt=dt, policy="ignore")[1] for dt in (0.02, 0.01, 0.005)]
    rates = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(np.abs(rates - 1.0) < 0.15), (errs, rates)


def test_bar_steady_stress_case2_twice_case1():
    s1 = run_bar(1, 2.0, dt=0.05, policy="ignore")[0].stress[:, 0, 0] + SIGMA0
    s2 = run_bar(2, 2.0, dt=0.05, policy="ignore")[0].stress[:, 0, 0] + SIGMA0
    assert np.allclose(s2, 2 * s1, rtol=1e-6)
    assert np.allclose(s1, -E * BETA * 50, rtol=1e-6)    # -Kx beta mean(T), mean T = 50


def test_bar_paper_setting_with_pressure():
    """Pressure instead of rollers on top/bottom: not exactly 1D (lateral expansion
    varies along x), still close to Eq. 27 for nu = 0."""
    _, eT, eu, es = run_bar(1, 0.1, confined=False)
    assert eT < 0.02 and eu < 0.01 and es < 0.06, (eT, eu, es)
