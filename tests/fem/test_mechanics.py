"""Newton, trial/commit, boundary conditions and tangents of the mechanics solver."""

import numpy as np
import pytest

from fe2dem import (ConvergenceError, DisplacementField, Pressure, Roller, Scene,
                    Temperature, ThermoElastic, Traction)
from fe2dem.errors import UserError
from fe2dem.scene_options import HeatOptions, NewtonOptions, TimeStepping
from fe2dem.spaces import Spaces
from fe2dem.tangent import ScaledTangent, isotropic_mandel
from meshes import column

E, NU, BETA = 1e7, 0.3, 1e-4
H = np.array([[1e-3, 2e-4], [-5e-4, 3e-4]])          # affine displacement gradient
ALL = (column.LEFT, column.RIGHT, column.BOTTOM, column.TOP)


def distorted_column(n=4, seed=1):
    mesh, _, ft = column.build(n)
    x = mesh.geometry.x
    inner = (x[:, 0] > 1e-9) & (x[:, 0] < 1 - 1e-9) & (x[:, 1] > 1e-9) & (x[:, 1] < 1 - 1e-9)
    rng = np.random.default_rng(seed)
    x[inner, :2] += rng.uniform(-0.25, 0.25, (inner.sum(), 2)) / n
    return mesh, ft


def affine(x, t):
    return (t * H) @ x[:2]


@pytest.mark.parametrize("family", ["S", "Lagrange"])
def test_patch_test_displacement(family):
    mesh, ft = distorted_column()
    mat = ThermoElastic(E, NU, BETA)
    scene = Scene(Spaces(mesh, family=family), ft, mat,
                  mechanical_bcs=[DisplacementField(t, affine) for t in ALL],
                  stepping=TimeStepping(verbose=False))
    info = scene.step()
    assert info.newton.iterations == 1
    assert info.newton.residuals[-1] < 1e-10 * info.newton.residuals[0]
    X = scene.gauss_points()
    u = scene.spaces.evaluate(scene.u)
    assert np.allclose(u, X @ H.T, atol=1e-13)
    eps = 0.5 * (H + H.T)
    n = mat.n_points
    sigma = mat.response({"eps": np.broadcast_to(eps, (n, 2, 2)).copy(), "T": np.zeros(n),
                          "sigma_init": np.zeros((n, 2, 2))}).stress
    assert np.allclose(scene.stress, sigma, atol=1e-9 * np.abs(sigma).max())


def test_patch_test_traction():
    """Uniform stress s on the boundary (tractions s.n), rollers on two sides."""
    mesh, ft = distorted_column()
    s = np.array([[-3e4, 5e3], [5e3, -1e4]])
    s_diag = np.diag(np.diag(s))
    mat = ThermoElastic(E, NU, BETA)
    bcs = [Roller(column.LEFT, 0), Roller(column.BOTTOM, 1),
           Traction(column.RIGHT, s_diag @ [1, 0]), Traction(column.TOP, s_diag @ [0, 1])]
    scene = Scene(mesh, ft, mat, mechanical_bcs=bcs, stepping=TimeStepping(verbose=False))
    assert scene.step().newton.iterations == 1
    assert np.allclose(scene.stress, s_diag, atol=1e-9 * 3e4)


def test_free_thermal_expansion_is_stress_free():
    mesh, ft = distorted_column()
    dT = 30.0
    mat = ThermoElastic(E, NU, BETA, initial_stress=0.0)
    scene = Scene(mesh, ft, mat, heat_options=HeatOptions(mode="steady"),
                  thermal_bcs=[Temperature(t, dT) for t in ALL],
                  mechanical_bcs=[Roller(column.LEFT, 0), Roller(column.BOTTOM, 1)],
                  stepping=TimeStepping(verbose=False))
    scene.step()
    assert np.allclose(scene.T_gauss, dT, atol=1e-10)
    assert np.abs(scene.stress).max() < 1e-7 * E * BETA * dT
    X = scene.gauss_points()
    assert np.allclose(scene.spaces.evaluate(scene.u), BETA * dT * X, atol=1e-13)


class NonlinearElastic:
    """Hyperelastic-like: sigma = sigma_lin + a tr(eps)^3 I, from the committed strain."""

    def __init__(self, n, a=3e9):
        self.lin = ThermoElastic(E, NU, BETA, n_points=n)
        self.n_points, self.a = n, a
        self.calls = 0

    def _add(self, r, eps):
        tr = eps[:, 0, 0] + eps[:, 1, 1]
        r.stress = r.stress + (self.a * tr ** 3)[:, None, None] * np.eye(2)
        m = np.array([1.0, 1.0, 0.0])
        r.tangent = r.tangent + (3 * self.a * tr ** 2)[:, None, None] * np.outer(m, m)
        return r

    def committed(self):
        return self._add(self.lin.committed(), self.lin.committed_state["eps"])

    def update(self, grad_du, T, active=None):
        self.calls += 1
        r = self.lin.update(grad_du, T)
        return self._add(r, self.lin.trial_state_["eps"])

    def commit(self):
        self.lin.commit()

    def outputs(self):
        return {}


def _compress(n_steps, tangent="material", max_iter=25):
    mesh, ft = distorted_column(3)
    from fe2dem.spaces import Spaces
    n = Spaces(mesh).n_points
    mat = NonlinearElastic(n)
    top = lambda t: -0.02 * t
    from fe2dem import Displacement
    scene = Scene(mesh, ft, mat, stepping=TimeStepping(dt=1.0 / n_steps, verbose=False),
                  newton=NewtonOptions(tangent=tangent, eps_f=1e-10, max_iter=max_iter),
                  mechanical_bcs=[Roller(column.LEFT, 0), Roller(column.BOTTOM, 1),
                                  Displacement(column.TOP, top, 1)])
    scene.run(n_steps)
    return scene, mat


def test_newton_nonlinear_quadratic_and_path_independent():
    s1, m1 = _compress(1)
    s3, _ = _compress(3)
    # trial/commit: a path-independent material gives the same state in 1 or 3 steps
    assert np.allclose(s1.stress, s3.stress, rtol=1e-7, atol=1e-8 * np.abs(s1.stress).max())
    r = s1.history[0].newton.residuals
    assert len(r) <= 8 and r[-1] < 1e-10 * r[0], r
    # quadratic convergence: the last ratios shrink fast
    ratios = np.array(r[1:]) / np.array(r[:-1])
    assert ratios[-1] < 1e-2, r


def test_fd_and_initial_tangents():
    s_mat, _ = _compress(1)
    s_fd, m_fd = _compress(1, tangent="fd")
    scale = np.abs(s_mat.stress).max()
    assert np.allclose(s_fd.stress, s_mat.stress, rtol=1e-7, atol=1e-8 * scale)
    assert abs(s_fd.history[0].newton.iterations - s_mat.history[0].newton.iterations) <= 1
    assert m_fd.calls >= 4 * s_fd.history[0].newton.iterations   # 3 extra calls each
    s_in, _ = _compress(1, tangent="initial", max_iter=200)
    assert np.allclose(s_in.stress, s_mat.stress, rtol=1e-6, atol=1e-7 * scale)
    assert s_in.history[0].newton.iterations > s_mat.history[0].newton.iterations
    # a user callable (the linear stiffness) also converges
    D = ThermoElastic(E, NU, BETA).stiffness
    s_user, _ = _compress(1, tangent=lambda g, T: np.broadcast_to(D, (g.shape[0], 3, 3)),
                          max_iter=200)
    assert np.allclose(s_user.stress, s_mat.stress, rtol=1e-6, atol=1e-7 * scale)


