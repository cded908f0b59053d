"""The disk and sphere force loops (``disk_forces``, ``compute_forces3``: gather, SIMD
contact law, scatter) against the contact law written out in NumPy, pair by pair, on
the shipped random packings heated so that some Verlet pairs touch and some do not,
with random velocities, spins and tangential springs (some beyond the Coulomb limit).

What the kernels must give: the force on j from i and its reaction, the torques of both
grains (r x F with the arms to the middle of the overlap), the new springs (cleared on
pairs that do not touch), and the statistics the relaxation stops on (sum of |f|,
touching count, largest overlap / distance)."""
import numpy as np
import pytest

from dem_kernel import Packing, packing_path
from dem_kernel.integrate import DISK_ROWS, disk_forces, row_length
from dem_kernel.integrate3d import SPHERE_ROWS, TILE3, compute_forces3

KN, KT, MU, DT = 1e6, 8e5, 0.5, 1e-5


def _verlet_pairs(pk, a, skin):
    """Every pair (i < j) within ``a (R_i + R_j) + skin`` (minimum image), by brute force."""
    h = pk.cell
    s = (np.linalg.inv(h) @ pk.positions.T).T % 1.0
    ds = s[None, :, :] - s[:, None, :]
    ds -= np.floor(ds + 0.5)
    d = np.linalg.norm(ds @ h.T, axis=2)
    cut = a * (pk.radius[:, None] + pk.radius[None, :]) + skin
    i, j = np.nonzero(np.triu(d < cut, k=1))
    return s, i, j


def _state(name, dtype):
    pk = Packing.load(packing_path(name))
    a = 1.003                              # heated: more overlaps than in the packing
    s, i, j = _verlet_pairs(pk, a, 0.15 * pk.radius.mean())
    rng = np.random.default_rng(3)
    d = pk.dim
    n = len(pk.radius)
    v = rng.normal(size=(n, d)) * 2e-4
    om = rng.normal(size=(n,) if d == 2 else (n, d)) * 0.2
    ds = s[j] - s[i]
    ds -= np.floor(ds + 0.5)
    delta = a * (pk.radius[i] + pk.radius[j]) - np.linalg.norm(ds @ pk.cell.T, axis=1)
    fmax = MU * KN * np.median(delta[delta > 0])   # springs about the Coulomb limit
    ft = rng.normal(size=(len(i),) if d == 2 else (len(i), d)) * fmax
    dU = rng.normal(size=(d, d)) * 1e-6
    return pk, s, i.astype(dtype), j.astype(dtype), a, v, om, ft, dU


