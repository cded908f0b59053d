"""3D sphere RVEs against closed forms: two spheres and the FCC lattice (Love stress
Eq. 17, stiffness Eq. 18, conductivity Eq. 13 rebuilt), Coulomb sliding, energy
conservation without damping, trial / commit."""
import math

import numpy as np
import pytest

from dem_kernel import (DEMParams, Packing, RVEBatch, RVEBatch3D, fcc_packing, make_batch,
                        packing_path)
from dem_kernel.generate3d import FCC_DIRECTIONS, fcc_overlap
from dem_kernel.integrate3d import SPHERE_ROWS, compute_forces3
from dem_kernel.mandel import tangent_to_mandel

R1, R2, DELTA, L = 4e-3, 3e-3, 1e-4, 0.05
N_DIR = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])


def _pair(ft=None):
    d = R1 + R2 - DELTA
    pos = np.array([[0.02, 0.02, 0.02], [0.02, 0.02, 0.02] + d * N_DIR])
    return Packing(cell=np.eye(3) * L, positions=pos, radius=[R1, R2], pairs=[[0, 1]],
                   ft=None if ft is None else [ft]), d


def test_two_spheres_by_hand():
    p, d = _pair()
    prm = DEMParams(kn=1e6, kt=5e5, mu=0.5, eta=2e3, rho_s=2000.0, c_s=700.0)
    b = RVEBatch3D.from_packing(p, 1, prm)
    r = b.committed_response()
    V = L ** 3
    n = N_DIR
    l = d * n
    fn = 1e6 * DELTA
    assert np.allclose(r.stress[0], np.outer(-fn * n, l) / V, rtol=1e-12, atol=0)
    P = np.eye(3) - np.outer(n, n)
    D = (1e6 * np.einsum("i,j,k,l->ijkl", n, l, n, l)
         + 5e5 * np.einsum("ik,j,l->ijkl", P, l, l)) / V
    assert np.allclose(r.tangent[0], D, rtol=1e-12, atol=1e-12 * np.abs(D).max())
    assert np.allclose(r.conductivity[0], np.outer(l, l) / (2e3 * d) / V, rtol=1e-12)
    solid = 4 / 3 * np.pi * (R1 ** 3 + R2 ** 3)
    assert r.heat_capacity[0] == pytest.approx(2000.0 * 700.0 * solid / V, rel=1e-12)
    out = b.outputs()
    assert out["porosity"][0] == pytest.approx(1 - solid / V, rel=1e-12)
    assert out["coordination"][0] == 1.0
    assert np.allclose(out["fabric"][0], np.outer(n, n))
    assert r.tangent_mandel.shape == (1, 6, 6) and r.stress_mandel.shape == (1, 6)


def test_sliding_contact_has_no_tangential_stiffness():
    t = np.cross(N_DIR, [1.0, 0.0, 0.0])
    t /= np.linalg.norm(t)
    p, d = _pair(ft=0.5 * 1e6 * DELTA * t)                  # |ft| = mu fn: sliding
    r = RVEBatch3D.from_packing(p, 1, DEMParams(kn=1e6, kt=1e6, mu=0.5)).committed_response()
    V = L ** 3
    D = 1e6 * np.einsum("i,j,k,l->ijkl", N_DIR, d * N_DIR, N_DIR, d * N_DIR) / V
    assert np.allclose(r.tangent[0], D, rtol=1e-12, atol=1e-12 * np.abs(D).max())
    # the tangential force (on 0 from 1: -ft) enters the Love stress
    s_t = np.outer(-0.5 * 1e6 * DELTA * t, d * N_DIR) / V
    assert np.allclose(r.stress[0], np.outer(-1e6 * DELTA * N_DIR, d * N_DIR) / V + s_t,
                       rtol=1e-10, atol=1e-12)


def test_two_spheres_relax_apart():
    p, d = _pair()
    b = RVEBatch3D.from_packing(p, 1, DEMParams(ftol=1e-6, uniform_mass=False))
    r = b.apply(np.zeros((1, 3, 3)), np.zeros(1))
    assert r.converged[0]
    assert np.abs(r.stress[0]).max() < 1e-9
    b.commit()
    pk = b.to_packing()
    assert np.linalg.norm(pk.positions[1] - pk.positions[0]) >= R1 + R2


