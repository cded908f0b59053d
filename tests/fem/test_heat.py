"""Heat conduction: Eq. 7 policy, matrix reuse, steady state, fluxes, sources, anisotropy."""

import numpy as np
import pytest

from fe2dem import HeatFlux, HeatProblem, Spaces, Temperature, TemperatureField
from fe2dem.bcs import square_wave
from fe2dem.scene_options import HeatOptions
from meshes import bar, column


def bar_problem(policy="substep", nx=10, **kw):
    """The bar's heat problem; ``kw``: further HeatOptions."""
    mesh, _, ft = bar.build(nx, 1)
    s = Spaces(mesh)
    hp = HeatProblem(s, ft, [Temperature(bar.LEFT, 0.0), Temperature(bar.RIGHT, 100.0)],
                     conductivity=1.0, heat_capacity=1.0,
                     options=HeatOptions(dt_policy=policy, **kw))
    return s, hp


def test_critical_time_step_eq7():
    s, hp = bar_problem()
    assert hp.critical_time_step() == pytest.approx(0.01, rel=1e-9)   # l_e^2 rho c / k
    hp.set_material(np.diag([2.0, 6.0]), 8.0)                          # mean k = 4
    assert hp.critical_time_step() == pytest.approx(0.01 * 8 / 4, rel=1e-9)
    s, hp = bar_problem(critical_factor=2.0)
    assert hp.critical_time_step() == pytest.approx(0.005, rel=1e-9)


def test_policy_refuse():
    s, hp = bar_problem("refuse")
    hp.advance(0.01)                     # at the limit: accepted
    with pytest.raises(ValueError, match=r"exceeds the critical step of Eq. 7.*0.01"):
        hp.advance(0.03)
    with pytest.raises(ValueError, match="policy"):
        bar_problem("sometimes")


def test_policy_substep_equals_small_steps():
    s, hp = bar_problem("substep")
    assert hp.advance(0.04) == 4
    s2, hp2 = bar_problem("substep")
    for _ in range(4):
        assert hp2.advance(0.01) == 1
    assert hp.t == pytest.approx(0.04) and hp2.t == pytest.approx(0.04)
    assert np.allclose(hp.T.x.array, hp2.T.x.array, rtol=1e-12, atol=1e-10)
    s3, hp3 = bar_problem("ignore")
    assert hp3.advance(0.04) == 1
    assert not np.allclose(hp3.T.x.array, hp.T.x.array, atol=1e-3)


def test_matrix_reused_until_material_or_dt_changes():
    s, hp = bar_problem()
    for _ in range(3):
        hp.advance(0.01)
    assert hp.n_assemblies == 1
    hp.set_material(1.0, 1.0)            # same values: still reused
    hp.advance(0.01)
    assert hp.n_assemblies == 1
    hp.set_material(0.5, 1.0)
    hp.advance(0.01)
    assert hp.n_assemblies == 2
    hp.advance(0.005)
    assert hp.n_assemblies == 3


def test_steady_has_no_transient_terms():
    s, hp = bar_problem()
    hp.solve_steady()
    T1 = hp.T.x.array.copy()
    hp2 = bar_problem()[1]
    hp2.set_material(1.0, 1e12)
    hp2.advance(0.001)                   # history must not matter for a steady solve
    hp2.solve_steady()
    assert np.allclose(hp2.T.x.array, T1, atol=1e-9)
    X = s.gauss_points()
    assert np.allclose(hp.temperature_at_gauss_points(), 100 * X[:, 0], atol=1e-9)


def test_source_flux_and_anisotropic_conductivity():
    mesh, _, ft = column.build(4)
    s = Spaces(mesh)
    # uniform source, T = 0 left and right: T = Q x (1 - x) / (2 k_xx) (exact in S2)
    k = np.diag([2.0, 7.0])
    hp = HeatProblem(s, ft, [Temperature(column.LEFT, 0.0), Temperature(column.RIGHT, 0.0)],
                     source=lambda t: 8.0, conductivity=k)
    hp.solve_steady()
    x = s.gauss_points()
    T_ex = 8 * x[:, 0] * (1 - x[:, 0]) / 4
    assert np.allclose(hp.temperature_at_gauss_points(), T_ex, atol=1e-10)
    # outward flux q on top, T = 0 on the bottom: T = -q y / k_yy
    hp = HeatProblem(s, ft, [Temperature(column.BOTTOM, 0.0), HeatFlux(column.TOP, 14.0)],
                     conductivity=k)
    hp.solve_steady()
    assert np.allclose(hp.temperature_at_gauss_points(), -14.0 * x[:, 1] / 7.0, atol=1e-10)


def test_time_varying_boundary_square_wave():
    wave = square_wave(0.1, 0.1, 100.0)
    assert [wave(t) for t in (0.05, 0.1, 0.1001, 0.2, 0.2001)] == [100, 100, 0, 0, 100]
    mesh, _, ft = bar.build(10, 1)
    s = Spaces(mesh)
    hp = HeatProblem(s, ft, [Temperature(bar.LEFT, 0.0), Temperature(bar.RIGHT, wave)],
                     options=HeatOptions(dt_policy="substep"))
    right = []
    for _ in range(40):
        hp.advance(0.01)
        dofs = hp.dirichlet_bcs[1].dof_indices()[0]
        right.append(hp.T.x.array[dofs].max())
    assert np.allclose(right[:10], 100.0) and np.allclose(right[10:20], 0.0)
    assert np.allclose(right[20:30], 100.0)


def test_nan_temperature_refused():
    mesh, _, ft = bar.build(4, 1)
    hp = HeatProblem(Spaces(mesh), ft, [Temperature(bar.LEFT, np.nan)])
    with pytest.raises(ValueError, match="temperature on tag 1.*not finite"):
        hp.advance(0.01)
    with pytest.raises(ValueError, match="not found"):
        HeatProblem(Spaces(mesh), ft, [Temperature(9, 1.0)])


def test_distorted_cells_serendipity_vs_lagrange():
    """docs/physics.md §2: on non-parallelogram cells S2 loses quadratics, Q2 keeps them.
    T = x^2 + y^2 (source -4 k) is exact with Lagrange 2, not with S2."""
    from mpi4py import MPI
    mesh, _, ft = column.build(4)
    x = mesh.geometry.x
    inner = (x[:, 0] > 1e-9) & (x[:, 0] < 1 - 1e-9) & (x[:, 1] > 1e-9) & (x[:, 1] < 1 - 1e-9)
    x[inner, :2] += np.random.default_rng(2).uniform(-0.06, 0.06, (inner.sum(), 2))
    errs = {}
    for family in ("S", "Lagrange"):
        s = Spaces(mesh, family, 2)
        bcs = [TemperatureField(tag, lambda p, t: p[0] ** 2 + p[1] ** 2)
               for tag in (column.LEFT, column.RIGHT, column.BOTTOM, column.TOP)]
        hp = HeatProblem(s, ft, bcs, source=-4.0)
        hp.solve_steady()
        X = s.gauss_points()
        e = np.abs(hp.temperature_at_gauss_points() - (X ** 2).sum(1)).max()
        errs[family] = mesh.comm.allreduce(e, op=MPI.MAX)
    assert errs["Lagrange"] < 1e-10 and errs["S"] > 1e-5, errs