class Fragile(ThermoElastic):
    """Elastic, but 'breaks' (NaN) for strain increments above ``limit``."""
    limit = 2e-3

    def update(self, grad_du, temperature, active=None):
        r = super().update(grad_du, temperature, active)
        if np.abs(grad_du).max() > self.limit:
            r.stress = r.stress * np.nan
        return r


class Refusing(ThermoElastic):
    def update(self, grad_du, temperature, active=None):
        if np.abs(grad_du).max() > Fragile.limit:
            raise ValueError("increment too large")
        return super().update(grad_du, temperature, active)


def test_step_cutting():
    mesh, _, ft = column.build(2)
    bcs = [Roller(column.LEFT, 0), Roller(column.BOTTOM, 1),
           DisplacementField(column.TOP, lambda x, t: np.vstack([0 * x[0], -7e-3 * t + 0 * x[0]]))]
    mat = Fragile(E, NU, BETA)
    scene = Scene(mesh, ft, mat, mechanical_bcs=bcs, stepping=TimeStepping(verbose=False))
    info = scene.step()
    assert info.newton.cuts >= 2 and info.newton.increments >= 4
    ref = Scene(mesh, ft, ThermoElastic(E, NU, BETA), mechanical_bcs=bcs,
                stepping=TimeStepping(verbose=False))
    ref.step()
    assert np.allclose(scene.stress, ref.stress, rtol=1e-8, atol=1e-6)
    mat2 = Fragile(E, NU, BETA)
    scene2 = Scene(mesh, ft, mat2, mechanical_bcs=bcs, newton=NewtonOptions(max_cuts=1),
                   stepping=TimeStepping(verbose=False))
    with pytest.raises(ConvergenceError, match="did not converge.*non-finite"):
        scene2.step()
    # a material that refuses an increment (ValueError, as the DEM does for
    # det(I + grad_du) <= 0) is handled the same way
    scene3 = Scene(mesh, ft, Refusing(E, NU, BETA), mechanical_bcs=bcs,
                   stepping=TimeStepping(verbose=False))
    assert scene3.step().newton.cuts >= 2
    assert np.allclose(scene3.stress, ref.stress, rtol=1e-8, atol=1e-6)
    scene4 = Scene(mesh, ft, Refusing(E, NU, BETA), mechanical_bcs=bcs, newton=NewtonOptions(max_cuts=0),
                   stepping=TimeStepping(verbose=False))
    with pytest.raises(ConvergenceError, match="ValueError: increment too large"):
        scene4.step()


def test_nan_load_is_refused():
    mesh, _, ft = column.build(2)
    scene = Scene(mesh, ft, ThermoElastic(E, NU, BETA), stepping=TimeStepping(verbose=False),
                  mechanical_bcs=[Roller(column.LEFT, 0), Roller(column.BOTTOM, 1),
                                  Pressure(column.TOP, lambda t: np.nan if t > 0 else 0.0)])
    with pytest.raises(ValueError, match="pressure on tag 4.*not finite"):
        scene.step()
    with pytest.raises(ValueError, match="not finite"):
        Scene(mesh, ft, ThermoElastic(E, NU, BETA), stepping=TimeStepping(verbose=False),
              mechanical_bcs=[Roller(column.LEFT, 0), Traction(column.TOP, [0.0, np.inf])])


def test_missing_tag_is_refused():
    from meshes import hollow_disk
    mesh, _, ft = hollow_disk.build(2, 6)
    with pytest.raises(ValueError, match=r"facet tag\(s\) \[3\] not found"):
        Scene(mesh, ft, ThermoElastic(E, NU, BETA), stepping=TimeStepping(verbose=False),
              mechanical_bcs=[Pressure(hollow_disk.INNER, 1.0), Roller(3, 0)])
    with pytest.raises(ValueError, match="not found"):
        Scene(mesh, ft, ThermoElastic(E, NU, BETA), stepping=TimeStepping(verbose=False),
              thermal_bcs=[Temperature(7, 1.0)])


def test_body_force_column():
    """Self weight, rollers on the sides and the bottom: sigma_yy = -rho g (H - y),
    sigma_xx = nu/(1-nu) sigma_yy for the 2D law (exact with quadratic u)."""
    mesh, _, ft = column.build(3)
    rho_g = 2e4
    mat = ThermoElastic(E, NU, BETA)
    scene = Scene(mesh, ft, mat, body_force=[0.0, -rho_g], stepping=TimeStepping(verbose=False),
                  mechanical_bcs=[Roller(column.LEFT, 0), Roller(column.RIGHT, 0),
                                  Roller(column.BOTTOM, 1)])
    scene.step()
    y = scene.gauss_points()[:, 1]
    syy = -rho_g * (1.0 - y)
    assert np.allclose(scene.stress[:, 1, 1], syy, atol=1e-8 * rho_g)
    lam_ratio = (mat.K - mat.G) / (mat.K + mat.G)
    assert np.allclose(scene.stress[:, 0, 0], lam_ratio * syy, atol=1e-8 * rho_g)


def test_progress_line(capsys):
    mesh, _, ft = column.build(2)
    scene = Scene(mesh, ft, ThermoElastic(E, NU, BETA, conductivity=1.0, heat_capacity=1e6),
                  stepping=TimeStepping(dt=0.5), thermal_bcs=[Temperature(column.RIGHT, 10.0)],
                  mechanical_bcs=[Roller(column.LEFT, 0), Roller(column.BOTTOM, 1)])
    scene.run(2)
    out = capsys.readouterr().out.splitlines()
    assert len(out) == 2 and out[1].startswith("step     2  t = 1")
    assert "Newton its  1" in out[0] and "|R|/|R0|" in out[0]
    # the Gauss-point temperatures reached the material
    assert np.allclose(scene.material.outputs()["temperature"].max(), scene.T_gauss.max())


def test_material_factory_and_failed_step_leaves_committed_state():
    mesh, _, ft = column.build(2)
    seen = {}

    def factory(spaces):
        seen["n"] = spaces.n_points
        return Fragile(E, NU, BETA, n_points=spaces.n_points, conductivity=1.0,
                       heat_capacity=1.0)

    bcs = [Roller(column.LEFT, 0), Roller(column.BOTTOM, 1),
           DisplacementField(column.TOP, lambda x, t: np.vstack([0 * x[0], -7e-3 * t + 0 * x[0]]))]
    scene = Scene(mesh, ft, factory, mechanical_bcs=bcs, newton=NewtonOptions(max_cuts=0),
                  stepping=TimeStepping(verbose=False, dt=1.0),
                  thermal_bcs=[Temperature(column.RIGHT, 5.0)])
    assert seen["n"] == 16 == scene.material.n_points
    T0 = scene.T.x.array.copy()
    with pytest.raises(ConvergenceError):
        scene.step()
    assert scene.t == 0.0 and np.array_equal(scene.T.x.array, T0)
    assert np.allclose(scene.stress, 0.0)


