"""Implicit RVE update (dem_kernel.implicit, DEMParams(solver="implicit"|"polish")):
Newton on the RVE's equilibrium with its stiffness matrix. Exact equilibrium, the
returned tangent is the derivative of the update itself (finite differences), objectivity
under a finite rigid rotation, agreement with the explicit relaxation within its
tolerance, the explicit fallback, and input checks."""
import numpy as np
import pytest

from dem_kernel import DEMParams, Packing, RVEBatch, packing_path
from dem_kernel.stiffness import modes_to_tensor

MU = 0.5


@pytest.fixture(scope="module")
def sheared(random100):
    """(packing, params, snapshot): a committed state after a frictional shear
    (sticking and sliding contacts)."""
    params = DEMParams(mu=MU, ftol=1e-6)
    b = RVEBatch.from_packing(random100, 1, params)
    g = np.zeros((1, 2, 2))
    g[0, 0, 1] = 2e-4
    b.apply(g, np.zeros(1))
    b.commit()
    return random100, params, b.snapshot()


def clone(sheared, **kw):
    """A batch in the ``sheared`` committed state, with parameters changed by ``kw``."""
    packing, params, snap = sheared
    b = RVEBatch.from_packing(packing, 1, DEMParams(**{**params.to_dict(), **kw}))
    b.restore(snap)
    return b


@pytest.fixture(scope="module")
def implicit(sheared):
    b = clone(sheared, solver="implicit")
    b.implicit_tangent = True
    return b


def strain(exx, eyy, exy):
    g = np.zeros((1, 2, 2))
    g[0] = [[exx, exy], [exy, eyy]]
    return g


def test_converges_to_exact_equilibrium(implicit):
    r = implicit.apply(strain(-2e-6, 1e-6, 1.5e-6), np.zeros(1))
    info = implicit.implicit_info
    assert info["implicit"][0] and info["reason"][0] == 0
    assert r.steps[0] == 0                         # no explicit DEM step
    assert r.unbalanced[0] < implicit.params.implicit_accept
    assert 1 <= info["iterations"][0] <= implicit.params.implicit_max_iter


def test_tangent_is_the_derivative_of_the_update(implicit):
    """The tangent returned with an implicit update is its own Jacobian: central
    differences of the implicit response around the same increment agree to 1e-4 (the
    contact state does not change over +-1e-9)."""
    g0 = strain(-2e-6, 1e-6, 1.5e-6)
    implicit.apply(g0, np.zeros(1))
    D = implicit.stiffness_tangent(trial=True)[0]
    h = 1e-9
    fd = np.zeros((2, 2, 2, 2))
    for k, l in ((0, 0), (1, 1), (0, 1)):
        e = np.zeros((1, 2, 2))
        e[0, k, l] = e[0, l, k] = h
        sp = implicit.apply(g0 + e, np.zeros(1)).stress[0]
        sm = implicit.apply(g0 - e, np.zeros(1)).stress[0]
        col = (sp - sm) / (2 * h)
        if k == l:
            fd[:, :, k, k] = col
        else:
            fd[:, :, 0, 1] = fd[:, :, 1, 0] = 0.5 * col
    assert implicit.implicit_info["implicit"][0]
    err = np.abs(D - fd).max() / np.abs(fd).max()
    assert err < 1e-4, err


def test_rigid_rotation_turns_the_stress(implicit):
    """A finite rigid rotation (0.3 rad) of the cell: no slip, the committed forces turn
    with their contacts, sigma' = R sigma R^T, and the affine start is already in
    equilibrium."""
    t = 0.3
    R = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    s0 = implicit.committed_response().stress[0]
    r = implicit.apply((R - np.eye(2))[None], np.zeros(1))
    assert implicit.implicit_info["implicit"][0]
    assert np.allclose(r.stress[0], R @ s0 @ R.T, rtol=0, atol=1e-6 * np.abs(s0).max())


