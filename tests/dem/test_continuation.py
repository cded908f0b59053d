"""``RVEBatch.apply(start="trial")``: Newton iterations that continue each RVE from its
previous trial state (issue #6, cheaper iterations)."""
import numpy as np

from dem_kernel import DEMParams, RVEBatch


def load(n, scale=1.0):
    g = np.zeros((n, 2, 2))
    g[:, 0, 0] = -4e-4 * scale
    g[:, 1, 1] = -1e-4 * scale
    g[:, 0, 1] = g[:, 1, 0] = 1e-4 * scale
    return g


def test_continuing_to_the_same_load_is_already_in_equilibrium(random100):
    b = RVEBatch.from_packing(random100, 2, DEMParams())
    g, T = load(2), np.array([0.0, 5.0])
    r1 = b.apply(g, T)
    r2 = b.apply(g, T, start="trial")
    assert np.all(r2.steps <= 2) and np.all(r1.steps > 50)
    assert np.allclose(r2.stress, r1.stress, rtol=0, atol=1e-3 * np.abs(r1.stress).max())


def test_continuation_matches_a_fresh_apply_and_costs_less(random100):
    """Trial at 0.9 g, then continued to g: the same stress as applying g from the
    committed state, within the path dependence of friction, in fewer DEM steps."""
    n = 3
    fresh = RVEBatch.from_packing(random100, n, DEMParams())
    cont = RVEBatch.from_packing(random100, n, DEMParams())
    T = np.full(n, 2.0)
    rf = fresh.apply(load(n), T)
    r0 = cont.apply(load(n, 0.9), 0.9 * T)
    rc = cont.apply(load(n), T, start="trial")
    scale = np.abs(rf.stress - fresh.committed_response().stress).max()
    assert np.abs(rc.stress - rf.stress).max() < 0.05 * scale
    assert rc.steps.sum() < 0.75 * rf.steps.sum(), (rc.steps, rf.steps, r0.steps)
    # and the continued trial commits like any other
    cont.commit()
    assert np.array_equal(cont.committed_response().stress, rc.stress)


def test_continued_rigid_rotation_rotates_the_stress(random100):
    """From a trial at g, continue to Q (I + g) - I: the increment is the pure rotation
    Q, so the stress is Q sigma Q^T (objectivity of the composed increment)."""
    b = RVEBatch.from_packing(random100, 1, DEMParams())
    g = load(1)
    s = b.apply(g, np.zeros(1)).stress[0]
    a = 0.3
    Q = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    r = b.apply((Q @ (np.eye(2) + g[0]) - np.eye(2))[None], np.zeros(1), start="trial")
    assert np.allclose(r.stress[0], Q @ s @ Q.T, rtol=0, atol=2e-3 * np.abs(s).max())


def test_discard_and_commit_end_the_continuation(random100):
    """After ``discard`` (or ``commit``) ``start="trial"`` starts from the committed state
    again: bit-for-bit the fresh result."""
    b = RVEBatch.from_packing(random100, 2, DEMParams())
    g, T = load(2), np.zeros(2)
    ref = b.apply(g, T)
    b.apply(0.5 * g, T)
    b.discard()
    r = b.apply(g, T, start="trial")
    assert np.array_equal(r.stress, ref.stress) and np.array_equal(r.steps, ref.steps)
    b.discard()
    b.commit()                               # nothing to commit after a discard
    assert np.array_equal(b.committed_response().stress,
                          RVEBatch.from_packing(random100, 2).committed_response().stress)


def test_start_is_validated(random100):
    import pytest
    b = RVEBatch.from_packing(random100, 1)
    with pytest.raises(ValueError, match="start"):
        b.apply(np.zeros((1, 2, 2)), np.zeros(1), start="previous")