def test_balance_initial_stress():
    """An initial stress out of balance with the boundary pressure: by default the first
    step equilibrates it (deformation); with balance_initial_stress nothing moves."""
    mesh, _, ft = column.build(3)
    bcs = [Roller(column.LEFT, 0), Roller(column.BOTTOM, 1), Pressure(column.TOP, 2e4),
           Pressure(column.RIGHT, 2e4)]
    s0 = np.array([[-1.99e4, 30.0], [30.0, -2.01e4]])
    plain = Scene(mesh, ft, ThermoElastic(E, NU, BETA, initial_stress=s0), mechanical_bcs=bcs,
                  stepping=TimeStepping(verbose=False))
    plain.step()
    assert np.abs(plain.u.x.array).max() > 1e-6
    bal = Scene(mesh, ft, ThermoElastic(E, NU, BETA, initial_stress=s0), mechanical_bcs=bcs,
                newton=NewtonOptions(balance_initial_stress=True),
                stepping=TimeStepping(verbose=False))
    assert bal.step().newton.iterations == 0
    assert np.abs(bal.u.x.array).max() == 0.0
    # a later load acts on top of the balanced state
    bal.mechanics.pressures[0].value = 3e4
    bal.step()
    assert np.allclose(bal.stress[:, 1, 1] - s0[1, 1], -1e4, rtol=1e-8)


def test_jacobian_reused_for_constant_tangent():
    s_el, _ = _compress(1, tangent="initial", max_iter=200)
    assert s_el.mechanics.n_factorizations == 1
    assert s_el.history[0].newton.iterations > 3
    s_mat, _ = _compress(1)
    assert s_mat.mechanics.n_factorizations == s_mat.history[0].newton.iterations


def _heated_ring(wrong_tangent, accelerations, outer_pressure=20e3, **newton):
    """Newton iterations and displacements of one steady thermo-elastic step of a hollow
    disk (E = 8.8 MPa, nu = 0.372, 50 °C inside) with the tangent ``wrong_tangent(K, G)``,
    for each of ``accelerations``."""
    from meshes import hollow_disk

    mesh, _, ft = hollow_disk.build(3, 12, order=2)
    E, nu = 8.8e6, 0.372
    K, G = E / (2 * (1 - nu)), E / (2 * (1 + nu))
    out = {}
    for acc in accelerations:
        mat = ThermoElastic(E, nu, 1e-4, initial_stress=-20e3)
        scene = Scene(mesh, ft, mat, heat_options=HeatOptions(mode="steady"),
                      newton=NewtonOptions(tangent=wrong_tangent(K, G), eps_f=1e-6,
                                           max_iter=80, acceleration=acc, **newton),
                      stepping=TimeStepping(verbose=False),
                      thermal_bcs=[Temperature(1, 50.0), Temperature(2, 0.0)],
                      mechanical_bcs=[Pressure(1, 20e3), Pressure(2, outer_pressure)])
        info = scene.step()
        out[acc] = (info.newton.iterations, scene.u.x.array.copy())
    return out, (mesh, ft, E, nu)


def test_aitken_accelerates_a_too_stiff_tangent():
    """A tangent three times too stiff makes Newton linear (factor 2/3 per iteration);
    Aitken relaxation of the corrections converges in far fewer iterations to the same
    solution."""
    out, (mesh, ft, E, nu) = _heated_ring(lambda K, G: 3.0 * isotropic_mandel(K, G),
                                          (None, "aitken"))
    (n_plain, u_plain), (n_aitken, u_aitken) = out[None], out["aitken"]
    assert n_plain > 25
    assert n_aitken < 0.4 * n_plain, (n_plain, n_aitken)
    assert np.abs(u_aitken - u_plain).max() < 1e-5 * np.abs(u_plain).max()
    with pytest.raises(ValueError, match="acceleration"):
        Scene(mesh, ft, ThermoElastic(E, nu, 1e-4), newton=NewtonOptions(acceleration="magic"),
              stepping=TimeStepping(verbose=False))


def test_anderson_removes_two_error_modes():
    """A tangent too soft in bulk (0.6 K) and too stiff in shear (3 G) gives plain Newton
    two linear error modes of opposite signs (factors -2/3 and +2/3): Aitken's single
    factor cannot remove both; Anderson mixing of the last two corrections does, to the
    same solution."""
    out, _ = _heated_ring(lambda K, G: isotropic_mandel(0.6 * K, 3.0 * G),
                          (None, "aitken", "anderson"), outer_pressure=26e3,
                          stagnation=None)
    n_plain, u_plain = out[None]
    n_and, u_and = out["anderson"]
    assert n_plain > 25
    assert n_and < 0.3 * n_plain and n_and < out["aitken"][0], (n_plain, out["aitken"][0], n_and)
    assert np.abs(u_and - u_plain).max() < 1e-5 * np.abs(u_plain).max()


class BoundedFragile(Fragile):
    """Fragile while its bound is on, plain elastic without it: a stand-in for a
    DEMMaterial whose ``jump_reach`` stops a step that its unbounded continuation
    passes (the door's ``unbound``)."""

    def __init__(self, *args):
        super().__init__(*args)
        self.bounded, self.calls = True, []

    def unbound(self, on):
        self.calls.append(on)
        changes = self.bounded == on
        self.bounded = not on
        return changes

    def update(self, grad_du, temperature, active=None):
        if self.bounded:
            return super().update(grad_du, temperature, active)
        return ThermoElastic.update(self, grad_du, temperature, active)


def test_a_step_that_fails_bounded_is_tried_again_unbounded_and_the_bound_comes_back():
    """NewtonOptions.unbound_fallback: after its cuts the step goes on without the
    material's bound (one more cut budget) and converges to the elastic answer; the
    bound is back for the next step; switched off, the step fails as before."""
    mesh, _, ft = column.build(2)
    bcs = [Roller(column.LEFT, 0), Roller(column.BOTTOM, 1),
           DisplacementField(column.TOP, lambda x, t: np.vstack([0 * x[0], -7e-3 * t + 0 * x[0]]))]

    def scene(mat, **newton):
        return Scene(mesh, ft, mat, mechanical_bcs=bcs, stepping=TimeStepping(verbose=False),
                     newton=NewtonOptions(max_cuts=1, **newton))
    mat = BoundedFragile(E, NU, BETA)
    s = scene(mat)
    info = s.step()
    assert info.newton.unbounded and info.newton.cuts == 2     # bounded: two cuts, then
    assert mat.calls == [True, False] and mat.bounded          # unbounded, bound back
    ref = scene(ThermoElastic(E, NU, BETA))
    assert not ref.step().newton.unbounded                     # no unbound: no fallback
    stuck = BoundedFragile(E, NU, BETA)
    stuck.unbound = lambda on: stuck.calls.append(on) or False  # nothing to lift: the
    with pytest.raises(ConvergenceError, match="1 step cuts"):  # cuts are not renewed,
        scene(stuck).step()
    assert stuck.calls == [True, False]                        # and it is put back
    assert np.allclose(s.stress, ref.stress, rtol=1e-8, atol=1e-6)
    with pytest.raises(ConvergenceError, match="non-finite"):
        scene(BoundedFragile(E, NU, BETA), unbound_fallback=False).step()


