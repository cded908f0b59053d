"""Relaxed consistent tangent from the RVE's stiffness matrix (dem_kernel.stiffness,
issue #12 item 1): Eq. 18 as its affine part, closed forms (two disks, square lattice),
finite differences of the relaxed DEM response with the contact state fixed (all
sticking, all sliding), with and without the geometric terms, and objectivity."""
import numpy as np
import pytest

from dem_kernel import DEMParams, Packing, RVEBatch, packing_path
from dem_kernel.stiffness import stiffness_tangent

MODES = [np.array([[1.0, 0.0], [0.0, 0.0]]), np.array([[0.0, 0.0], [0.0, 1.0]]),
         np.array([[0.0, 1.0], [1.0, 0.0]])]


def sym_kl(D):
    return 0.5 * (D + D.swapaxes(-1, -2))


def relaxed_batch(packing, mu, n=1):
    """A batch at a tight equilibrium (ftol 1e-10) of ``packing`` with friction ``mu``."""
    b = RVEBatch.from_packing(packing, n, DEMParams(mu=mu, ftol=1e-10, max_steps=200_000))
    r = b.apply(np.zeros((n, 2, 2)), np.zeros(n))
    assert r.converged.all()
    b.commit()
    return b


@pytest.mark.parametrize("mu", [0.0, 0.3, 10.0])
def test_affine_part_is_eq18(random100, mu):
    b = RVEBatch.from_packing(random100, 1, DEMParams(mu=mu))
    if mu == 0.3:      # some friction history first, so that contacts slide and stick
        g = np.zeros((1, 2, 2))
        g[0, 0, 1] = 3e-4
        b.apply(g, np.zeros(1))
        b.commit()
    _, _, D_aff = stiffness_tangent(b, geometric=False, affine=True,
                                    slip_tol=1e-3)          # Eq. 18's own sliding test
    D18 = sym_kl(b.committed_response().tangent)
    assert np.allclose(D_aff, D18, rtol=0, atol=1e-12 * np.abs(D18).max())


def _two_disks(angle, ft):
    r1, r2, delta, L, zp = 4e-3, 3e-3, 1e-4, 0.05, 0.1
    d = r1 + r2 - delta
    n = np.array([np.cos(angle), np.sin(angle)])
    pos = np.array([[0.02, 0.02], [0.02, 0.02] + d * n])
    p = Packing(cell=np.diag([L, L]), positions=pos, radius=[r1, r2], z_p=zp,
                pairs=[[0, 1]], ft=[ft])
    return p, (r1 + r2, d * n, L * L * zp)


def _pair_stress(E, R, l0, V, ft, kn=1e6, kt=1e6):
    """Love stress of the pair after the affine deformation I + E, exactly."""
    l = (np.eye(2) + E) @ l0
    d = np.linalg.norm(l)
    n = l / d
    t = np.array([-n[1], n[0]])
    t0 = np.array([-l0[1], l0[0]]) / np.linalg.norm(l0)
    fs = ft - kt * t0 @ (E @ l0)            # slip of the contact points (first order)
    F = kn * (R - d) * n + fs * t
    return -np.outer(F, l) / (V * np.linalg.det(np.eye(2) + E))


@pytest.mark.parametrize("geometric", [True, False])
def test_two_disks_affine_closed_form_and_no_relaxed_stiffness(geometric):
    """A lone pair: both disks are rattlers (one contact each), so the relaxed tangent
    is zero; its affine part is the derivative of the pair's exact Love stress."""
    p, (R, l0, V) = _two_disks(0.4, 20.0)
    b = RVEBatch.from_packing(p, 1, DEMParams(mu=0.5))
    D, info, D_aff = stiffness_tangent(b, geometric=geometric, affine=True)
    assert np.all(D == 0.0) and info.status[0] == -1
    h = 1e-7
    for E in MODES:
        ds = (_pair_stress(h * E, R, l0, V, 20.0) - _pair_stress(-h * E, R, l0, V, 20.0)) / (2 * h)
        if not geometric:            # Eq. 18: no branch rotation, arm or volume change
            ds = np.outer(_K(l0) @ (E @ l0), l0) / V
        got = np.einsum("pqkl,kl->pq", D_aff[0], E)
        assert np.allclose(got, ds, rtol=0, atol=1e-6 * np.abs(ds).max())


def _K(l0, kn=1e6, kt=1e6):
    n = l0 / np.linalg.norm(l0)
    t = np.array([-n[1], n[0]])
    return kn * np.outer(n, n) + kt * np.outer(t, t)


