"""Ellipses inside the DEM: Love stress by hand, relaxation of an overlapping pair,
thermal expansion of both semi-axes, shipped anisotropic packings."""
import os
import warnings

import numpy as np
import pytest

from dem_kernel import DEMParams, Packing, RVEBatch, packing_path
from dem_kernel.shapes import surface_points
from dem_kernel.superellipse import contact_superellipse

L, ZP = 0.06, 0.1


def _pair(l=(0.0068, 0.0021), th=(0.2, 1.1)):
    pos = np.array([[0.03, 0.03], [0.03 + l[0], 0.03 + l[1]]])
    return Packing(cell=np.diag([L, L]), positions=pos, radius=[5e-3, 4e-3],
                   ry=[3e-3, 2.5e-3], eps=[1.0, 1.0], orientation=list(th), z_p=ZP,
                   kind="superellipse")


def test_ellipse_pair_love_stress_by_hand():
    p = _pair()
    prm = DEMParams(kn=1e6, eta=1e3)
    r = RVEBatch.from_packing(p, 1, prm).committed_response()
    l = p.positions[1] - p.positions[0]
    d, nx, ny, rix, riy, rjx, rjy = contact_superellipse(l[0], l[1], 0.2, 5e-3, 3e-3, 1.0,
                                                          1.1, 4e-3, 2.5e-3, 1.0)
    assert d > 0
    n = np.array([nx, ny])
    V = L * L * ZP
    assert np.allclose(r.stress[0], np.outer(-1e6 * d * n, l) / V, rtol=1e-10)
    Rc = 1e3 * (np.hypot(rix, riy) + np.hypot(rjx, rjy))
    assert np.allclose(r.conductivity[0], np.outer(l, l) / Rc / V, rtol=1e-10)
    assert r.heat_capacity[0] == pytest.approx(2650 * 800 * np.pi * (15e-6 + 10e-6) / L ** 2)


def test_ellipse_pair_relaxes_to_separation():
    p = _pair()
    b = RVEBatch.from_packing(p, 1, DEMParams(mu=0.5, ftol=1e-6))
    r = b.apply(np.zeros((1, 2, 2)), np.zeros(1))
    assert r.converged[0]
    assert np.abs(r.stress[0]).max() < 1e-9
    q = b.to_packing(trial=True)
    P0 = surface_points(*q.positions[0], q.orientation[0], 5e-3, 3e-3, 1.0, 3000)
    c, s = np.cos(q.orientation[1]), np.sin(q.orientation[1])
    loc = (P0 - q.positions[1]) @ np.array([[c, -s], [s, c]])       # into body frame of 1
    inside = (loc[:, 0] / 4e-3) ** 2 + (loc[:, 1] / 2.5e-3) ** 2 < 1 - 1e-9
    assert not inside.any()


@pytest.mark.parametrize("th,half", [(0.0, 5e-3), (0.5 * np.pi, 3e-3)])
def test_heated_ellipse_row_both_semi_axes(th, half):
    """A periodic row of 4 equal ellipses touching end to end (along rx or ry).

    Free heating (cell follows beta dT): stress unchanged. Constrained heating: every
    overlap grows by 2 * half * beta dT (the semi-axis along the row expands)."""
    beta, dT, delta = 1e-4, 20.0, 2e-5
    sp = 2 * half - delta
    pos = np.array([[(k + 0.5) * sp, 0.02] for k in range(4)])
    p = Packing(cell=np.diag([4 * sp, 0.04]), positions=pos, radius=[5e-3] * 4,
                ry=[3e-3] * 4, eps=[1.0] * 4, orientation=[th] * 4, z_p=ZP,
                kind="superellipse")
    b = RVEBatch.from_packing(p, 2, DEMParams(beta=beta, kn=1e6))
    V = 4 * sp * 0.04 * ZP
    s0 = b.committed_response().stress[0]
    assert s0[0, 0] == pytest.approx(-4 * 1e6 * delta * sp / V, rel=1e-6)
    a = beta * dT
    g = np.zeros((2, 2, 2))
    g[0] = a * np.eye(2)
    r = b.apply(g, np.full(2, dT))
    assert r.converged.all()
    assert r.stress[0, 0, 0] == pytest.approx(s0[0, 0], rel=1e-6)
    d2 = delta + 2 * half * a
    assert r.stress[1, 0, 0] == pytest.approx(-4 * 1e6 * d2 * sp / V, rel=1e-6)


