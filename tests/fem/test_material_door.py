"""The material door (fe2dem.material): a user material with only the required methods
works in a Scene; a mechanical-only material works without heat and is refused with
thermal loading; the solvers look up no optional method the door does not declare;
TrialCommitMaterial keeps trial and committed state apart."""

import pathlib
import re

import numpy as np
import pytest

from fe2dem import Pressure, Roller, Scene, Temperature, ThermoElastic
from fe2dem.errors import UserError
from fe2dem.material import (OPTIONAL_METHODS, GaussPointMaterial, MaterialResponse,
                             TrialCommitMaterial, optional_method)
from fe2dem.scene_options import HeatOptions, TimeStepping
from meshes import column

E, NU, BETA = 8.8e6, 0.3, 1e-5
K, G = E / (2 * (1 - NU)), E / (2 * (1 + NU))
MANDEL = np.array([[K + G, K - G, 0.0], [K - G, K + G, 0.0], [0.0, 0.0, 2 * G]])


class Minimal:
    """The 2D law of ThermoElastic with only the required methods (no allocate,
    discard, predict, state, ...): its size is given, its state a strain."""

    def __init__(self, n, thermal=True, s0=-2e4):
        self.n_points, self.thermal, self.s0 = n, thermal, s0
        self.eps = self.trial = np.zeros((n, 2, 2))
        self.T = self.T_trial = np.zeros(n)

    def _response(self, eps, T):
        e = eps - (BETA * T)[:, None, None] * np.eye(2)
        tr = e[:, 0, 0] + e[:, 1, 1]
        stress = self.s0 * np.eye(2) + 2 * G * e + ((K - G) * tr)[:, None, None] * np.eye(2)
        n = self.n_points
        k, rc = (np.broadcast_to(2.0 * np.eye(2), (n, 2, 2)), np.full(n, 1e6)) \
            if self.thermal else (None, None)
        return MaterialResponse(stress, np.broadcast_to(MANDEL, (n, 3, 3)).copy(), k, rc)

    def committed(self):
        return self._response(self.eps, self.T)

    def update(self, grad_du, temperature):
        self.trial = self.eps + 0.5 * (grad_du + grad_du.swapaxes(1, 2))
        self.T_trial = np.array(temperature, dtype=float)
        return self._response(self.trial, self.T_trial)

    def commit(self):
        self.eps, self.T = self.trial, self.T_trial

    def outputs(self):
        return {}


def column_scene(material, thermal=True, **kw):
    mesh, _, ft = column.build(2)
    return Scene(mesh, ft, material,
                 thermal_bcs=[Temperature(column.RIGHT, 10.0)] if thermal else [],
                 mechanical_bcs=[Roller(column.LEFT, 0), Roller(column.BOTTOM, 1),
                                 Pressure(column.TOP, 3e4)],
                 stepping=TimeStepping(dt=1e5, verbose=False), **kw)


def n_points():
    from fe2dem.spaces import Spaces
    return Spaces(column.build(2)[0]).n_points


def test_a_material_with_only_the_required_methods_works_in_a_scene():
    m = Minimal(n_points())
    assert isinstance(m, GaussPointMaterial)
    assert all(optional_method(m, name) is None for name in OPTIONAL_METHODS)
    scene = column_scene(m)
    ref = column_scene(ThermoElastic(E, NU, BETA, conductivity=2.0, heat_capacity=1e6,
                                     initial_stress=-2e4))
    for s in (scene, ref):
        s.run(2)
    assert np.abs(scene.T_gauss).max() > 1.0
    assert np.allclose(scene.stress, ref.stress, rtol=1e-10, atol=1e-6)
    assert np.allclose(scene.u.x.array, ref.u.x.array, rtol=1e-10, atol=1e-15)


def test_a_mechanical_only_material_works_without_heat():
    m = Minimal(n_points(), thermal=False)
    assert not m.committed().thermal
    scene = column_scene(m, thermal=False)
    assert scene.heat_mode == "none"
    scene.step()
    assert np.allclose(scene.stress[:, 1, 1], -3e4, rtol=1e-8)


@pytest.mark.parametrize("how", ["bcs", "mode"])
def test_thermal_loading_of_a_mechanical_only_material_is_refused(how):
    m = Minimal(n_points(), thermal=False)
    kw = dict(thermal=how == "bcs")
    if how == "mode":
        kw["heat_options"] = HeatOptions(mode="steady")
    with pytest.raises(UserError, match="mechanical only.*no thermal loading") as err:
        column_scene(m, **kw)
    assert "\n" not in str(err.value)


def test_optional_method_refuses_names_the_door_does_not_declare():
    with pytest.raises(KeyError, match="not an optional method"):
        optional_method(ThermoElastic(E, NU, BETA, n_points=2), "save_rves")
    assert optional_method(ThermoElastic(E, NU, BETA, n_points=2), "state") is not None


def test_solvers_reach_materials_only_through_the_door():
    """No hasattr/getattr on a material in fe2dem outside the door itself, except the
    required ``n_points`` and the factory test for ``update``; every optional_method
    name is declared in the door's Protocol with a docstring."""
    from fe2dem.material import OptionalMaterialMethods
    root = pathlib.Path(__file__).parents[2] / "fe2dem"
    pattern = re.compile(r"(hasattr|getattr)\((?:self\.|p\.|scene\.)?(material|m), \"(\w+)\"")
    for path in root.glob("*.py"):
        for _, _, name in pattern.findall(path.read_text()):
            assert name in ("n_points", "update"), (path.name, name)
        for name in re.findall(r"optional_method\([\w.]+, \"(\w+)\"\)", path.read_text()):
            assert name in OPTIONAL_METHODS, (path.name, name)
    for name in OPTIONAL_METHODS:
        assert getattr(OptionalMaterialMethods, name).__doc__, name


class Linear(TrialCommitMaterial):
    """sigma = 1e6 * sum of the strain increments; state: one array."""

    def __init__(self, n):
        self.start({"eps": np.zeros((n, 2, 2))})

    def trial_state(self, committed, grad_du, T):
        return {"eps": committed["eps"] + grad_du}

    def response(self, state):
        return MaterialResponse(1e6 * state["eps"], np.zeros((self.n_points, 3, 3)))

    def outputs(self):
        return {}


def test_trial_commit_base_keeps_trial_and_committed_apart():
    m = Linear(3)
    g = np.full((3, 2, 2), 1e-3)
    assert np.allclose(m.update(g, np.zeros(3)).stress, 1e3)
    assert np.allclose(m.update(g, np.zeros(3)).stress, 1e3)     # from the committed state
    assert np.allclose(m.committed().stress, 0.0)
    m.discard()
    m.commit()                                                   # nothing to commit
    assert np.allclose(m.committed().stress, 0.0)
    m.update(g, np.zeros(3))
    m.commit()
    saved = m.state()
    m.update(g, np.zeros(3))
    m.commit()
    assert np.allclose(m.committed().stress, 2e3)
    m.set_state(saved)
    assert np.allclose(m.committed().stress, 1e3)
    with pytest.raises(ValueError, match="Gauss points"):
        m.set_state({"eps": np.zeros((4, 2, 2))})
    assert not m.committed().thermal and isinstance(m, GaussPointMaterial)


def test_thermo_elastic_uses_the_base_class():
    assert issubclass(ThermoElastic, TrialCommitMaterial)
    with pytest.raises(RuntimeError, match="allocate"):
        ThermoElastic(E, NU, BETA).committed()