class NoisyElastic:
    """A thermo-elastic material whose stress carries a deterministic 'noise' that is
    not a smooth function of the strain (as a DEM RVE's is at the level of its grain
    rearrangements): Newton's residual cannot go below it."""

    def __init__(self, base, amplitude):
        self.base, self.amplitude = base, amplitude

    def __getattr__(self, name):
        return getattr(self.base, name)

    def update(self, grad_du, temperature, active=None):
        r = self.base.update(grad_du, temperature, active)
        phase = np.sin(1e9 * grad_du[:, 0, 0] + 7e8 * grad_du[:, 1, 1])
        r.stress = r.stress + self.amplitude * phase[:, None, None] * np.eye(2)
        return r


def noisy_hollow_disk(noise, second_T0=None, **newton):
    """The hollow disk (3 x 12 cells) with NoisyElastic of amplitude ``noise`` (0: the
    plain law): steady heat to T0 = 50 °C, then, if ``second_T0`` is given, to it from
    t > 1; Newton without step cuts (eps_f 1e-4, 12 iterations unless ``newton`` says
    otherwise)."""
    from meshes import hollow_disk
    mesh, _, ft = hollow_disk.build(3, 12, order=2)
    mat = ThermoElastic(8.8e6, 0.372, 1e-4, initial_stress=-20e3)
    mat.allocate(Spaces(mesh).n_points)
    T0 = 50.0 if second_T0 is None else (lambda t: 50.0 if t <= 1.0 else second_T0)
    return Scene(mesh, ft, NoisyElastic(mat, noise) if noise else mat,
                 heat_options=HeatOptions(mode="steady"),
                 newton=NewtonOptions(**dict(dict(eps_f=1e-4, max_iter=12, max_cuts=0),
                                             **newton)),
                 stepping=TimeStepping(verbose=False),
                 thermal_bcs=[Temperature(1, T0), Temperature(2, 0.0)],
                 mechanical_bcs=[Pressure(1, 20e3), Pressure(2, 20e3)])


def test_stall_test_accepts_the_best_iterate_at_a_noise_floor():
    """With a stress noise above what Eq. 22 needs, plain Newton hits its cap; with
    stall_tol the step is accepted at its best iterate after a few iterations, close to
    the noise-free solution."""
    scene = noisy_hollow_disk
    exact = scene(0.0)
    exact.step()
    with pytest.raises(ConvergenceError):
        scene(300.0).step()
    noisy = scene(300.0, stall_tol=0.05)
    info = noisy.step()
    assert info.newton.stalled and info.newton.iterations < 12
    r = info.newton.residuals
    assert r[-1] == min(r[1:])                          # the best iterate was taken
    du = np.abs(noisy.u.x.array - exact.u.x.array).max()
    assert du < 0.05 * np.abs(exact.u.x.array).max()
    with pytest.raises(ValueError, match="stall_tol"):
        scene(0.0, stall_tol=-1.0)


def test_stall_force_scale_ends_noisy_hold_steps_but_not_improving_newton():
    """stall_atol_rel: a step whose R0 is already at the noise level (the inner
    temperature changes by 1 %) cannot pass a relative test and fails; with the force
    scale it ends at its best iterate, close to the noise-free answer. A Newton that is
    still improving (a tangent three times too stiff, linear convergence) is not cut
    short, unlike with an absolute floor of the same size."""
    E, nu = 8.8e6, 0.372

    def scene(noise, **kw):
        return noisy_hollow_disk(noise, 50.5, **kw)
    exact = scene(0.0)
    exact.step()
    exact.step()
    relative = scene(300.0, stall_tol=0.05)
    assert relative.step().newton.stalled          # the heating step: R0 >> noise
    with pytest.raises(ConvergenceError):
        relative.step()                             # the 1 % step: R0 ~ noise
    noisy = scene(300.0, stall_tol=0.05, stall_atol_rel=0.05)
    noisy.step()
    info = noisy.step()
    assert info.newton.stalled and info.newton.iterations < 12
    du = np.abs(noisy.u.x.array - exact.u.x.array).max()
    assert du < 0.05 * np.abs(exact.u.x.array).max()
    # no noise, linear convergence: the force scale never fires, an absolute floor does
    K, G = E / (2 * (1 - nu)), E / (2 * (1 + nu))
    stiff = 3.0 * np.array([[K + G, K - G, 0], [K - G, K + G, 0], [0, 0, 2 * G]])
    its = {}
    for name, kw in (("plain", {}), ("stall", dict(stall_atol_rel=0.05)),
                     ("floor", dict(atol_rel=0.05))):
        sc = scene(0.0, tangent=stiff, eps_f=1e-3, max_iter=60, **kw)
        i = sc.step()
        its[name] = (i.newton.iterations, i.newton.stalled)
    assert its["stall"] == its["plain"] and not its["plain"][1]
    assert its["floor"][0] < 0.5 * its["plain"][0], its
    with pytest.raises(ValueError, match="stall_atol_rel"):
        scene(0.0, stall_atol_rel=0.0)


def test_stall_committed_ends_a_step_below_the_noise_of_the_committed_state():
    """stall_committed: after a heating step accepted at the noise floor, a step whose
    R0 is far below that noise (inner temperature +0.1 %) cannot pass Eq. 22 nor the
    relative stall test and fails; with the committed state's own residual as the
    floor it ends at its best iterate, close to the noise-free answer, in a few
    iterations."""
    def scene(noise, **kw):
        return noisy_hollow_disk(noise, 50.05, stall_tol=0.05, **kw)
    exact = scene(0.0)
    exact.step()
    exact.step()
    plain = scene(300.0)
    assert plain.step().newton.stalled
    with pytest.raises(ConvergenceError):
        plain.step()
    floor = scene(300.0, stall_committed=True)
    first = floor.step()
    assert first.newton.stalled
    assert floor.mechanics.newton.accepted_residual == first.newton.residuals[-1] > 0
    info = floor.step()
    assert info.newton.stalled and info.newton.iterations < 12
    assert info.newton.residuals[-1] <= first.newton.residuals[-1]
    du = np.abs(floor.u.x.array - exact.u.x.array).max()
    assert du < 0.05 * np.abs(exact.u.x.array).max()