@pytest.mark.parametrize("orient,axis", [("horizontal", 0), ("vertical", 1)])
def test_shipped_ellipse_packings(orient, axis):
    path = packing_path(f"ellipses_{orient}_400_20kPa.h5")
    if not os.path.exists(path):
        pytest.skip("ellipse packings not generated")
    p = Packing.load(path)
    b = RVEBatch.from_packing(p, 1, DEMParams(mu=0.5))
    r = b.committed_response()
    s = 0.5 * (r.stress[0] + r.stress[0].T)
    assert np.abs(s + 20e3 * np.eye(2)).max() < 0.02 * 20e3
    of = b.outputs()["orientation_fabric"][0]
    assert of[axis, axis] > 0.7              # major axes stay mostly aligned


def test_rigid_rotation_of_ellipse_packing():
    path = packing_path("ellipses_horizontal_400_20kPa.h5")
    if not os.path.exists(path):
        pytest.skip("ellipse packings not generated")
    p = Packing.load(path)
    b = RVEBatch.from_packing(p, 1, DEMParams(mu=0.5))
    c = b.committed_response()
    of0 = b.outputs()["orientation_fabric"][0]
    a = 0.4
    Q = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    r = b.apply((Q - np.eye(2))[None], np.zeros(1))
    s0, s1 = c.stress[0], r.stress[0]
    assert np.allclose(s1, Q @ s0 @ Q.T, atol=2e-3 * np.abs(s0).max())
    assert np.trace(s1) == pytest.approx(np.trace(s0), rel=1e-3)
    of1 = b.outputs(trial=True)["orientation_fabric"][0]
    assert np.allclose(of1, Q @ of0 @ Q.T, atol=1e-6)


def test_inherent_anisotropy_of_ellipse_packings():
    """Horizontal major axes: contact normals mostly vertical; vertical axes the opposite.
    Eq. 18 weighs contacts by |l|^2, and the end-to-end (long) branches of horizontal
    neighbours win: the horizontal packing is stiffer along x. The two packings are
    (statistically) 90-degree rotations of each other: every anisotropy flips sign."""
    out = {}
    for orient in ("horizontal", "vertical"):
        path = packing_path(f"ellipses_{orient}_400_20kPa.h5")
        if not os.path.exists(path):
            pytest.skip("ellipse packings not generated")
        b = RVEBatch.from_packing(Packing.load(path), 1, DEMParams(mu=0.5))
        r = b.committed_response()
        out[orient] = (b.outputs()["fabric"][0], r.tangent[0], r.conductivity[0])
    fh, Dh, kh = out["horizontal"]
    fv, Dv, kv = out["vertical"]
    assert fh[1, 1] > fh[0, 0] and fv[0, 0] > fv[1, 1]
    assert Dh[0, 0, 0, 0] > 1.3 * Dh[1, 1, 1, 1] and Dv[1, 1, 1, 1] > 1.3 * Dv[0, 0, 0, 0]
    assert (kh[0, 0] - kh[1, 1]) * (kv[0, 0] - kv[1, 1]) < 0


def test_a_packing_relaxed_with_less_friction_than_it_was_made_with_warns_and_unjams():
    """The shipped ellipse packings are jammed with friction (mu_prep = 0.5). Relaxed
    frictionless (mu = 0.001) one loses its contacts, its stress falling from 20 kPa
    towards zero, so building the batch says so; at its own friction it keeps its
    stress, without the warning."""
    p = Packing.load(packing_path("ellipses_random_400_20kPa.h5"))
    with pytest.warns(RuntimeWarning, match="mu_prep=0.5"):
        loose = RVEBatch.from_packing(p, 1, DEMParams(mu=0.001))
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        jammed = RVEBatch.from_packing(p, 1, DEMParams(mu=0.5))
    zero = (np.zeros((1, 2, 2)), np.zeros(1))
    s_loose = -np.trace(loose.apply(*zero).stress[0]) / 2
    s_jammed = -np.trace(jammed.apply(*zero).stress[0]) / 2
    assert s_jammed > 0.9 * 20e3
    assert s_loose < 0.1 * 20e3


def test_a_batch_refused_for_another_reason_does_not_warn_about_friction():
    """The friction warning comes after the batch's own checks: a batch that cannot be
    built (here an implicit solver for ellipses) raises its one error, and says nothing
    about a friction it would never use."""
    p = Packing.load(packing_path("ellipses_random_400_20kPa.h5"))
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        with pytest.raises(ValueError, match="disk"):
            RVEBatch.from_packing(p, 1, DEMParams(mu=0.001, solver="polish"))
