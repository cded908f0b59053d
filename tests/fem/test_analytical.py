"""Sanity of the analytical solutions (Eqs. 26-30)."""

import numpy as np
import pytest

from fe2dem import analytical as an


@pytest.mark.parametrize("case", [1, 2])
def test_eq26_initial_boundary_and_pde(case):
    x = np.linspace(0.05, 0.95, 19)
    assert np.abs(an.bar_temperature(x, 1e-7, case)).max() < 1e-2       # T(x, 0) = 0
    ends = an.bar_temperature(np.array([0.0, 1.0]), 0.01, case)
    assert np.allclose(ends, [0.0 if case == 1 else 100.0, 100.0], atol=1e-9)
    steady = an.bar_temperature(x, 50.0, case)
    assert np.allclose(steady, 100 * x if case == 1 else 100.0)
    t, h, dt = 0.05, 1e-4, 1e-6                                       # dT/dt = d2T/dx2
    dTdt = (an.bar_temperature(x, t + dt, case) - an.bar_temperature(x, t - dt, case)) / (2 * dt)
    d2T = (an.bar_temperature(x + h, t, case) - 2 * an.bar_temperature(x, t, case)
           + an.bar_temperature(x - h, t, case)) / h ** 2
    assert np.allclose(dTdt, d2T, rtol=1e-3, atol=1e-2)


@pytest.mark.parametrize("case", [1, 2])
def test_eq27_consistency(case):
    t, beta = 0.03, 1e-4
    x = np.linspace(0, 1, 2001)
    T = an.bar_temperature(x, t, case)
    from scipy.integrate import cumulative_trapezoid
    I = cumulative_trapezoid(T, x, initial=0)
    assert np.allclose(an.bar_temperature_integral(x, t, case), I, atol=1e-4)
    u = an.bar_displacement(x, t, case, beta)
    assert abs(u[0]) < 1e-15 and abs(u[-1]) < 1e-12                   # fixed ends
    assert an.bar_thermal_stress(t, case, beta, 2e7) == pytest.approx(-2e7 * beta * I[-1], rel=1e-6)


def test_eq30_polar_transformation():
    th = np.array([0.3, 1.2, 2.5, -2.0])
    x = np.stack([np.cos(th), np.sin(th)], axis=1) * 2.0
    s_r, s_t, s_rt = -3.0, 5.0, 0.7
    c, s = np.cos(th), np.sin(th)
    Q = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)     # columns e_r, e_th
    polar = np.array([[s_r, s_rt], [s_rt, s_t]])
    sigma = Q @ polar @ Q.swapaxes(1, 2)
    r, t, rt = an.polar_stress(x, sigma)
    assert np.allclose(r, s_r) and np.allclose(t, s_t) and np.allclose(rt, s_rt)


def test_ring_average():
    th = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    x = np.concatenate([np.stack([r * np.cos(th), r * np.sin(th)], 1) for r in (1.0, 2.0)])
    v = np.hypot(x[:, 0], x[:, 1]) ** 2 + np.cos(np.arctan2(x[:, 1], x[:, 0]))
    r, m = an.ring_average(x, v, np.array([0.5, 1.5, 2.5, 3.5]))
    assert np.allclose(r, [1.0, 2.0]) and np.allclose(m, [1.0, 4.0])