class FlickeringElastic(NoisyElastic):
    """NoisyElastic whose updates within one Newton attempt, from the third on, add a
    pressure that flips sign with every update (``amplitude2``): like ``DEMMaterial`` with
    ``skip_tol``, where a point that ran once keeps running, an update depends on the
    attempt's earlier updates, not on the iterate alone. ``attempt_mark``/``rewind``
    (the door's optional methods) make an earlier update reproducible; ``rewindable =
    False`` hides them."""

    def __init__(self, base, amplitude, amplitude2, rewindable=True):
        super().__init__(base, amplitude)
        self.amplitude2, self.count = amplitude2, 0
        if rewindable:
            self.attempt_mark = lambda: self.count
            self.rewind = lambda mark: setattr(self, "count", mark)

    def discard(self):
        self.count = 0
        self.base.discard()

    def update(self, grad_du, temperature, active=None):
        r = super().update(grad_du, temperature, active)
        if self.count >= 2:      # from the third update of an attempt on
            r.stress = r.stress + self.amplitude2 * (-1.0) ** self.count * np.eye(2)
        self.count += 1
        return r


def test_stall_commits_the_best_iterate_it_measured():
    """The stall test goes back to the attempt's best iterate with one more update. For
    a material whose updates depend on the attempt's earlier ones (DEMMaterial with
    skip_tol; here FlickeringElastic) that update used to differ from the measured one:
    the step committed a state whose residual was far above the one recorded (the
    paper's granular column: recorded 6.2 N/m, committed 418 N/m, and every later
    sub-increment failed). Now the material is rewound to that iterate's mark (the
    committed residual is the recorded one, bit for bit), and without the mark the
    residual is measured again and the attempt fails instead of committing it."""
    from meshes import hollow_disk
    mesh, _, ft = hollow_disk.build(3, 12, order=2)
    n = Spaces(mesh).n_points

    def scene(rewindable):
        mat = ThermoElastic(8.8e6, 0.372, 1e-4, initial_stress=-20e3)
        mat.allocate(n)
        return Scene(mesh, ft, FlickeringElastic(mat, 300.0, 5e3, rewindable),
                     heat_options=HeatOptions(mode="steady"),
                     newton=NewtonOptions(eps_f=1e-4, max_iter=12, max_cuts=0,
                                          stall_tol=0.05),
                     stepping=TimeStepping(verbose=False),
                     thermal_bcs=[Temperature(1, 50.0), Temperature(2, 0.0)],
                     mechanical_bcs=[Pressure(1, 20e3), Pressure(2, 20e3)])
    sc = scene(True)
    info = sc.step()
    r = info.newton.residuals
    assert info.newton.stalled and r[-1] == min(r[1:]) < 0.05 * r[0]
    committed = sc.mechanics.assemble_residual().norm()     # sigma = the committed stress
    assert committed == r[-1] == sc.mechanics.newton.accepted_residual
    with pytest.raises(ConvergenceError, match="did not reproduce its residual"):
        scene(False).step()


class WarmElastic(NoisyElastic):
    """NoisyElastic whose updates continue the last trial, like ``DEMMaterial(warm_start=
    True)``: every update of an attempt after the first adds ``drift`` more of a
    pressure whose sign varies from point to point (the slips piling up along the
    iterates' path, no mean load); ``discard`` starts again from the committed state.
    Its ``attempt_mark`` is None once the attempt has a trial: no later update can
    repeat an earlier one."""

    def __init__(self, base, amplitude, drift):
        super().__init__(base, amplitude)
        self.drift, self.count = drift, 0

    def discard(self):
        self.count = 0
        self.base.discard()

    def attempt_mark(self):
        return None if self.count else 0

    def rewind(self, mark):
        self.count = mark

    def update(self, grad_du, temperature, active=None):
        r = super().update(grad_du, temperature, active)
        sign = np.sign(np.sin(1.7 * np.arange(len(r.stress)) + 0.3))
        r.stress = r.stress + self.drift * self.count * sign[:, None, None] * np.eye(2)
        self.count += 1
        return r


def warm_hollow_disk(wrap, stiff=3.0, **newton):
    """The hollow disk (3 x 12 cells), steady heat to T0 = 50 °C, with the thermo-elastic
    law wrapped by ``wrap(law)`` (None: the plain law) and a Newton tangent ``stiff``
    times the law's (eps_f 1e-4, 40 iterations, no cuts, stall_tol 0.05, unless
    ``newton`` says otherwise)."""
    from meshes import hollow_disk
    mesh, _, ft = hollow_disk.build(3, 12, order=2)
    E, nu = 8.8e6, 0.372
    K, G = E / (2 * (1 - nu)), E / (2 * (1 + nu))
    tangent = stiff * np.array([[K + G, K - G, 0], [K - G, K + G, 0], [0, 0, 2 * G]])
    law = ThermoElastic(E, nu, 1e-4, initial_stress=-20e3)
    law.allocate(Spaces(mesh).n_points)
    return Scene(mesh, ft, law if wrap is None else wrap(law),
                 heat_options=HeatOptions(mode="steady"),
                 newton=NewtonOptions(**dict(dict(eps_f=1e-4, max_iter=40, max_cuts=0,
                                                  stall_tol=0.05, tangent=tangent),
                                             **newton)),
                 stepping=TimeStepping(verbose=False),
                 thermal_bcs=[Temperature(1, 50.0), Temperature(2, 0.0)],
                 mechanical_bcs=[Pressure(1, 20e3), Pressure(2, 20e3)])


def test_stall_with_a_warm_started_material_ends_at_the_last_iterate_it_measured():
    """A warm-started material (WarmElastic, as DEMMaterial(warm_start=True)) cannot
    repeat the update of its best iterate: going back continued the last trial and
    added the later iterates' drift (the 40 x 160 hollow disk at T0 = 50 °C: best
    ||R|| 347, 689 measured again, and the step failed after 6 cuts). When the last
    iterate passes the stall test too, the attempt ends there: the committed residual
    is the recorded one, within the stall scale, and the answer close to the
    noise-free one."""
    exact = warm_hollow_disk(None)
    exact.step()
    sc = warm_hollow_disk(lambda law: WarmElastic(law, 300.0, 130.0))
    info = sc.step()
    r = info.newton.residuals
    assert info.newton.stalled and r[-1] > min(r[1:]) and r[-1] <= 0.05 * r[0]
    committed = sc.mechanics.assemble_residual().norm()     # sigma = the committed stress
    assert committed == r[-1] == sc.mechanics.newton.accepted_residual
    du = np.abs(sc.u.x.array - exact.u.x.array).max()
    assert du < 0.05 * np.abs(exact.u.x.array).max(), du / np.abs(exact.u.x.array).max()


class SnapshotWarmElastic(WarmElastic):
    """WarmElastic with the door's ``trial_snapshot``/``restore_trial``: its trial (the
    drift count and the law's trial state) can be copied and put back."""

    def trial_snapshot(self):
        trial = self.base.trial_state_
        return None if trial is None else (self.count, {k: v.copy() for k, v in trial.items()})

    def restore_trial(self, snap):
        self.count, trial = snap
        self.base.trial_state_ = {k: v.copy() for k, v in trial.items()}
        return True


