"""Batch behaviour: trial/commit, active mask, batch of one vs many, input validation,
critical time step, failed applies, memory."""
import numpy as np
import pytest

from dem_kernel import DEMParams, Packing, RVEBatch


def shear(n, gxy=1e-4, exx=-5e-5):
    g = np.zeros((n, 2, 2))
    g[:, 0, 1] = gxy
    g[:, 0, 0] = exx
    return g


def test_apply_twice_same_result_then_commit(random100):
    b = RVEBatch.from_packing(random100, 2, DEMParams())
    g = shear(2)
    T = np.array([0.0, 3.0])
    r1 = b.apply(g, T)
    r2 = b.apply(g, T)
    assert np.array_equal(r1.stress, r2.stress)
    assert np.array_equal(r1.tangent, r2.tangent)
    assert np.array_equal(r1.steps, r2.steps)
    # an apply with another increment in between does not leak into the next one
    b.apply(3 * g, T)
    r3 = b.apply(g, T)
    assert np.array_equal(r1.stress, r3.stress)
    b.commit()
    c = b.committed_response()
    assert np.array_equal(c.stress, r1.stress)
    # zero increment from the new committed state: same stress (already equilibrated)
    r4 = b.apply(np.zeros((2, 2, 2)), T)
    assert np.allclose(r4.stress, r1.stress, atol=1e-3 * np.abs(r1.stress).max())
    # two commits of g vs one of 2g: close (path dependence through friction only)
    b.commit()
    r5 = b.apply(g, T)
    b2 = RVEBatch.from_packing(random100, 2, DEMParams())
    r6 = b2.apply(2 * g, T)
    assert np.allclose(r5.stress, r6.stress, rtol=0, atol=0.02 * np.abs(r6.stress).max())


def test_batch_of_one_equals_batch_of_many(random100):
    g = shear(1)
    T = np.array([2.0])
    r1 = RVEBatch.from_packing(random100, 1, DEMParams()).apply(g, T)
    b = RVEBatch.from_packing(random100, 5, DEMParams())
    G = np.zeros((5, 2, 2))
    G[3] = g[0]
    TT = np.zeros(5)
    TT[3] = 2.0
    r = b.apply(G, TT)
    assert np.array_equal(r.stress[3], r1.stress[0])
    assert np.array_equal(r.tangent[3], r1.tangent[0])
    assert r.steps[3] == r1.steps[0]
    c = b.committed_response()
    assert np.allclose(r.stress[[0, 1, 2, 4]], c.stress[[0, 1, 2, 4]], atol=1e-3 * 2e4)


def test_active_mask_and_partial_commit(random100):
    b = RVEBatch.from_packing(random100, 3, DEMParams())
    c0 = b.committed_response()
    act = np.array([True, False, True])
    r = b.apply(shear(3), np.zeros(3), active=act)
    assert r.steps[1] == 0 and r.steps[0] > 0
    assert np.array_equal(r.stress[1], c0.stress[1])
    b.commit()
    c1 = b.committed_response()
    assert np.array_equal(c1.stress[1], c0.stress[1])
    assert np.array_equal(c1.stress[0], r.stress[0])
    assert not np.allclose(c1.stress[0], c0.stress[0])


