"""The thermo-elastic Gauss-point material: 2D law = plane stress, trial/commit."""

import numpy as np
import pytest

from fe2dem import GaussPointMaterial, ThermoElastic
from fe2dem.material import stress_to_mandel

E, NU, BETA = 8.8e6, 0.372, 1e-4


def test_interface_and_2d_constants():
    m = ThermoElastic(E, NU, BETA, n_points=5, conductivity=np.diag([1.0, 2.0]), heat_capacity=3.0)
    assert isinstance(m, GaussPointMaterial)
    K, G = m.K, m.G
    assert (K - G) / (K + G) == pytest.approx(NU) and 2 * K * (1 - NU) == pytest.approx(E)
    r = m.committed()
    assert r.stress.shape == (5, 2, 2) and r.tangent.shape == (5, 3, 3)
    assert np.allclose(r.conductivity[3], np.diag([1.0, 2.0])) and np.allclose(r.heat_capacity, 3.0)


def test_2d_law_is_plane_stress():
    rng = np.random.default_rng(3)
    g = 1e-3 * rng.standard_normal((4, 2, 2))
    T = rng.uniform(0, 50, 4)
    m = ThermoElastic(E, NU, BETA, T_ref=5.0, n_points=4, initial_stress=-2e4)
    s = m.update(g, T).stress
    eps = 0.5 * (g + g.swapaxes(1, 2)) - (BETA * (T - 5.0))[:, None, None] * np.eye(2)
    tr = np.trace(eps, axis1=1, axis2=2)
    ps = E / (1 - NU ** 2) * ((1 - NU) * eps + NU * tr[:, None, None] * np.eye(2))
    assert np.allclose(s, ps - 2e4 * np.eye(2), rtol=1e-12, atol=1e-9)
    # Mandel tangent reproduces the stress increment
    D = m.update(g, np.full(4, 5.0)).tangent
    e_m = stress_to_mandel(0.5 * (g + g.swapaxes(1, 2)))
    assert np.allclose(np.einsum("nij,nj->ni", D, e_m),
                       stress_to_mandel(m.update(g, np.full(4, 5.0)).stress + 2e4 * np.eye(2)))


def test_plane_strain_thermal_modulus():
    m = ThermoElastic(E, 0.3, BETA, n_points=1, plane="strain")
    s = m.update(np.zeros((1, 2, 2)), np.array([10.0])).stress
    assert np.allclose(s[0], -E * BETA * 10 / (1 - 2 * 0.3) * np.eye(2))
    with pytest.raises(ValueError, match="plane"):
        ThermoElastic(E, NU, BETA, plane="axisymmetric")


def test_trial_and_commit():
    m = ThermoElastic(E, NU, BETA, n_points=2)
    g = np.zeros((2, 2, 2))
    g[:, 0, 0] = 1e-3
    s1 = m.update(g, np.zeros(2)).stress
    s1b = m.update(g, np.zeros(2)).stress          # same trial again: not accumulated
    assert np.allclose(s1, s1b)
    assert np.allclose(m.committed().stress, 0)
    m.commit()
    assert np.allclose(m.committed().stress, s1)
    s2 = m.update(g, np.zeros(2)).stress           # increment on top of the commit
    assert np.allclose(s2, 2 * s1)
    assert m.outputs()["volumetric_strain"] == pytest.approx([1e-3, 1e-3])
    with pytest.raises(RuntimeError, match="allocate"):
        ThermoElastic(E, NU, BETA).committed()


@pytest.mark.parametrize("kwargs, name", [
    (dict(E=-1.0), "E"), (dict(E=0.0), "E"), (dict(E=np.inf), "E"),
    (dict(nu=1.0), "nu"), (dict(nu=-1.0), "nu"), (dict(nu=0.5, plane="strain"), "nu"),
    (dict(beta=np.nan), "beta"), (dict(T_ref=np.inf), "T_ref"),
    (dict(conductivity=-2.4), "conductivity"),
    (dict(conductivity=np.diag([1.0, -1.0])), "conductivity"),
    (dict(heat_capacity=-1.0), "heat_capacity"), (dict(plane="1d"), "plane")])
def test_constants_out_of_range_are_refused_at_construction(kwargs, name):
    """One line naming the constant (a UserError, i.e. a ValueError): E = -1 'converged'."""
    from fe2dem.errors import UserError
    args = dict(E=E, nu=NU, beta=BETA) | kwargs
    with pytest.raises(UserError, match=name) as err:
        ThermoElastic(**args)
    assert "\n" not in str(err.value)


def test_range_of_nu_depends_on_the_plane():
    """The 2D law accepts -1 < nu < 1 (the column's stand-in has nu = 0.6), plane strain
    -1 < nu < 0.5; zero conductivity and heat capacity are allowed."""
    assert ThermoElastic(E, 0.6, BETA).G > 0
    assert ThermoElastic(E, 0.45, BETA, plane="strain").K > 0
    ThermoElastic(E, NU, -BETA, conductivity=0.0, heat_capacity=0.0)
