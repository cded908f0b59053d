"""The assignment of RVE updates to ranks by cost (fe2dem.balance.assign): the heaviest
rank carries at most the mean plus one RVE, a few per cent over the mean with many RVEs
per rank, nothing moves when the owners are already balanced, most RVEs stay home; and
DEMMaterial's balance option on one rank."""

import numpy as np
import pytest

from fe2dem.balance import assign, first_round, imbalance


def loads(cost, ranks, n):
    return np.bincount(ranks, weights=cost, minlength=n)


@pytest.mark.parametrize("n_ranks", [2, 8, 32])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_heaviest_rank_at_most_mean_plus_one_rve(n_ranks, seed):
    rng = np.random.default_rng(seed)
    m = rng.integers(n_ranks, 20 * n_ranks)
    cost = rng.uniform(50, 190, m) * (1 + 9 * (rng.random(m) < 0.05))   # a few heavy ones
    owner = np.sort(rng.integers(0, n_ranks, m))
    w = assign(cost, owner, n_ranks)
    L = loads(cost, w, n_ranks)
    assert L.sum() == pytest.approx(cost.sum())
    assert L.max() <= cost.sum() / n_ranks + cost.max() + 1e-9
    assert np.array_equal(w, assign(cost, owner, n_ranks))           # deterministic


@pytest.mark.parametrize("n_ranks", [2, 8, 32])
def test_many_rves_per_rank_balance_within_five_percent(n_ranks):
    """30 RVEs per rank, costs 50-190 steps, the work piled on the first ranks (a mesh
    partition blind to it): max/mean <= 1.05 after, against 1.25-2.7 before."""
    rng = np.random.default_rng(n_ranks)
    m = 30 * n_ranks
    x = np.sort(rng.random(m))                   # position along the mesh
    cost = 50 + 140 * (1 - x) ** 3               # work concentrated at one end
    owner = np.minimum((x * n_ranks).astype(int), n_ranks - 1)
    before = imbalance(loads(cost, owner, n_ranks))
    w = assign(cost, owner, n_ranks)
    after = imbalance(loads(cost, w, n_ranks))
    assert before > 1.2 and after <= 1.05, (before, after)
    assert np.mean(w == owner) > 0.5                            # most stay with their owner


@pytest.mark.parametrize("n_ranks", [8, 32])
def test_two_rounds_make_up_for_the_first_rounds_misprediction(n_ranks):
    """The steps an RVE really takes are not those expected (here 30 % log-normal
    scatter, as the hollow disk's warm-started relaxations): balanced on the
    expectation in one round, the realised loads are off by what the scatter leaves; in
    two rounds (the most expensive 60 % first, then the rest on top of what each rank
    really did) the second round makes up for the first's misprediction, and the
    imbalance falls by more than half."""
    one, two = [], []
    for seed in range(10):
        rng = np.random.default_rng(seed)
        m = 64 * n_ranks
        x = np.sort(rng.random(m))
        cost = 50 + 140 * (1 - x) ** 3
        owner = np.minimum((x * n_ranks).astype(int), n_ranks - 1)
        real = cost * np.exp(0.3 * rng.standard_normal(m))
        one.append(imbalance(loads(real, assign(cost, owner, n_ranks), n_ranks)))
        first = first_round(cost, 0.6)
        assert cost[first].sum() <= 0.6 * cost.sum() < cost[first].sum() + cost.max()
        assert cost[first].min() >= cost[~first].max()               # the largest first
        base = loads(real[first], assign(cost[first], owner[first], n_ranks), n_ranks)
        w = assign(cost[~first], owner[~first], n_ranks, base=base)
        two.append(imbalance(base + loads(real[~first], w, n_ranks)))
        expected = base + loads(cost[~first], w, n_ranks)            # what round 2 sees
        assert expected.max() <= expected.mean() + cost[~first].max() + 1e-9
    assert np.mean(two) - 1 < 0.6 * (np.mean(one) - 1), (np.mean(one), np.mean(two))


def test_balanced_owners_move_nothing():
    cost = np.tile([100.0, 50.0, 150.0], 8)
    owner = np.repeat(np.arange(4), 6)
    assert np.array_equal(assign(cost, owner, 4), owner)
    # one heavy RVE on rank 0: only a few light ones leave it
    cost[0] = 300.0
    w = assign(cost, owner, 4, tol=0.02)
    assert loads(cost, w, 4).max() == 700 < loads(cost, owner, 4).max() == 800
    assert np.sum(w != owner) == 2 and np.all(owner[w != owner] == 0)


