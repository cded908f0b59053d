"""The option records of a Scene (fe2dem.scene_options): validated when made, one line
naming the field and its valid range; reachable from a Scene."""

import numpy as np
import pytest

from fe2dem.errors import UserError
from fe2dem.scene_options import HeatOptions, NewtonOptions, TimeStepping

BAD = [
    (NewtonOptions, "eps_f", 0.0, r"\(0, 1\)"), (NewtonOptions, "eps_f", 1.5, r"\(0, 1\)"),
    (NewtonOptions, "atol", -1.0, r"\[0, inf\)"), (NewtonOptions, "atol_rel", 1.0, r"\[0, 1\)"),
    (NewtonOptions, "max_iter", 0, ">= 1"), (NewtonOptions, "max_iter", 2.5, ">= 1"),
    (NewtonOptions, "max_cuts", -1, ">= 0"), (NewtonOptions, "divergence", 1.0, r"\(1, inf\)"),
    (NewtonOptions, "stall_tol", -1.0, r"\(0, 1\)"), (NewtonOptions, "stall_window", 0, ">= 1"),
    (NewtonOptions, "stall_atol_rel", 0.0, r"\(0, 1\)"), (NewtonOptions, "stagnation", 1, ">= 2"),
    (NewtonOptions, "predictor", "yes", "True or False"),
    (NewtonOptions, "acceleration", "magic", "'aitken'"),
    (NewtonOptions, "tangent", "secant", "'material', 'initial', 'fd'"),
    (NewtonOptions, "balance_initial_stress", 1, "True or False"),
    (NewtonOptions, "petsc_options", "lu", "dict"), (NewtonOptions, "eps_f", np.nan, r"\(0, 1\)"),
    (HeatOptions, "mode", "implicit", "'transient', 'steady', 'none'"),
    (HeatOptions, "dt_policy", "sometimes", "'substep', 'refuse', 'ignore'"),
    (HeatOptions, "critical_factor", 0.0, r"\(0, inf\)"), (HeatOptions, "max_substeps", 0, ">= 1"),
    (HeatOptions, "petsc_options", ["lu"], "dict"),
    (TimeStepping, "dt", 0.0, r"\(0, inf\)"), (TimeStepping, "dt", np.inf, r"\(0, inf\)"),
    (TimeStepping, "n_steps", -1, ">= 0"), (TimeStepping, "t0", np.nan, "number"),
    (TimeStepping, "output_every", 0, ">= 1"), (TimeStepping, "verbose", None, "True or False"),
]


@pytest.mark.parametrize("kind, name, value, valid", BAD)
def test_bad_value_is_refused_in_one_line_with_its_range(kind, name, value, valid):
    with pytest.raises(UserError, match=rf"^{kind.__name__}\.{name} must .*{valid}") as err:
        kind(**{name: value})
    assert "\n" not in str(err.value)


def test_defaults_and_good_values_pass():
    o = NewtonOptions(tangent=np.eye(3), atol=0.0, stall_tol=0.05, stall_window=3,
                      stall_atol_rel=1e-2, stagnation=None, acceleration="aitken",
                      petsc_options={"pc_type": "lu"})
    assert o.stall_window == 3 and NewtonOptions().eps_f == 0.01
    assert HeatOptions(mode="steady").mode == "steady" and TimeStepping(n_steps=0).n_steps == 0
    assert NewtonOptions(tangent=lambda g, T: np.eye(3)).max_iter == 25


def test_replace_validates_and_refuses_unknown_fields():
    o = NewtonOptions().replace(eps_f=1e-4, stall_tol=0.05)
    assert (o.eps_f, o.stall_tol) == (1e-4, 0.05)
    with pytest.raises(UserError, match="NewtonOptions.eps_f"):
        o.replace(eps_f=2.0)
    with pytest.raises(UserError, match="no option 'eps'"):
        o.replace(eps=0.1)
    with pytest.raises(Exception):
        o.eps_f = 0.5                      # frozen


def test_every_option_is_reachable_from_a_scene():
    """divergence, stall_window and petsc_options reach the solvers; a field instead of
    a record is refused in one line."""
    from fe2dem import Roller, Scene, Temperature, ThermoElastic, Pressure
    from meshes import column
    mesh, _, ft = column.build(2)
    newton = NewtonOptions(divergence=1e3, stall_window=4, max_cuts=1,
                           petsc_options={"pc_factor_mat_solver_type": "petsc"})
    scene = Scene(mesh, ft, ThermoElastic(8.8e6, 0.3, 1e-5, initial_stress=-2e4),
                  thermal_bcs=[Temperature(column.RIGHT, 10.0)],
                  mechanical_bcs=[Roller(column.LEFT, 0), Roller(column.BOTTOM, 1),
                                  Pressure(column.TOP, 2e4)],
                  stepping=TimeStepping(dt=0.5, n_steps=2, t0=1.0, verbose=False),
                  newton=newton,
                  heat_options=HeatOptions(dt_policy="ignore", critical_factor=2.0,
                                           max_substeps=3, petsc_options={"pc_type": "cholesky"}))
    assert scene.mechanics.newton.options is newton
    assert scene.mechanics.ksp.getPC().getFactorSolverType() == "petsc"
    assert scene.heat.ksp.getPC().getType() == "cholesky"
    assert (scene.heat.policy, scene.heat.b, scene.heat.max_substeps) == ("ignore", 2.0, 3)
    assert (scene.t, scene.dt, scene.n_steps) == (1.0, 0.5, 2)
    scene.run()
    assert scene.t == 2.0 and scene.step_index == 2
    with pytest.raises(UserError, match="newton must be a NewtonOptions"):
        Scene(mesh, ft, ThermoElastic(8.8e6, 0.3, 1e-5), newton={"eps_f": 0.1})
