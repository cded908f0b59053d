"""Per-RVE work and result records (dem_kernel.records): an RVE updated in a guest
batch built from its record, its result written back, gives its owner's batch bit for
bit the trial, the commit and the warm-started next trial it would have computed."""
import numpy as np
import pytest

from dem_kernel import DEMParams, Packing, RVEBatch, RVEBatch3D, packing_path
from dem_kernel import records


def loads(n, scale=1.0, dim=2):
    g = np.zeros((n, dim, dim))
    g[:, 0, 1] = scale * 1e-4 * (1 + np.arange(n))
    g[:, 0, 0] = -scale * 5e-5
    if dim == 3:                            # a spin about x as well: the rigid rotation
        g[:, 1, 2] = scale * 2e-4           # turns the contact histories
        g[:, 2, 1] = -scale * 2e-4
    return g, 2.0 * np.arange(n)


def remote_apply(batch, away, g, T, start="committed"):
    """``batch.apply`` with the RVEs ``away`` computed through their records in a
    guest batch (as fe2dem.balance does between processes)."""
    cont = batch._dirty & (start == "trial")
    hdr, buf, _ = records.pack_work(batch, away, g, T, cont)
    guest, g_in, T_in = records.guest_batch(batch, hdr, buf)
    guest.apply(g_in, T_in, start="trial" if guest._dirty.any() else "committed")
    rhdr, rbuf, _ = records.pack_results(guest)
    here = np.ones(batch.n_rve, bool)
    here[away] = False
    batch.apply(g, T, active=here, start=start)
    records.take_results(batch, away, g, rhdr, rbuf)


def same_state(a, b):
    for st_a, st_b in ((a.committed, b.committed), (a.trial, b.trial)):
        for r in range(a.n_rve):
            pa = slice(a.poff[r], a.poff[r + 1])
            for x, y in zip(st_a.particle_arrays(), st_b.particle_arrays()):
                assert np.array_equal(x[pa], y[pa])
            m = st_a.npair[r]
            assert m == st_b.npair[r]
            for name in ("pi", "pj", "ft"):
                assert np.array_equal(getattr(st_a, name)[a.coff[r]:a.coff[r] + m],
                                      getattr(st_b, name)[b.coff[r]:b.coff[r] + m])
        assert np.array_equal(st_a.h, st_b.h) and np.array_equal(st_a.T, st_b.T)
    for k in a._resp_t:
        assert np.array_equal(a._resp_t[k], b._resp_t[k]), k
    for k in a._out_t:
        assert np.array_equal(a._out_t[k], b._out_t[k]), k
    assert np.array_equal(a._steps, b._steps) and np.array_equal(a._status, b._status)


@pytest.mark.parametrize("kind", ["disk", "ellipse", "sphere"])
def test_remote_update_is_the_owners_bit_for_bit(random100, kind):
    packing = {"disk": random100,
               "ellipse": Packing.load(packing_path("ellipses_random_400_20kPa.h5")),
               "sphere": Packing.load(packing_path("spheres_random_500_20kPa_mu05.h5"))}[kind]
    params = DEMParams(beta=1e-5, max_steps=300, mu=0.5)
    cls = RVEBatch3D if kind == "sphere" else RVEBatch
    own, ref = (cls.from_packing(packing, 4, params) for _ in range(2))
    dim = own.dim
    g, T = loads(4, dim=dim)
    away = np.array([1, 3])
    ref.apply(g, T)
    remote_apply(own, away, g, T)
    same_state(ref, own)
    assert np.all(own._steps > 0)
    ref.commit()
    own.commit()
    same_state(ref, own)
    # the next update from the trial (warm start): the trial states travel too
    g2, T2 = loads(4, 1.5, dim)
    ref.apply(g2, T2)
    remote_apply(own, away, g2, T2)
    ref.apply(1.2 * g2, T2, start="trial")
    remote_apply(own, np.array([0, 3]), 1.2 * g2, T2, start="trial")
    same_state(ref, own)
    assert any(np.any(own.trial.ft[own.coff[r]:own.coff[r] + own.trial.npair[r]] != 0)
               for r in range(4))          # the histories travelled, not only zeros


def test_results_grow_the_owners_pair_lists(random100):
    """A result with more pairs than the owner's slots: the owner's lists grow, the
    other RVEs' pairs are kept."""
    own = RVEBatch.from_packing(random100, 2, DEMParams())
    g, T = loads(2)
    own.apply(g, T)
    keep = own.trial.pi[own.coff[1]:own.coff[1] + own.trial.npair[1]].copy()
    hdr, buf, _ = records.pack_results(own)
    cap = int(np.diff(own.coff)[0])
    m = int(own.trial.npair[0])
    extra = cap + 7 - m                     # repeat the first pair rows past the capacity
    width = (buf.size - 3 * hdr[:, 0].sum() - 3 * hdr[:, 1].sum()) // 2
    lay = records.Layout([[3 * random100.n, 3 * m, width]])
    rec = buf[:lay.size]
    pairs = rec[lay.index(1)].reshape(-1, 3)
    rec = np.concatenate([rec[lay.index(0)], pairs.ravel(), pairs[:extra].ravel(),
                          rec[lay.index(2)]])
    h = hdr[:1].copy()
    h[0, 1] = m + extra
    records.take_results(own, [0], g, h, rec)
    assert np.diff(own.coff)[0] >= m + extra > cap
    assert own.trial.npair[0] == m + extra
    assert np.array_equal(own.trial.pi[own.coff[1]:own.coff[1] + own.trial.npair[1]], keep)


def test_span_and_layout():
    assert records.span([5, 0, 10], [2, 0, 3]).tolist() == [5, 6, 10, 11, 12]
    lay = records.Layout([[1, 2], [0, 3]])
    assert lay.size == 6 and lay.index(1).tolist() == [1, 2, 3, 4, 5]
    assert lay.index(0).tolist() == [0]