def test_stall_goes_back_to_a_best_iterate_no_update_can_repeat_through_its_trial_copy():
    """A material whose updates continue the last trial (WarmElastic; DEMMaterial with
    jump_tol or warm_start) cannot repeat its best iterate's update. With a copy of that
    iterate's trial (``trial_snapshot``, taken at each new best) the stall test goes
    back to it exactly: the committed residual is the best one, not the last iterate's
    (the anisotropy demo at 10 beta0 stopped on "the best iterate did not reproduce its
    residual": best 10.6 N/m, 1232 when updated again)."""
    plain = warm_hollow_disk(lambda law: WarmElastic(law, 300.0, 130.0)).step()
    plain = plain.newton.residuals
    assert plain[-1] > min(plain[1:])                # ends at its last iterate
    sc = warm_hollow_disk(lambda law: SnapshotWarmElastic(law, 300.0, 130.0))
    info = sc.step()
    r = info.newton.residuals
    assert info.newton.stalled
    assert r[:-1] == plain                           # the same iterates, then back to the best
    assert r[-1] == min(r[1:-1]) < plain[-1]
    assert sc.mechanics.assemble_residual().norm() == r[-1]
    assert sc.mechanics.newton.accepted_residual == r[-1]


def test_noise_floor_test_accepts_a_residual_that_step_cuts_do_not_lower():
    """noise_cut: a stress noise (NoisyElastic, as a DEM RVE that jumps to another
    equilibrium) leaves a residual that no iteration and no step cut removes: without a
    stall test the step fails after its cuts. With the noise-floor test the half step,
    whose best residual did not fall below noise_cut times that of the full one, ends
    at its best iterate (counted as stalled, its residual in NewtonResult.noise_floor)
    close to the noise-free answer; a Newton that still improves (a tangent three times
    too stiff) never ends on it."""
    exact = noisy_hollow_disk(0.0)
    exact.step()
    kw = dict(max_cuts=3, stagnation=4, max_iter=25)
    with pytest.raises(ConvergenceError, match="no progress"):
        noisy_hollow_disk(300.0, **kw).step()
    sc = noisy_hollow_disk(300.0, noise_cut=0.5, **kw)
    info = sc.step()
    assert info.newton.stalled and info.newton.cuts == 1 and info.newton.noise_floor > 0
    assert info.newton.noise_floor == info.newton.residuals[-1]
    assert sc.mechanics.assemble_residual().norm() == info.newton.residuals[-1]
    du = np.abs(sc.u.x.array - exact.u.x.array).max()
    assert du < 0.05 * np.abs(exact.u.x.array).max()
    # the same floor above the cap: the failure names it and the cap that accepts it
    share = info.newton.noise_floor / sc.mechanics.internal_force_norm()
    with pytest.raises(ConvergenceError, match=r"a noise floor of .* above the noise cap "
                       r"1e-06 \(noise_cap_rel, --noise-cap\); a cap above") as err:
        noisy_hollow_disk(300.0, noise_cut=0.5, noise_cap_rel=1e-6, **kw).step()
    named = float(str(err.value).split("a cap above ")[1].split(" ")[0])
    assert 0.5 * share < named < 2.0 * share
    E, nu = 8.8e6, 0.372
    K, G = E / (2 * (1 - nu)), E / (2 * (1 + nu))
    stiff = 3.0 * np.array([[K + G, K - G, 0], [K - G, K + G, 0], [0, 0, 2 * G]])
    smooth = noisy_hollow_disk(0.0, tangent=stiff, eps_f=1e-3, max_iter=60, noise_cut=0.5,
                               max_cuts=2)
    i = smooth.step()
    assert not i.newton.stalled and i.newton.noise_floor == 0.0
    with pytest.raises(ValueError, match="noise_cut"):
        noisy_hollow_disk(0.0, noise_cut=1.5)


def test_stagnating_newton_ends_early_with_a_clear_failure():
    """A residual held up by stress noise (no stall test) makes no progress: the attempt
    ends after ``stagnation`` iterations instead of at the cap, with a failure that says
    so; without the test it runs to the cap."""
    from fe2dem import Pressure, Scene, Temperature, ThermoElastic
    from meshes import hollow_disk

    from fe2dem.spaces import Spaces
    mesh, _, ft = hollow_disk.build(3, 12, order=2)
    n_points = Spaces(mesh).n_points

    def run(**kw):
        mat = ThermoElastic(8.8e6, 0.372, 1e-4, initial_stress=-20e3)
        mat.allocate(n_points)
        noisy = NoisyElastic(mat, 300.0)
        calls = []
        update = noisy.update
        noisy.update = lambda *a, **k: calls.append(1) or update(*a, **k)
        sc = Scene(mesh, ft, noisy, heat_options=HeatOptions(mode="steady"),
                   newton=NewtonOptions(eps_f=1e-4, max_iter=20, max_cuts=0, **kw),
                   stepping=TimeStepping(verbose=False),
                   thermal_bcs=[Temperature(1, 50.0), Temperature(2, 0.0)],
                   mechanical_bcs=[Pressure(1, 20e3), Pressure(2, 20e3)])
        with pytest.raises(ConvergenceError) as err:
            sc.step()
        return len(calls), str(err.value)
    n_early, msg_early = run(stagnation=4)
    n_cap, msg_cap = run(stagnation=None)
    assert "no progress in 4 iterations" in msg_early and "iteration cap" in msg_cap
    assert n_early < 10 and n_cap >= 20, (n_early, n_cap)
    with pytest.raises(ValueError, match="stagnation"):
        Scene(mesh, ft, ThermoElastic(8.8e6, 0.372, 1e-4), stepping=TimeStepping(verbose=False),
              newton=NewtonOptions(stagnation=1))


class CollapsingElastic(NoisyElastic):
    """A thermo-elastic law whose points go over to another branch one group after the
    other during an attempt, as an avalanche spreading through a DEM column
    (``DEMMaterial(jump_tol=...)``): update ``i`` of an attempt (``i`` = 1 .. ``k``)
    moves a further ``1/k`` of the points onto a branch with a pressure ``drift``
    (its sign varying from point to point), so the residual rises for ``k`` iterates;
    then the law is linear on the new branch. ``rearranged`` (the door's) reports
    the points moved by the last update; :class:`QuietCollapse` has no such method."""

    def __init__(self, base, drift, k):
        super().__init__(base, 0.0)
        self.drift, self.k, self.count, self.last = drift, k, 0, 0

    def discard(self):
        self.count = self.last = 0
        self.base.discard()

    def update(self, grad_du, temperature, active=None):
        r = self.base.update(grad_du, temperature, active)
        n = len(r.stress)
        group = np.arange(n) % self.k              # the update that moves each point
        moved = group < self.count
        self.last = int(np.sum(group == self.count - 1)) if self.count <= self.k else 0
        sign = np.sign(np.sin(1.7 * np.arange(n) + 0.3))
        r.stress = r.stress + (self.drift * moved * sign)[:, None, None] * np.eye(2)
        self.count += 1
        return r

    def rearranged(self):
        return self.last


class QuietCollapse(CollapsingElastic):
    rearranged = None           # the same law, without the door's method