def test_coulomb_limit_and_torques_of_the_kernel():
    """A sliding contact: |ft| grows by kt du_t, stops at mu fn, opposes the slip; the
    torques are -a (n x ft) on both spheres."""
    kn, kt, mu, dt = 1e6, 1e6, 0.3, 1e-3
    h = np.eye(3) * L
    rad = np.array([R1, R2])
    d = R1 + R2 - DELTA
    s = np.array([[0.4, 0.4, 0.4], [0.4 + d / L, 0.4, 0.4]])       # n = e_x
    v = np.zeros((2, 3))
    v[1, 1] = 1e-3                                               # j slides along +y
    om = np.zeros((2, 3))
    ft = np.zeros((1, 3))
    f = np.zeros((2, 3))
    tq = np.zeros((2, 3))
    args = (np.array([0], np.uint16), np.array([1], np.uint16))
    hist = []
    for _ in range(60):
        compute_forces3(s, v, om, rad, *args, ft, 1, h, np.zeros((3, 3)), 1.0,
                        (kn, kt, mu, dt), f, tq,
                        np.empty((SPHERE_ROWS, 8)))
        hist.append(ft[0, 1])
    fn = kn * DELTA
    assert hist[0] == pytest.approx(-kt * 1e-3 * dt, rel=1e-9)
    assert min(hist) == pytest.approx(-mu * fn, rel=1e-12)     # capped at the limit
    assert hist[-1] == pytest.approx(-mu * fn, rel=1e-12)
    assert abs(ft[0, 0]) < 1e-15 and abs(ft[0, 2]) < 1e-15       # stays in the plane
    assert np.allclose(f[1], [fn, -mu * fn, 0.0]) and np.allclose(f[0], -f[1])
    ai, aj = R1 - DELTA / 2, R2 - DELTA / 2
    tn = np.cross([1.0, 0.0, 0.0], ft[0])
    assert np.allclose(tq[0], -ai * tn) and np.allclose(tq[1], -aj * tn)


def _fcc_closed_form(m=3, radius=5e-3, stress=100e3, kn=1e6, kt=4e5, eta=1e3):
    delta = fcc_overlap(radius, stress, kn)
    l = 2 * radius - delta
    N = 4 * m ** 3
    V = N * l ** 3 / math.sqrt(2)
    D = np.zeros((3, 3, 3, 3))
    for n in FCC_DIRECTIONS:                  # each direction: N pairs
        P = np.eye(3) - np.outer(n, n)
        D += N * l * l * (kn * np.einsum("i,j,k,l->ijkl", n, n, n, n)
                          + kt * np.einsum("ik,j,l->ijkl", P, n, n)) / V
    return delta, l, D, 2 * math.sqrt(2) / (eta * l * l) * np.eye(3)


def test_fcc_lattice_stress_tangent_conductivity_closed_form():
    kn, kt, eta = 1e6, 4e5, 1e3
    p = fcc_packing(3, 5e-3, 100e3, kn)
    b = RVEBatch3D.from_packing(p, 1, DEMParams(kn=kn, kt=kt, eta=eta, mu=0.5))
    r = b.committed_response()
    delta, l, D, k = _fcc_closed_form(kn=kn, kt=kt, eta=eta)
    assert np.allclose(r.stress[0], -100e3 * np.eye(3), rtol=0, atol=1e-9 * 100e3)
    assert np.allclose(r.tangent[0], D, rtol=0, atol=1e-12 * np.abs(D).max())
    assert np.allclose(r.conductivity[0], k, rtol=0, atol=1e-12 * k.max())
    assert b.outputs()["coordination"][0] == 12.0
    # cubic symmetry in Mandel form: C11 = kn-term, C12 = C44 (Cauchy relation) for kt = 0
    Dm = tangent_to_mandel(D)
    assert Dm[0, 0] == pytest.approx(Dm[1, 1]) and Dm[3, 3] == pytest.approx(Dm[5, 5])


def test_fcc_small_strain_follows_the_frictionless_tangent():
    """Frictionless FCC (each sphere a centre of symmetry: the affine field is the
    equilibrium): d sigma = D_kn : eps to first order in eps."""
    p = fcc_packing(3, 5e-3, 100e3, 1e6)
    b = RVEBatch3D.from_packing(p, 1, DEMParams(mu=0.0, ftol=1e-8))
    eps = np.array([[-1e-5, 3e-6, 0.0], [3e-6, 2e-6, -4e-6], [0.0, -4e-6, 5e-6]])
    r = b.apply(eps[None], np.zeros(1))
    assert r.converged[0]
    _, _, D, _ = _fcc_closed_form(kt=0.0)
    ds = r.stress[0] + 100e3 * np.eye(3)
    expect = np.einsum("ijkl,kl->ij", D, eps)
    assert np.allclose(ds, expect, rtol=0, atol=5e-3 * np.abs(expect).max())