@pytest.mark.parametrize("geometric", [True, False])
def test_square_lattice_relaxes_affinely_closed_form(square400, geometric):
    """Square lattice: every grain is a centre of symmetry, the non-affine term
    vanishes; D_xxxx = kn/z_p, D_xxyy = g P, D_xyxy = (kt/z_p - 2 g P)/2 (g = 1 with
    the geometric terms, P the confining pressure)."""
    b = RVEBatch.from_packing(square400, 1, DEMParams(mu=0.5))
    D, info, D_aff = stiffness_tangent(b, geometric=geometric, affine=True)
    assert info.status[0] == 0
    scale = np.abs(D).max()
    assert np.allclose(D, D_aff, rtol=0, atol=1e-10 * scale)      # relaxation is affine
    zp = b.z_p[0]
    P = -b.committed_response().stress[0, 0, 0]
    g = 1.0 if geometric else 0.0
    want = np.zeros((2, 2, 2, 2))
    want[0, 0, 0, 0] = want[1, 1, 1, 1] = 1e6 / zp
    want[0, 0, 1, 1] = want[1, 1, 0, 0] = g * P
    for i, j, k, l in [(0, 1, 0, 1), (0, 1, 1, 0), (1, 0, 0, 1), (1, 0, 1, 0)]:
        want[i, j, k, l] = 0.5 * (1e6 / zp - 2 * g * P)
    assert np.allclose(D[0], want, rtol=0, atol=1e-9 * scale)


@pytest.mark.parametrize("name, mu", [("disks_random_100_20kPa.h5", 0.0),
                                      ("disks_random_100_20kPa.h5", 10.0),
                                      ("disks_random_400_20kPa_mu05.h5", 10.0)])
def test_matches_finite_differences_of_relaxed_dem(name, mu):
    """Contact state fixed: mu = 0 (every contact slides, no rotational stiffness) or
    mu = 10 (every contact sticks). Central differences at strain 1e-6, ftol 1e-10:
    the geometric terms bring the error from ~3e-3..7e-2 down to ~1e-6."""
    b = relaxed_batch(Packing.load(packing_path(name)), mu)
    D_fd = b.relaxed_tangent(strain=1e-6, central=True)
    D, info = stiffness_tangent(b)
    D0, _ = stiffness_tangent(b, geometric=False)
    scale = np.abs(D_fd).max()
    assert info.status[0] == 0
    assert np.abs(D - D_fd).max() < 1e-5 * scale
    assert np.abs(D0 - D_fd).max() > 1e-3 * scale
    _, _, D_aff = stiffness_tangent(b, affine=True)
    assert np.abs(D_aff).max() > 1.1 * scale       # Eq. 18 is stiffer than the relaxed


def _rot(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s], [s, c]])


@pytest.mark.parametrize("geometric", [True, False])
def test_rotated_packing_rotates_the_tangent(random100, geometric):
    b = RVEBatch.from_packing(random100, 1, DEMParams(mu=0.3))
    g = np.zeros((1, 2, 2))
    g[0, 0, 1] = 2e-4                   # shear: anisotropic stress, friction histories
    b.apply(g, np.zeros(1))
    b.commit()
    pk = b.to_packing()
    Q = _rot(0.7)
    rot = Packing(cell=Q @ pk.cell, positions=pk.positions @ Q.T, radius=pk.radius,
                  orientation=pk.orientation + 0.7, z_p=pk.z_p, pairs=pk.pairs, ft=pk.ft)
    D0, _ = stiffness_tangent(b, geometric=geometric)
    D1, _ = stiffness_tangent(RVEBatch.from_packing(rot, 1, DEMParams(mu=0.3)),
                              geometric=geometric)
    want = np.einsum("ia,jb,kc,ld,abcd->ijkl", Q, Q, Q, Q, D0[0])
    assert np.allclose(D1[0], want, rtol=0, atol=1e-9 * np.abs(D0).max())


def test_trial_state_and_batch_method(random100):
    b = RVEBatch.from_packing(random100, 2, DEMParams(mu=0.3))
    g = np.zeros((2, 2, 2))
    g[0, 0, 0] = -2e-4
    b.apply(g, np.zeros(2), active=np.array([True, False]))
    D_trial = b.stiffness_tangent(trial=True)
    D_comm = b.stiffness_tangent()
    assert np.array_equal(D_trial[1], D_comm[1])       # RVE 1 did not run: committed
    assert not np.allclose(D_trial[0], D_comm[0])
    b.commit()
    assert np.array_equal(b.stiffness_tangent()[0], D_trial[0])
    assert np.all(b.stiffness_tangent(active=np.array([False, True]))[0] == 0.0)
    assert np.all(b.stiffness_info.status[1] == 0)


def test_bad_input_one_line():
    p = Packing.load(packing_path("ellipses_random_400_20kPa.h5"))
    with pytest.raises(ValueError, match="only disk RVEs"):
        stiffness_tangent(RVEBatch.from_packing(p, 1, DEMParams(mu=0.5)))
    b = RVEBatch.from_packing(Packing.load(packing_path("disks_random_100_20kPa.h5")), 1)
    with pytest.raises(ValueError, match="slip_tol"):
        stiffness_tangent(b, slip_tol=1.5)