def _reference(pk, s, i, j, a, v, om, ft, dU):
    """The contact law of every pair in NumPy (the kernels' docstrings, Eqs. 14-16)."""
    h = pk.cell
    d = pk.dim
    ds = s[j] - s[i]
    ds -= np.floor(ds + 0.5)
    l = ds @ h.T
    dist = np.linalg.norm(l, axis=1)
    n = l / dist[:, None]
    ri, rj = a * pk.radius[i], a * pk.radius[j]
    delta = ri + rj - dist
    touch = delta > 0
    ai, aj = ri - delta / 2, rj - delta / 2
    arm_i, arm_j = ai[:, None] * n, -aj[:, None] * n
    fn = KN * delta
    if d == 2:
        t = np.stack([-n[:, 1], n[:, 0]], axis=1)
        wi = np.stack([-om[i] * arm_i[:, 1], om[i] * arm_i[:, 0]], axis=1)
        wj = np.stack([-om[j] * arm_j[:, 1], om[j] * arm_j[:, 0]], axis=1)
        du = l @ dU.T + (v[j] + wj - v[i] - wi) * DT
        fs = np.clip(ft - KT * np.sum(du * t, axis=1), -MU * fn, MU * fn)
        fs = np.where(touch, fs, 0.0)
        F = fn[:, None] * n + fs[:, None] * t
        cross = lambda r, f: r[:, 0] * f[:, 1] - r[:, 1] * f[:, 0]      # noqa: E731
        fmag = np.hypot(fn, fs)
    else:
        w = ai[:, None] * om[i] + aj[:, None] * om[j]
        du = l @ dU.T + (v[j] - v[i] - np.cross(w, n)) * DT
        # last spring projected onto the contact plane, turned by the mean spin about n
        p = ft - np.sum(ft * n, axis=1)[:, None] * n
        twist = 0.5 * DT * np.sum((om[i] + om[j]) * n, axis=1)
        p = p - twist[:, None] * np.cross(p, n)
        un = np.sum(du * n, axis=1)
        p = p - KT * (du - un[:, None] * n)
        norm = np.linalg.norm(p, axis=1)
        scale = np.where(norm > MU * fn, MU * fn / np.maximum(norm, 1e-300), 1.0)
        fs = np.where(touch[:, None], p * scale[:, None], 0.0)
        F = fn[:, None] * n + fs
        cross = np.cross                                                # noqa: E731
        fmag = np.sqrt(fn ** 2 + np.sum(fs * fs, axis=1))
    F = np.where(touch[:, None], F, 0.0)
    f = np.zeros_like(v)
    tq = np.zeros_like(om)
    np.add.at(f, j, F)
    np.add.at(f, i, -F)
    np.add.at(tq, j, cross(arm_j, F))
    np.add.at(tq, i, -cross(arm_i, F))
    stats = (fmag[touch].sum(), int(touch.sum()), np.sqrt(np.max((delta / dist)[touch] ** 2)))
    fs_norm = np.abs(fs) if d == 2 else np.linalg.norm(fs, axis=1)
    sliding = touch & np.isclose(fs_norm, MU * fn, rtol=1e-12)
    return f, tq, fs, stats, touch, sliding


@pytest.mark.parametrize("name, dtype", [("disks_random_400_20kPa_mu05.h5", np.int32),
                                         ("spheres_random_500_20kPa_mu05.h5", np.uint16)])
def test_force_loop_equals_the_contact_law_pair_by_pair(name, dtype):
    pk, s, i, j, a, v, om, ft, dU = _state(name, dtype)
    f_ref, tq_ref, ft_ref, stats_ref, touch, sliding = _reference(pk, s, i, j, a, v, om,
                                                                   ft, dU)
    assert 0.3 < touch.mean() < 0.95                  # both kinds of pairs are there,
    assert 0.1 < sliding.sum() / touch.sum() < 0.9    # sticking and sliding contacts
    f, tq, ft_new = np.zeros_like(v), np.zeros_like(om), ft.copy()
    npair = len(i)
    if pk.dim == 2:
        W = np.full((DISK_ROWS, row_length(npair)), np.nan)       # scratch: never read
        stats = disk_forces(s, v, om, pk.radius, i, j, ft_new, npair, pk.cell, dU, a,
                            (KN, KT, MU, DT), f, tq, W)
    else:
        # the rows of the batches: the pairs run through them in tiles of TILE3
        assert npair > 2 * TILE3
        W = np.full((SPHERE_ROWS, row_length(TILE3)), np.nan)
        stats = compute_forces3(s, v, om, pk.radius, i, j, ft_new, npair, pk.cell, dU, a,
                                (KN, KT, MU, DT), f, tq, W)
    scale_f = np.abs(f_ref).max()
    assert np.allclose(f, f_ref, rtol=0, atol=1e-11 * scale_f)
    assert np.allclose(tq, tq_ref, rtol=0, atol=1e-11 * np.abs(tq_ref).max())
    assert np.allclose(ft_new, ft_ref, rtol=0, atol=1e-11 * np.abs(ft_ref).max())
    assert np.all(ft_new[~touch] == 0.0)                # springs of open pairs cleared
    assert stats[1] == stats_ref[1]
    assert stats[0] == pytest.approx(stats_ref[0], rel=1e-12)
    assert stats[2] == pytest.approx(stats_ref[2], rel=1e-9)
    # Newton's third law: the contact forces sum to zero over the RVE
    assert np.abs(f.sum(axis=0)).max() < 1e-12 * scale_f * npair