@pytest.mark.filterwarnings("ignore:dem_kernel:RuntimeWarning")
def test_energy_is_conserved_without_damping():
    """Damping 0 (leapfrog, dt = 0.002 sqrt(m/k)): three overlapping frictionless spheres
    fly apart with their spring energy; a perturbed FCC lattice with sticking friction
    vibrates with kinetic + normal + tangential spring energy constant."""
    pos = np.array([[0.020, 0.020, 0.020], [0.0268, 0.0215, 0.0195],
                    [0.0231, 0.0262, 0.0203]])
    p = Packing(cell=np.eye(3) * L, positions=pos, radius=[R1, R2, 3.5e-3])
    prm = DEMParams(damping=0.0, relaxation="damped", ftol=1e-300, max_steps=5000,
                    dt_safety=0.002, mu=0.0, uniform_mass=False)
    b = RVEBatch3D.from_packing(p, 1, prm)
    e0 = _energy(b, trial=False)
    r = b.apply(np.zeros((1, 3, 3)), np.zeros(1))
    assert b.outputs(trial=True)["coordination"][0] == 0.0        # apart
    assert e0 > 0 and _energy(b, trial=True) == pytest.approx(e0, rel=1e-5)
    fcc = fcc_packing(3, 5e-3, 100e3, 1e6)
    e_lat = 648 * 0.5 * 1e6 * fcc.meta["overlap"] ** 2
    fcc.positions += np.random.default_rng(0).normal(0, 2e-7, fcc.positions.shape)
    prm.mu = 10.0
    prm.kt = 5e5
    b = RVEBatch3D.from_packing(fcc, 1, prm)
    e0 = _energy(b, trial=False) - e_lat
    r = b.apply(np.zeros((1, 3, 3)), np.zeros(1))
    assert r.steps[0] == 5000 and np.abs(b.trial.ft).max() > 0
    assert _energy(b, trial=True) - e_lat == pytest.approx(e0, rel=2e-3)


def _energy(b, trial):
    """Kinetic (half-step velocities; ``trial``: after an apply) + normal + tangential
    spring energy of RVE 0 (the trial state holds the full pair list)."""
    st = b.trial
    h, rad = st.h[0], b.rad
    e = 0.0
    if trial:                # velocities: in the scratch of worker 0, which ran RVE 0
        n = b.n_particles
        v, om = b._w["v"][0, :n], b._w["om"][0, :n]
        e += 0.5 * np.sum(v ** 2 / b.invm[:, None]) + 0.5 * np.sum(om ** 2 / b.invI[:, None])
    m = st.npair[0]
    i, j = st.pi[:m], st.pj[:m]
    ds = st.s[j] - st.s[i]
    ds -= np.round(ds)
    delta = np.maximum(rad[i] + rad[j] - np.linalg.norm(ds @ h.T, axis=1), 0.0)
    return e + 0.5 * b.params.kn * np.sum(delta ** 2) + 0.5 * np.sum(st.ft[:m] ** 2) / b.params.kt


def test_trial_commit_and_active_are_bit_identical():
    p = fcc_packing(3, 5e-3, 100e3, 1e6)
    b = RVEBatch3D.from_packing(p, 3, DEMParams(mu=0.3))
    g = np.zeros((3, 3, 3))
    g[:, 0, 1] = 2e-4
    g[:, 2, 2] = -1e-4
    r1 = b.apply(g, np.zeros(3))
    r2 = b.apply(g, np.zeros(3))
    assert np.array_equal(r1.stress, r2.stress) and np.array_equal(r1.tangent, r2.tangent)
    r3 = b.apply(g, np.zeros(3), active=np.array([False, True, False]))
    assert np.array_equal(r3.stress[1], r1.stress[1])
    assert np.array_equal(r3.stress[0], b.committed_response().stress[0])
    b.apply(g, np.zeros(3))
    b.commit()
    assert np.array_equal(b.committed_response().stress, r1.stress)
    r4 = b.apply(np.zeros((3, 3, 3)), np.zeros(3))
    assert np.allclose(r4.stress, r1.stress, rtol=0, atol=1e-9 * np.abs(r1.stress).max())
    # start="trial": continuing to the same load is already in equilibrium
    b.discard()
    b.apply(g, np.zeros(3))
    r5 = b.apply(g, np.zeros(3), start="trial")
    assert np.all(r5.steps <= 2)