def test_newton_follows_a_collapse_while_points_go_over_to_other_branches():
    """The paper's 5 beta0 column with RVE B stopped at its third step: an avalanche
    spreading through the column made the residual rise for eight iterates (494 ->
    16 300 N/m), the stagnation test failed every attempt down to 1/64 of the
    increment. With the material's ``rearranged`` the windows start again after each
    iterate in which points jumped: the attempt follows the collapse and converges by
    Eq. 22 to the equilibrium of the new branch (that of a material on it from the
    start); without it, or when fewer points than ``collapse_share`` of them jump in
    an iterate, the same attempt fails on no progress."""
    k, newton = 6, dict(stagnation=4, stall_tol=None, max_iter=20)
    exact = warm_hollow_disk(lambda law: CollapsingElastic(law, 2e4, k), 1.0, **newton)
    sc = warm_hollow_disk(lambda law: CollapsingElastic(law, 2e4, k), 1.0, **newton)
    exact.mechanics.material.count = k + 1           # on the new branch from the start
    exact.mechanics.material.discard = exact.mechanics.material.base.discard
    exact.step()
    info = sc.step()
    r = info.newton.residuals
    assert not info.newton.stalled and r[-1] <= 1e-4 * r[0]
    assert max(r[2:k + 2]) > 1.5 * r[1]                # the residual rose on the way
    scale = np.abs(exact.u.x.array).max()
    assert np.abs(sc.u.x.array - exact.u.x.array).max() < 1e-3 * scale
    quiet = warm_hollow_disk(lambda law: QuietCollapse(law, 2e4, k), 1.0, **newton)
    with pytest.raises(ConvergenceError, match="no progress in 4 iterations"):
        quiet.step()
    # a sixth of the points per update is not more than half of them: no restart
    few = warm_hollow_disk(lambda law: CollapsingElastic(law, 2e4, k), 1.0,
                           collapse_share=0.5, **newton)
    with pytest.raises(ConvergenceError, match="no progress in 4 iterations"):
        few.step()
    with pytest.raises(ValueError, match="collapse_share"):
        NewtonOptions(collapse_share=1.0)


class PredictingNonlinear(NonlinearElastic):
    """NonlinearElastic with a ``predict`` (linear extrapolation through the tangent it
    is given), counting how often each is called."""

    def __init__(self, n):
        super().__init__(n)
        self.predictions = 0

    def predict(self, grad_du, T, tangent=None):
        self.predictions += 1
        c = self.committed()
        eps = 0.5 * (grad_du + grad_du.swapaxes(1, 2))
        e = np.stack([eps[:, 0, 0], eps[:, 1, 1], np.sqrt(2) * eps[:, 0, 1]], 1)
        ds = np.einsum("nab,nb->na", np.broadcast_to(tangent, (len(e), 3, 3)), e)
        c.stress = c.stress + np.stack([np.stack([ds[:, 0], ds[:, 2] / np.sqrt(2)], -1),
                                        np.stack([ds[:, 2] / np.sqrt(2), ds[:, 1]], -1)], -2)
        return c


def test_predictor_replaces_the_first_update_and_is_never_accepted():
    """With ``predictor=True`` the first iterate of each increment comes from the
    material's ``predict`` (one fewer update) and the converged state is the same; a
    step with no load change is a zero increment, accepted without prediction or
    update."""
    from fe2dem import Displacement
    from fe2dem.spaces import Spaces
    mesh, ft = distorted_column(3)
    n = Spaces(mesh).n_points
    out = []
    for predictor in (False, True):
        mat = PredictingNonlinear(n)
        scene = Scene(mesh, ft, mat, stepping=TimeStepping(dt=0.5, verbose=False),
                      newton=NewtonOptions(eps_f=1e-10, predictor=predictor),
                      mechanical_bcs=[Roller(column.LEFT, 0), Roller(column.BOTTOM, 1),
                                      Displacement(column.TOP, lambda t: -0.02 * min(t, 0.5), 1)])
        scene.run(2)                        # the second step changes no load
        its = sum(h.newton.iterations for h in scene.history)
        assert scene.history[1].newton.iterations == 0
        out.append((scene.stress.copy(), mat.calls, mat.predictions, its))
    (s_plain, calls_plain, pred_plain, its_plain), (s_pred, calls, preds, its) = out
    assert pred_plain == 0 and preds == 1
    assert np.allclose(s_pred, s_plain, rtol=1e-7, atol=1e-8 * np.abs(s_plain).max())
    assert calls == its and calls_plain == its_plain + 1       # one update per iteration
    assert calls >= 2


class Snapping(ThermoElastic):
    """nu = 0 and a compressive stress ``s(e)`` (e = -eps_yy) with a peak: elastic to
    e1, a softening (slope -E / 5) to half the peak at e2 = 3.5 e1, then elastic
    again. The Newton tangent stays the elastic one (as the DEM's fixed
    tangents do)."""
    e1 = 1e-3

    def response(self, state):
        r = super().response(state)
        e = np.maximum(-state["eps"][:, 1, 1], 0.0)
        e1, e2 = self.e1, 3.5 * self.e1
        s = np.where(e <= e1, e, np.where(e <= e2, e1 - (e - e1) / 5, 0.5 * e1 + (e - e2)))
        scale = np.divide(s, e, out=np.ones_like(e), where=e > 0)
        r.stress = r.stress * scale[:, None, None]
        return r


def _snap_build(stabilize, settle=0):
    """A column under a top pressure ramped to 1.02 x the peak over five steps of 0.2,
    then held."""
    mesh, _, ft = column.build(2)
    peak = E * Snapping.e1
    bcs = [Roller(column.LEFT, 0), Roller(column.BOTTOM, 1),
           Pressure(column.TOP, lambda t: 1.02 * peak * min(t, 1.0))]
    return Scene(mesh, ft, Snapping(E, 0.0, BETA), mechanical_bcs=bcs,
                 newton=NewtonOptions(tangent="initial", stabilize=stabilize,
                                      settle=settle),
                 stepping=TimeStepping(dt=0.2, verbose=False))


def _snap_scene(stabilize, n_hold, settle=0):
    """:func:`_snap_build` run for five steps and ``n_hold`` more."""
    scene = _snap_build(stabilize, settle)
    infos = [scene.step() for _ in range(5 + n_hold)]
    return scene, infos


def test_a_restart_in_the_middle_of_a_stabilized_collapse_is_exact(tmp_path):
    """The checkpoint keeps that the next step starts with the damper."""
    from fe2dem.checkpoint import load_checkpoint, save_checkpoint
    ref, _ = _snap_scene(0.5, 6)
    first, _ = _snap_scene(0.5, 2)
    assert first.mechanics.newton.stabilizing
    save_checkpoint(first, tmp_path / "ckpt")
    second = _snap_build(0.5)
    load_checkpoint(second, tmp_path / "ckpt")
    assert second.mechanics.newton.stabilizing
    infos = [second.step() for _ in range(4)]
    assert all(i.newton.stabilized for i in infos)
    assert np.array_equal(second.u.x.array, ref.u.x.array)