def test_one_rve_per_rank_and_bad_input():
    assert assign([5.0, 1.0], [0, 0], 2).tolist() in ([0, 1], [1, 0])
    assert assign(np.zeros(0), np.zeros(0, int), 3).size == 0
    with pytest.raises(ValueError, match="cost"):
        assign([1.0, -1.0], [0, 1], 2)
    with pytest.raises(ValueError, match="owners"):
        assign([1.0, 1.0], [0, 2], 2)
    assert imbalance([0, 0]) == 1.0 and imbalance([1, 3]) == 1.5


def test_balance_option_on_one_rank_is_the_plain_batch():
    dem_kernel = pytest.importorskip("dem_kernel")
    from fe2dem.dem_material import DEMMaterial
    packing = dem_kernel.Packing.load(dem_kernel.packing_path("disks_random_100_20kPa.h5"))
    mk = lambda b: DEMMaterial(dem_kernel.RVEBatch.from_packing(packing, 2), balance=b)  # noqa: E731
    cost, mesh = mk("cost"), mk("mesh")
    assert cost._balancer is None and mesh._balancer is None         # one rank: a no-op
    g = np.zeros((2, 2, 2))
    g[:, 0, 1] = 1e-4
    a, b = cost.update(g, np.zeros(2)), mesh.update(g, np.zeros(2))
    assert np.array_equal(a.stress, b.stress)
    with pytest.raises(ValueError, match="balance"):
        mk("graph")


def test_first_update_runs_a_sample_and_predicts_the_rest():
    """``CostBalancer`` on one rank (COMM_SELF): the first update, whose RVEs have never
    relaxed, runs a sample first in a guest batch, and every trial is the plain batch's
    bit for bit; the cost model fitted to the sample predicts the relaxation steps of
    the RVEs outside it; a second update, all RVEs known, runs no sample."""
    dem_kernel = pytest.importorskip("dem_kernel")
    from mpi4py import MPI
    from fe2dem.balance import CostBalancer, _features
    packing = dem_kernel.Packing.load(dem_kernel.packing_path("disks_random_100_20kPa.h5"))
    params = dem_kernel.DEMParams(mu=0.5, beta=1e-4)
    n = 64
    plain, balanced = (dem_kernel.RVEBatch.from_packing(packing, n, params) for _ in range(2))
    rng = np.random.default_rng(3)
    g = np.zeros((n, 2, 2))
    g[:, 0, 1] = rng.uniform(0, 2e-4, n)                  # shear of varying size
    g[:, 0, 0] = g[:, 1, 1] = -rng.uniform(0, 1e-4, n)    # and compression
    T = rng.uniform(0, 10, n)                             # and heating
    bal = CostBalancer(MPI.COMM_SELF, n, sample_every=4)
    ref = plain.apply(g, T)
    got = bal.apply(balanced, g, T, np.ones(n, bool))
    assert bal.sampled == n // 4
    for k in ("stress", "tangent", "steps", "status"):
        assert np.array_equal(getattr(ref, k), getattr(got, k)), k
    relax = np.maximum(ref.steps - plain._nramp, 0).astype(float)
    X = _features(plain, np.arange(n))
    fit = np.linalg.lstsq(X[::4], relax[::4], rcond=None)[0]      # the sample's fit
    rest = np.arange(n) % 4 != 0
    r = np.corrcoef(X[rest] @ fit, relax[rest])[0, 1]
    assert r > 0.6, r
    balanced.commit()
    plain.commit()
    bal.apply(balanced, 0.5 * g, T, np.ones(n, bool))
    assert bal.sampled == n // 4 and bal.known.all()


def test_row_hash_names_equal_rows_alike_and_tells_others_apart():
    """fe2dem.sharing.row_hash: the group names of identical Gauss points across ranks:
    equal rows give equal names (in any order of the rows), rows that differ in one
    entry or by a swap of two entries give different ones."""
    from fe2dem.sharing import row_hash
    rng = np.random.default_rng(0)
    rows = rng.integers(-2**62, 2**62, (500, 7))
    h = row_hash(rows)
    assert h.dtype == np.int64 and np.unique(h).size == 500
    assert np.array_equal(row_hash(rows[::-1]), h[::-1])
    near = rows.copy()
    near[:, 3] += 1
    swapped = rows[:, [1, 0, 2, 3, 4, 5, 6]]
    assert not np.any(row_hash(near) == h) and not np.any(row_hash(swapped) == h)