def test_springs_survive_rebuilds_in_the_shared_rows():
    """The rebuild's springs and the grain sums share the force loop's per-worker rows
    (``integrate3d.shared_rows``); a 1000-sphere RVE has more pair slots than those rows
    hold, so the springs use added rows. A skin of 0.02 rebuilds the Verlet list many
    times in a heated shear, a skin of 1.0 seldom: the spring histories carried through
    the rebuilds must give the same stress (a spring lost or overwritten in a rebuild
    would move it by far more than round-off)."""
    p = Packing.load(packing_path("spheres_random_1000_20kPa.h5"))
    g = np.zeros((1, 3, 3))
    g[0, 0, 1] = 4e-4
    g[0, 2, 2] = -2e-4
    out = []
    for skin in (0.02, 1.0):
        b = RVEBatch3D.from_packing(p, 1, DEMParams(mu=0.5, beta=1e-4, skin=skin,
                                                    ftol=1e-300, max_steps=300))
        assert b._w["pw"].shape[1] > SPHERE_ROWS
        out.append(b.apply(g, np.array([20.0])).stress[0])
    assert np.allclose(out[0], out[1], rtol=0, atol=1e-9 * np.abs(out[1]).max())
    assert np.abs(out[0][0, 1]) > 0.05 * np.abs(out[0]).max()     # a real shear


def test_dimension_checks_and_dispatch():
    p = fcc_packing(3)
    assert p.dim == 3 and p.kind == "sphere"
    assert isinstance(make_batch(p, 1), RVEBatch3D)
    with pytest.raises(ValueError, match="RVEBatch3D"):
        RVEBatch.from_packing(p, 1)
    b = RVEBatch3D.from_packing(p, 1)
    with pytest.raises(ValueError, match=r"shape \(1, 3, 3\)"):
        b.apply(np.zeros((1, 2, 2)), np.zeros(1))
    with pytest.raises(ValueError, match="positions must have shape"):
        Packing(cell=np.eye(3), positions=np.zeros((2, 2)), radius=[0.1, 0.1])


def test_packing_round_trip_3d(tmp_path):
    p = fcc_packing(3)
    p.save(tmp_path / "fcc.h5")
    q = Packing.load(tmp_path / "fcc.h5")
    assert q.dim == 3 and np.array_equal(q.positions, p.positions)
    assert q.ft.shape == (0, 3)
    two_d = Packing.load(packing_path("disks_random_100_20kPa.h5"))    # no "dim" attribute
    assert two_d.dim == 2 and two_d.cell.shape == (2, 2)




def test_checkpoint_is_bit_identical(tmp_path):
    fcc = fcc_packing(3, 5e-3, 100e3, 1e6)
    fcc.positions += np.random.default_rng(1).normal(0, 2e-7, fcc.positions.shape)
    b = RVEBatch3D.from_packing(fcc, 2, DEMParams(mu=0.3, beta=1e-4))
    g = np.zeros((2, 3, 3))
    g[:, 0, 1] = 3e-4
    b.apply(g, np.array([0.0, 10.0]))
    b.commit()
    b.save_state(tmp_path / "ck.h5")
    c = RVEBatch3D.load_state(tmp_path / "ck.h5")
    assert np.array_equal(c.committed_response().stress, b.committed_response().stress)
    g[:, 2, 2] = -2e-4
    r1 = b.apply(g, np.array([5.0, 10.0]))
    r2 = c.apply(g, np.array([5.0, 10.0]))
    assert np.array_equal(r1.stress, r2.stress) and np.array_equal(r1.steps, r2.steps)


def test_cell_list_matches_brute_force_in_a_sheared_cell():
    """Verlet pairs of the binned search = all pairs within the cut-off (minimum image)
    in a strongly sheared, stretched cell."""
    from dem_kernel.contacts3d import build_pairs3
    rng = np.random.default_rng(3)
    n = 400
    h = np.array([[0.1, 0.06, -0.03], [0.0, 0.09, 0.04], [0.01, 0.0, 0.11]])
    s = rng.random((n, 3))
    reach = rng.uniform(2.5e-3, 5e-3, n)
    oi = np.zeros(20000, np.uint16)
    oj = np.zeros(20000, np.uint16)
    m = build_pairs3(s, reach, h, 1e-3, oi, oj, np.zeros(4096, np.int32), np.zeros(n, np.int32))
    ds = s[None, :, :] - s[:, None, :]
    ds -= np.round(ds)
    d = np.linalg.norm(ds @ h.T, axis=-1)
    i, j = np.nonzero(np.triu(d < reach[:, None] + reach[None, :] + 1e-3, 1))
    assert m == len(i) and m > 100
    assert np.array_equal(oi[:m], i) and np.array_equal(oj[:m], j)