def test_agrees_with_the_explicit_relaxation(sheared):
    """Same increment, explicit relaxation to ftol 1e-6 and implicit update: the same
    stress to 1e-3 of its magnitude (the relaxation's own tolerance and path)."""
    g = strain(-1e-5, 3e-6, 5e-6)
    exp = clone(sheared, ftol=1e-6).apply(g, np.zeros(1)).stress[0]
    b = clone(sheared, solver="implicit")
    imp = b.apply(g, np.zeros(1)).stress[0]
    assert b.implicit_info["implicit"][0]
    assert np.abs(imp - exp).max() < 1e-3 * np.abs(exp).max()


def test_polish_reaches_the_tight_equilibrium(sheared):
    g = strain(-1e-4, 3e-5, 5e-5)
    exp = clone(sheared, ftol=1e-4).apply(g, np.zeros(1))
    b = clone(sheared, ftol=1e-4, solver="polish")
    pol = b.apply(g, np.zeros(1))
    assert pol.steps[0] == exp.steps[0]            # the same relaxation first
    assert b.implicit_info["implicit"][0]
    assert pol.unbalanced[0] < b.params.implicit_accept < exp.unbalanced[0]
    assert np.abs(pol.stress - exp.stress).max() < 1e-3 * np.abs(exp.stress).max()


def test_large_increment_falls_back_to_the_explicit_update(sheared):
    """A 1e-2 shear is beyond the implicit Newton (grains move by more than the Verlet
    skin): the RVE relaxes explicitly, as the explicit solver does, and that result is
    then polished (or kept bit for bit where the polish does not converge)."""
    g = strain(0.0, 0.0, 1e-2)
    exp = clone(sheared).apply(g, np.zeros(1))
    pol = clone(sheared, solver="polish").apply(g, np.zeros(1))
    b = clone(sheared, solver="implicit")
    imp = b.apply(g, np.zeros(1))
    assert b.implicit_info["reason"][0] > 0          # the implicit update gave up
    assert imp.steps[0] == exp.steps[0] > 0
    assert np.array_equal(imp.stress, pol.stress)


def test_commit_of_an_implicit_update_is_in_equilibrium(implicit):
    """A committed implicit state is an equilibrium of the contact law: a zero increment
    from it stays put (no iteration, same stress)."""
    implicit.apply(strain(-1e-6, 0.0, 1e-6), np.zeros(1))
    implicit.commit()
    s0 = implicit.committed_response().stress[0]
    r = implicit.apply(np.zeros((1, 2, 2)), np.zeros(1))
    assert implicit.implicit_info["iterations"][0] == 0
    assert np.allclose(r.stress[0], s0, rtol=0, atol=1e-9 * np.abs(s0).max())


def test_bad_solver_settings_are_refused():
    with pytest.raises(ValueError, match="solver"):
        DEMParams(solver="newton").validate()
    with pytest.raises(ValueError, match="implicit_tol"):
        DEMParams(implicit_tol=0.0).validate()
    with pytest.raises(ValueError, match="implicit_refactor"):
        DEMParams(implicit_refactor=2.0).validate()
    ell = Packing.load(packing_path("ellipses_random_400_20kPa.h5"))
    with pytest.raises(ValueError, match="needs disk RVEs"):
        RVEBatch.from_packing(ell, 1, DEMParams(mu=0.5, solver="polish"))


def test_modes_to_tensor_of_the_stash(implicit):
    """The stashed tangent is returned for the trial state only."""
    implicit.apply(strain(-1e-6, 0.0, 0.0), np.zeros(1))
    D_trial = implicit.stiffness_tangent(trial=True)
    assert np.allclose(D_trial[0], modes_to_tensor(implicit._imp_D)[0])
    D_comm = implicit.stiffness_tangent(trial=False)
    assert not np.allclose(D_comm, D_trial, rtol=1e-12, atol=0)