def test_stabilization_carries_a_column_through_its_collapse():
    """Past the peak the column has no equilibrium near its committed state (the next
    one is on the far side of the softening branch): the plain Newton fails at every
    cut. With the damper the step commits, out of balance by the damper's force, and
    the held load then walks the column down the softening branch to the equilibrium
    beyond it: e = e2 + (1.02 - 0.5) e1, where the damper carries nothing any more."""
    with pytest.raises(ConvergenceError):
        _snap_scene(None, 0)
    scene, infos = _snap_scene(0.5, 20)
    assert not any(i.newton.stabilized for i in infos[:4])
    assert infos[4].newton.stabilized and infos[4].newton.stabilization > 1e-3
    e_end = 3.5 * Snapping.e1 + (1.02 - 0.5) * Snapping.e1
    eps_yy = scene.stress[:, 1, 1] / E       # on the elastic branch beyond e2: s = ...
    top = -scene.displacement_at(np.array([0.5, 1.0]))[0][1]
    assert abs(top - e_end) < 2e-3 * e_end, (top, e_end)
    assert not infos[-1].newton.stabilized
    assert np.allclose(-scene.stress[:, 1, 1], 1.02 * E * Snapping.e1, rtol=1e-6)
    assert np.all(eps_yy < 0)


def test_settle_ends_the_collapse_step_at_the_far_equilibrium():
    """With ``settle`` the damped step does not hand its imbalance to the next ones: it
    goes on at its end load (pseudo-transient continuation) until the damper carries
    less than 1e-3 of the internal force, so the collapse step itself ends on the far
    side of the softening branch, e = e2 + (1.02 - 0.5) e1, and the next step starts
    undamped and in balance. Too few sub-increments leave it out of balance, as without
    settle."""
    e_end = 3.5 * Snapping.e1 + (1.02 - 0.5) * Snapping.e1
    scene, infos = _snap_scene(0.5, 1, settle=40)
    collapse = infos[4].newton
    assert collapse.stabilized and collapse.settled > 0
    assert collapse.imbalance <= 1e-3 < collapse.stabilization
    assert not scene.mechanics.newton.stabilizing
    top = -scene.displacement_at(np.array([0.5, 1.0]))[0][1]
    assert abs(top - e_end) < 2e-3 * e_end, (top, e_end)
    assert not infos[5].newton.stabilized
    assert np.allclose(-scene.stress[:, 1, 1], 1.02 * E * Snapping.e1, rtol=1e-3)
    short, infos = _snap_scene(0.5, 0, settle=1)
    assert infos[4].newton.settled == 1 and infos[4].newton.imbalance > 1e-3
    assert short.mechanics.newton.stabilizing


def test_settle_needs_a_damper():
    with pytest.raises(UserError, match="settle"):
        NewtonOptions(settle=5)


class LostContacts(ThermoElastic):
    """Every third Gauss point keeps 1 % of the stiffness (an RVE whose grains lost
    most of their contacts); its own (Eq. 18-like) tangent says so."""
    share = 0.01

    def response(self, state):
        r = super().response(state)
        c = np.where(np.arange(self.n_points) % 3 == 0, self.share, 1.0)
        r.stress = r.stress * c[:, None, None]
        r.tangent = r.tangent * c[:, None, None]
        return r


def _lost_contacts_column(tangent):
    mesh, _, ft = column.build(2)
    bcs = [Roller(column.LEFT, 0), Roller(column.BOTTOM, 1), Pressure(column.TOP, 1e4)]
    return Scene(mesh, ft, LostContacts(E, NU, BETA), mechanical_bcs=bcs,
                 newton=NewtonOptions(tangent=tangent, max_cuts=1),
                 stepping=TimeStepping(dt=1.0, verbose=False))


def test_scaled_tangent_follows_points_that_lost_their_contacts():
    """A fixed tangent as stiff as the intact points (the element-test tangent) spreads
    Newton's correction as if the soft points were intact: the error in the soft
    points falls by 1 % per iteration and the step fails. Scaled by each point's own
    stiffness over the intact one, it is the exact tangent of this linear material:
    one correction, and the displacement of the plain "material" tangent."""
    D = ThermoElastic(E, NU, BETA).stiffness
    with pytest.raises(ConvergenceError):
        _lost_contacts_column(D).step()
    scaled = ScaledTangent(D, float(np.trace(D)))
    scene = _lost_contacts_column(scaled)
    info = scene.step()
    assert info.newton.iterations == 1
    exact = _lost_contacts_column("material")
    exact.step()
    assert np.allclose(scene.u.x.array, exact.u.x.array, rtol=1e-8, atol=1e-14)
    assert np.abs(scene.u.x.array).max() > 10 * 1e4 / E       # the soft points gave way


def test_scaled_tangent_factor_is_clipped_to_floor_and_one():
    D = np.diag([3.0, 3.0, 2.0])
    t = ScaledTangent(D, 8.0, floor=1e-3)

    class R:
        tangent = np.array([np.zeros((3, 3)), 0.5 * D, 4.0 * D])
    assert np.allclose(t.scale(R), [1e-3, 0.5, 1.0])
    assert np.allclose(t(R, None, None)[1], 0.5 * D)
    with pytest.raises(ValueError, match="reference trace"):
        ScaledTangent(D, 0.0)


def test_a_prediction_inside_the_absolute_floor_is_checked_by_an_update_not_corrected():
    """With ``predictor=True`` and an absolute floor ``atol`` above the predicted
    residual, the step is checked by one true update at the predicted iterate with the
    Dirichlet values put in (no linear solve) and accepted if that update is inside the
    floor too; with the default floor the prediction is corrected as before."""
    from fe2dem import Displacement
    from fe2dem.spaces import Spaces
    mesh, ft = distorted_column(3)
    n = Spaces(mesh).n_points
    g = -1e-9                                  # a top displacement far below the floor
    out = {}
    for atol in (None, 1.0):
        mat = PredictingNonlinear(n)
        scene = Scene(mesh, ft, mat, stepping=TimeStepping(dt=1.0, verbose=False),
                      newton=NewtonOptions(eps_f=1e-10, predictor=True, atol=atol),
                      mechanical_bcs=[Roller(column.LEFT, 0), Roller(column.BOTTOM, 1),
                                      Displacement(column.TOP, lambda t: g * t, 1)])
        scene.run(1)
        res = scene.history[0].newton
        top = scene.mechanics.dirichlet_bcs[-1].dof_indices()[0]
        u_top = scene.mechanics.u.x.array[top]
        out[atol] = (res.iterations, mat.calls, mat.predictions, u_top, res.residuals)
    its, calls, preds, u_top, residuals = out[1.0]
    assert (its, calls, preds) == (0, 1, 1)
    assert np.allclose(u_top, g, rtol=1e-12, atol=0)       # the Dirichlet values are in
    assert len(residuals) == 2 and residuals[1] <= 1.0
    its_default, calls_default, _, u_default, _ = out[None]
    assert its_default >= 1 and calls_default == its_default
    assert np.allclose(u_default, g, rtol=1e-12, atol=0)