def _brute_pairs(s, reach, h, skin):
    ds = s[None, :, :] - s[:, None, :]
    ds -= np.round(ds)
    d = np.linalg.norm(ds @ h.T, axis=-1)
    return np.nonzero(np.triu(d < reach[:, None] + reach[None, :] + skin, 1))


def test_cell_list_with_few_bins_and_exact_capacity():
    """The half-shell stencil where an axis has fewer than three bins (one bin along it:
    every sphere meets all of its column once), and the overflow status only when a
    pair has no slot (a list that fills its capacity exactly is not an overflow)."""
    from dem_kernel.contacts import STATUS_PAIR_OVERFLOW
    from dem_kernel.contacts3d import _grid, build_pairs3
    rng = np.random.default_rng(5)
    n = 150
    h = np.diag([0.05, 0.02, 0.05])                 # 0.02 / cut ~ 2.4: one bin along y
    s = rng.random((n, 3))
    reach = rng.uniform(2.5e-3, 4e-3, n)
    skin = 5e-4
    nb = _grid(reach, h, skin, 4096)[1]
    assert nb[1] == 1 and nb[0] >= 3 and nb[2] >= 3
    i, j = _brute_pairs(s, reach, h, skin)
    for cap in (len(i), len(i) + 7):
        oi = np.zeros(cap, np.int32)
        oj = np.zeros(cap, np.int32)
        m = build_pairs3(s, reach, h, skin, oi, oj, np.zeros(4096, np.int32),
                         np.zeros(n, np.int32))
        assert m == len(i) > 50
        assert np.array_equal(oi[:m], i) and np.array_equal(oj[:m], j)
    small = np.zeros(len(i) - 1, np.int32)
    assert build_pairs3(s, reach, h, skin, small, small.copy(), np.zeros(4096, np.int32),
                        np.zeros(n, np.int32)) == STATUS_PAIR_OVERFLOW


def test_copy_trial_shares_a_computation():
    fcc = fcc_packing(3, 5e-3, 100e3, 1e6)
    fcc.positions += np.random.default_rng(2).normal(0, 2e-7, fcc.positions.shape)
    b = RVEBatch3D.from_packing(fcc, 3, DEMParams(mu=0.3))
    g = np.zeros((3, 3, 3))
    g[:, 0, 1] = 2e-4
    r = b.apply(g, np.zeros(3), active=np.array([True, False, True]))
    b.copy_trial([0], [1])
    b.commit()
    c = b.committed_response()
    assert np.array_equal(c.stress[1], r.stress[0]) and np.array_equal(c.stress[1], c.stress[2])
    g[:, 1, 2] = -1e-4
    r2 = b.apply(g, np.zeros(3))
    assert np.array_equal(r2.stress[0], r2.stress[1]) and np.array_equal(r2.stress[1], r2.stress[2])
    with pytest.raises(ValueError, match="more than once"):
        b.copy_trial([0, 0], [1, 1])


def test_file_backed_batch_is_bit_identical(tmp_path):
    fcc = fcc_packing(3, 5e-3, 100e3, 1e6)
    fcc.positions += np.random.default_rng(4).normal(0, 2e-7, fcc.positions.shape)
    g = np.zeros((2, 3, 3))
    g[:, 0, 2] = 2e-4
    out = []
    for storage in (None, tmp_path):
        b = RVEBatch3D.from_packing(fcc, 2, DEMParams(mu=0.3), storage=storage)
        b.apply(g, np.zeros(2))
        b.commit()
        released = b.page_out()
        assert (released > 0) == (storage is not None)
        out.append(b.apply(2 * g, np.zeros(2)).stress)
    assert np.array_equal(out[0], out[1])


def test_snapshot_restore_is_bit_identical():
    fcc = fcc_packing(3, 5e-3, 100e3, 1e6)
    fcc.positions += np.random.default_rng(5).normal(0, 2e-7, fcc.positions.shape)
    b = RVEBatch3D.from_packing(fcc, 2, DEMParams(mu=0.3))
    g = np.zeros((2, 3, 3))
    g[:, 1, 2] = 3e-4
    snap = b.snapshot()
    r1 = b.apply(g, np.zeros(2))
    b.commit()
    b.apply(g, np.zeros(2))
    b.commit()
    b.restore(snap)
    assert np.array_equal(b.committed_response().stress, RVEBatch3D.from_packing(
        fcc, 2, DEMParams(mu=0.3)).committed_response().stress)
    assert np.array_equal(b.apply(g, np.zeros(2)).stress, r1.stress)