def test_validation_errors(random100):
    b = RVEBatch.from_packing(random100, 2, DEMParams())
    with pytest.raises(ValueError, match="shape"):
        b.apply(np.zeros((3, 2, 2)), np.zeros(2))
    with pytest.raises(ValueError, match="shape"):
        b.apply(np.zeros((2, 2, 2)), np.zeros(3))
    g = np.zeros((2, 2, 2))
    g[0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        b.apply(g, np.zeros(2))
    with pytest.raises(ValueError, match="NaN"):
        b.apply(np.zeros((2, 2, 2)), np.array([0.0, np.inf]))
    with pytest.raises(ValueError, match="determinant"):
        b.apply(np.tile(np.diag([-2.0, 0.0]), (2, 1, 1)), np.zeros(2))
    with pytest.raises(ValueError, match="positive"):
        Packing(cell=np.eye(2), positions=[[0.1, 0.1]], radius=[-1e-3])
    with pytest.raises(ValueError):
        DEMParams(damping=1.2).validate()
    with pytest.raises(ValueError):
        RVEBatch.from_packing(random100, 0, DEMParams())


def test_time_step_above_critical_is_an_error(random100):
    b = RVEBatch.from_packing(random100, 1, DEMParams())
    dtc = b.dt_crit[0]
    RVEBatch.from_packing(random100, 1, DEMParams(dt=0.5 * dtc))
    with pytest.raises(ValueError, match="critical"):
        RVEBatch.from_packing(random100, 1, DEMParams(dt=1.5 * dtc))
    with pytest.raises(ValueError, match="critical"):
        RVEBatch.from_packing(random100, 1, DEMParams(dt_safety=2.0))


def test_failed_apply_keeps_committed_state(random100):
    prm = DEMParams(max_steps=5)
    b = RVEBatch.from_packing(random100, 1, prm)
    c0 = b.committed_response()
    s0 = b.committed.s.copy()
    with pytest.warns(RuntimeWarning, match="max_steps"):
        r = b.apply(shear(1, 1e-3, -2e-3), np.zeros(1))
    assert not r.converged[0] and r.status[0] == 1
    # invalid input after a trial: nothing committed by it
    with pytest.raises(ValueError):
        b.apply(np.full((1, 2, 2), np.nan), np.zeros(1))
    b.commit()
    assert np.array_equal(b.committed.s, s0)
    assert np.array_equal(b.committed_response().stress, c0.stress)


def test_unstable_dynamics_is_detected(random100):
    """A huge compression in one step (ramp disabled) is flagged, not silently wrong."""
    prm = DEMParams(max_steps=50)
    b = RVEBatch.from_packing(random100, 1, prm)
    b.params.strain_per_step = 1.0     # no ramp: past DEMParams' bound on purpose
    with pytest.warns(RuntimeWarning, match="unstable"):
        r = b.apply(-0.6 * np.eye(2)[None], np.zeros(1))
    assert not r.converged[0]
    assert r.status[0] == -3


def test_memory_per_particle(random400):
    b = RVEBatch.from_packing(random400, 50, DEMParams())
    per = b.memory_bytes() / b.n_particles
    print(f"\nbytes per particle: {per:.1f}")
    assert per < 250


def test_outputs(random100):
    b = RVEBatch.from_packing(random100, 2, DEMParams())
    out = b.outputs()
    assert out["void_ratio"].shape == (2,) and np.all(out["void_ratio"] > 0.1)
    assert np.all((out["coordination"] > 3) & (out["coordination"] < 6))
    assert np.allclose(np.trace(out["fabric"], axis1=1, axis2=2), 1.0)
    assert np.allclose(np.trace(out["orientation_fabric"], axis1=1, axis2=2), 1.0)
    assert out["void_ratio"][0] == pytest.approx(random100.void_ratio())


def test_same_results_with_one_and_two_threads(random100):
    import numba
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs 2 threads")
    g = np.zeros((3, 2, 2))
    g[:, 0, 1] = [1e-4, -2e-4, 5e-5]
    T = np.array([0.0, 5.0, -3.0])
    old = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        r1 = RVEBatch.from_packing(random100, 3, DEMParams()).apply(g, T)
        numba.set_num_threads(2)
        r2 = RVEBatch.from_packing(random100, 3, DEMParams()).apply(g, T)
    finally:
        numba.set_num_threads(old)
    assert np.array_equal(r1.stress, r2.stress)
    assert np.array_equal(r1.steps, r2.steps)


def test_heterogeneous_batch_matches_single_batches(random100, square400):
    g = np.zeros((2, 2, 2))
    g[:, 0, 0] = -1e-4
    T = np.array([1.0, 2.0])
    b = RVEBatch([random100, square400], DEMParams())
    r = b.apply(g, T)
    ra = RVEBatch.from_packing(random100, 1, DEMParams()).apply(g[:1], T[:1])
    rb = RVEBatch.from_packing(square400, 1, DEMParams()).apply(g[1:], T[1:])
    assert np.array_equal(r.stress[0], ra.stress[0])
    assert np.array_equal(r.stress[1], rb.stress[0])
    assert r.heat_capacity[1] == rb.heat_capacity[0]


def test_checkpoint_roundtrip(tmp_path, random100):
    prm = DEMParams(mu=0.3)
    b = RVEBatch.from_packing(random100, 2, prm)
    g = shear(2)
    b.apply(g, np.array([0.0, 4.0]))
    b.commit()
    b.save_state(tmp_path / "ck.h5")
    b2 = RVEBatch.load_state(tmp_path / "ck.h5")
    assert np.array_equal(b2.committed_response().stress, b.committed_response().stress)
    T = np.array([1.0, 4.0])
    r1 = b.apply(g, T)
    r2 = b2.apply(g, T)
    assert np.array_equal(r1.stress, r2.stress)
    assert np.array_equal(r1.steps, r2.steps)


def test_history_labels_follow_packings_and_commits(random100, square400):
    """RVEs built from one Packing share a label and are bitwise identical; a commit
    gives the RVEs it updated labels of their own, the others keep theirs."""
    b = RVEBatch([random100, square400, random100, random100], DEMParams())
    lab = b.history_label.copy()
    assert lab[0] == lab[2] == lab[3] != lab[1]
    sl = [slice(b.poff[r], b.poff[r + 1]) for r in range(4)]
    assert np.array_equal(b.committed.s[sl[0]], b.committed.s[sl[2]])
    active = np.array([False, False, True, False])
    b.apply(shear(4), np.zeros(4), active=active)
    b.commit()
    new = b.history_label
    assert new[0] == new[3] == lab[0] and new[1] == lab[1]
    assert new[2] not in (new[0], new[1])
    assert not np.array_equal(b.committed.s[sl[0]], b.committed.s[sl[2]])


def test_grown_pair_lists_keep_every_contact_and_give_the_same_answer(random100):
    """Growing the pair-slot capacity (the pair-overflow path) moves every RVE's used
    slots intact: same pair lists and histories, and the next apply agrees bit for bit."""
    prm = DEMParams()
    a = RVEBatch.from_packing(random100, 3, prm)
    b = RVEBatch.from_packing(random100, 3, prm)
    g, T = shear(3), np.array([0.0, 5.0, 10.0])
    for x in (a, b):
        x.apply(g, T)
        x.commit()
    old_coff = b.coff.copy()
    b._grow_pairs()                       # the trial's layout (the committed one is apart)
    assert np.all(np.diff(b.coff) > np.diff(old_coff))
    for r in range(3):
        m = a.trial.npair[r]
        sa = slice(a.coff[r], a.coff[r] + m)
        sb = slice(b.coff[r], b.coff[r] + m)
        for name in ("pi", "pj", "ft"):
            assert np.array_equal(getattr(a.trial, name)[sa], getattr(b.trial, name)[sb])
    ra, rb = a.apply(2 * g, T), b.apply(2 * g, T)
    assert np.array_equal(ra.stress, rb.stress) and np.array_equal(ra.steps, rb.steps)


@pytest.mark.parametrize("grow", [False, True])
def test_snapshot_restore_undoes_commits_bit_for_bit(random100, grow):
    """``restore(snapshot())`` undoes any number of commits, pair lists that grew in
    between included (as after an overflow); the batch then answers bit for bit as one
    that never left the snapshot."""
    p = DEMParams()
    b, ref = RVEBatch.from_packing(random100, 2, p), RVEBatch.from_packing(random100, 2, p)
    T = np.zeros(2)
    snap = b.snapshot()
    coff0 = b.coff_c.copy()
    for k in range(2):
        b.apply(shear(2, 2e-3, -1e-3), T + 5.0)
        b.commit()
        if grow:                          # the committed layout grows (as at a commit)
            b.coff_c = b._regrow(b.committed, b.coff_c, 2 * np.diff(b.coff_c))
    assert grow == (not np.array_equal(b.coff_c, coff0))
    assert not np.array_equal(b.committed_response().stress, ref.committed_response().stress)
    b.restore(snap)
    assert np.array_equal(b.history_label, ref.history_label)
    for r in range(2):
        pa, pr = b.to_packing(r), ref.to_packing(r)
        for name in ("positions", "orientation", "cell", "pairs", "ft"):
            assert np.array_equal(getattr(pa, name), getattr(pr, name)), name
    assert np.array_equal(b.committed_response().stress, ref.committed_response().stress)
    g = shear(2)
    assert np.array_equal(b.apply(g, T).stress, ref.apply(g, T).stress)


@pytest.mark.parametrize("packing", ["disks_random_100_20kPa.h5",
                                     "ellipses_random_400_20kPa.h5",
                                     "spheres_random_500_20kPa.h5"])
def test_trial_snapshot_is_committed_bit_for_bit_after_later_continued_trials(packing):
    """``restore_trial(trial_snapshot())`` makes an earlier trial the trial again after
    updates that continued it (the macro Newton's way back to a best iterate no update
    can repeat): the commit is then the one of a batch that stopped at that trial."""
    from dem_kernel import Packing, make_batch, packing_path
    pk = Packing.load(packing_path(packing))
    prm = DEMParams(mu=0.5, ftol=1e-3)
    b, ref = make_batch(pk, 2, prm), make_batch(pk, 2, prm)
    d = pk.dim
    g = np.zeros((2, d, d))
    g[:, 0, 0], g[:, 0, 1] = -2e-4, 1e-4
    T = np.array([0.0, 5.0])
    for batch in (b, ref):
        batch.apply(g, T)
    snap = b.trial_snapshot()
    b.apply(1.5 * g, T + 3.0, start="trial")
    b.apply(0.5 * g, T, start="trial")
    assert b.restore_trial(snap)
    b.commit()
    ref.commit()
    assert np.array_equal(b.committed_response().stress, ref.committed_response().stress)
    assert np.array_equal(b.committed.s, ref.committed.s)
    assert np.array_equal(b.committed.ft, ref.committed.ft)
    assert np.array_equal(b.apply(g, T).stress, ref.apply(g, T).stress)


def test_committed_pair_slots_are_tight_and_grow_at_a_commit(random100):
    """The committed state keeps its pair lists in a layout of its own with a tight
    margin (1.1 x + 16 slots, against the trial's 1.5 x room to grow): a commit whose
    lists would not fit grows it, and the answers do not depend on it."""
    prm = DEMParams()
    b = RVEBatch.from_packing(random100, 2, prm)
    ref = RVEBatch.from_packing(random100, 2, prm)
    assert np.all(np.diff(b.coff_c) < np.diff(b.coff))
    assert np.all(b.committed.npair <= np.diff(b.coff_c))
    b.coff_c = b._regrow(b.committed, b.coff_c, b.committed.npair.copy())   # no margin
    g, T = shear(2, 3e-3, -2e-3), np.array([0.0, 20.0])
    for x in (b, ref):
        x.apply(g, T)
        x.commit()
    assert np.all(b.committed.npair <= np.diff(b.coff_c))
    ra, rb = b.apply(0.5 * g, T), ref.apply(0.5 * g, T)
    assert np.array_equal(ra.stress, rb.stress) and np.array_equal(ra.steps, rb.steps)
