"""The DEM adapter behind the Gauss-point material door: Mandel conversion of Eq. 18,
trial/commit, and skipping of idle Gauss points (issue #6)."""

import numpy as np
import pytest

dem_kernel = pytest.importorskip("dem_kernel")
from fe2dem.dem_material import DEMMaterial, PrescribedThermal  # noqa: E402
from fe2dem.material import tensor_to_mandel  # noqa: E402


@pytest.fixture(scope="module")
def packing():
    return dem_kernel.Packing.load(dem_kernel.packing_path("disks_random_100_20kPa.h5"))


def make(packing, n, **kw):
    return DEMMaterial(dem_kernel.RVEBatch.from_packing(packing, n, dem_kernel.DEMParams()), **kw)


def test_committed_response_is_consolidated_and_mandel_tangent_symmetric(packing):
    m = make(packing, 2)
    c = m.committed()
    p = np.trace(c.stress, axis1=1, axis2=2) / 2
    assert np.allclose(p, -20e3, rtol=0.02)                      # compression: negative
    assert np.allclose(c.tangent, c.tangent.swapaxes(1, 2))
    D = m.batch.committed_response().tangent
    assert np.allclose(c.tangent, tensor_to_mandel(D))
    assert np.all(np.linalg.eigvalsh(c.tangent) > 0)


def test_prescribed_thermal_keeps_the_dem_mechanics(packing):
    batch = dem_kernel.RVEBatch.from_packing(packing, 2, dem_kernel.DEMParams())
    own = DEMMaterial(batch).committed()
    m = PrescribedThermal(dem_kernel.RVEBatch.from_packing(packing, 2, dem_kernel.DEMParams()),
                          conductivity=2.5, heat_capacity=4.0)
    c = m.committed()
    assert np.allclose(c.conductivity, 2.5 * np.eye(2)) and np.allclose(c.heat_capacity, 4.0)
    assert not np.allclose(own.conductivity, c.conductivity)     # the RVEs' own differs
    assert np.array_equal(c.stress, own.stress) and np.array_equal(c.tangent, own.tangent)
    with pytest.raises(ValueError, match="conductivity and heat_capacity must be > 0"):
        PrescribedThermal(batch, conductivity=0.0)


def test_update_restarts_from_committed_state(packing):
    m = make(packing, 2, warm_start=False)
    g = np.zeros((2, 2, 2))
    g[:, 0, 0] = -1e-4
    T = np.zeros(2)
    s1 = m.update(g, T).stress
    s2 = m.update(g, T).stress                 # a second Newton iteration, same input
    assert np.array_equal(s1, s2)
    # warm start: the second update continues from the first trial, which is already in
    # equilibrium for this input
    w = make(packing, 2, warm_start=True)
    assert np.array_equal(w.update(g, T).stress, s1)
    assert np.allclose(w.update(g, T).stress, s1, rtol=0, atol=1e-3 * np.abs(s1).max())
    assert np.all(w.last_steps <= 2)
    assert np.allclose(m.committed().stress, m.batch.committed_response().stress)
    m.commit()
    assert np.allclose(m.committed().stress, s1)
    s3 = m.update(np.zeros((2, 2, 2)), T).stress  # zero increment from the new state
    assert np.allclose(s3, s1, rtol=0, atol=1e-3 * np.abs(s1).max())


def test_idle_points_skip_dem_and_catch_up(packing):
    """Points loaded below skip_tol run no DEM and answer through the tangent; their
    skipped loading is applied, whole, once it exceeds the tolerance. The result stays
    close to running DEM at every step."""
    n, steps = 4, 8
    tol = 1e-5
    ref, skip = make(packing, n), make(packing, n, skip_tol=tol)
    g = np.zeros((n, 2, 2))
    g[:2, 0, 0] = -3e-6          # below tol per step: skipped until accumulated
    g[2:, 0, 0] = -2e-5          # above tol: always computed
    T = np.zeros(n)
    s_ref0 = ref.committed().stress.copy()
    ran = []
    for _ in range(steps):
        ref.update(g, T)
        ref.commit()
        skip.update(g, T)
        ran.append(skip.last_steps > 0)
        skip.commit()
    ran = np.array(ran)
    assert ran[:, 2:].all()                              # loaded points always ran
    assert not ran[0, :2].any() and ran[:, :2].any()     # idle ones ran only when due
    assert skip.skipped > 0
    ds_ref = ref.committed().stress - s_ref0
    ds_skip = skip.committed().stress - s_ref0
    scale = np.abs(ds_ref[:, 0, 0]).max()
    assert np.abs(ds_skip - ds_ref).max() < 0.1 * scale


def test_skip_tolerance_validated(packing):
    with pytest.raises(ValueError, match="skip_tol"):
        make(packing, 1, skip_tol=-1.0)


def test_unstable_rve_is_a_failed_trial_not_a_result(packing):
    """An RVE whose dynamics blow up (huge compression applied at once) makes the update
    raise an ArithmeticError — Newton then cuts the step — and commits nothing."""
    batch = dem_kernel.RVEBatch.from_packing(packing, 1, dem_kernel.DEMParams(max_steps=50))
    batch.params.strain_per_step = 1.0      # no ramp: past DEMParams' bound on purpose
    m = DEMMaterial(batch)
    s0 = m.committed().stress.copy()
    with pytest.warns(RuntimeWarning), pytest.raises(ArithmeticError, match="unstable"):
        m.update(-0.6 * np.eye(2)[None], np.zeros(1))
    m.commit()
    assert np.array_equal(m.committed().stress, s0)


def test_predict_extrapolates_through_the_tangent_and_runs_no_dem(packing):
    """``predict`` = committed stress + D : (eps - beta dT I), no DEM, nothing to commit."""
    from fe2dem.tangent import isotropic_mandel
    m = make(packing, 2)
    c = m.committed()
    D = isotropic_mandel(2e6, 1e6)
    g = np.zeros((2, 2, 2))
    g[:, 0, 0], g[:, 0, 1] = -2e-4, 1e-4
    T = np.array([0.0, 10.0])
    r = m.predict(g, T, tangent=D)
    eps = np.array([-2e-4, 0.0, np.sqrt(2) * 0.5e-4])
    for k in range(2):
        e = eps - m.beta * T[k] * np.array([1.0, 1.0, 0.0])
        ds = D @ e
        expect = c.stress[k] + np.array([[ds[0], ds[2] / np.sqrt(2)], [ds[2] / np.sqrt(2), ds[1]]])
        assert np.allclose(r.stress[k], expect, rtol=1e-12, atol=1e-9)
    assert m.total_steps == 0
    m.commit()
    assert np.array_equal(m.committed().stress, c.stress)


def _compressed_column(packing, warm=False, **kw):
    from fe2dem import Displacement, Roller, Scene
    from fe2dem.scene_options import NewtonOptions, TimeStepping
    from fe2dem.tangent import isotropic_mandel
    from meshes import column
    mesh, _, ft = column.build(2)
    scene = Scene(mesh, ft, lambda sp: make(packing, sp.n_points, warm_start=warm),
                  newton=NewtonOptions(tangent=isotropic_mandel(5e6, 2e6), stall_tol=0.03, **kw),
                  stepping=TimeStepping(verbose=False),
                  mechanical_bcs=[Roller(column.LEFT, 0), Roller(column.BOTTOM, 1),
                                  Displacement(column.TOP, -1e-3, component=1)])
    scene.step()
    return scene


def test_warm_start_and_predictor_save_dem_steps_same_answer(packing):
    """A column compressed by 0.1 %: continuing the RVEs between Newton iterations and
    predicting the first iterate from the tangent give the stress of the plain Newton
    loop (within the DEM's noise floor) for fewer DEM steps and material updates."""
    plain = _compressed_column(packing)
    fast = _compressed_column(packing, warm=True, predictor=True)
    s0 = make(packing, 1).committed().stress[0]
    ds = np.abs(plain.stress - s0).max()                  # the stress change of the step
    assert np.abs(fast.stress - plain.stress).max() < 0.05 * ds
    steps = [s.material.total_steps for s in (plain, fast)]
    assert steps[1] < 0.7 * steps[0], steps


def _same_committed(a, b):
    """Committed RVE states of two materials are equal bit for bit (used pair slots)."""
    ca, cb = a.batch.committed, b.batch.committed
    for name in ("s", "th", "npair", "h", "T"):
        assert np.array_equal(getattr(ca, name), getattr(cb, name)), name
    for r in range(a.n_points):
        sa = slice(a.batch.coff_c[r], a.batch.coff_c[r] + ca.npair[r])
        sb = slice(b.batch.coff_c[r], b.batch.coff_c[r] + cb.npair[r])
        for name in ("pi", "pj", "ft"):
            assert np.array_equal(getattr(ca, name)[sa], getattr(cb, name)[sb]), name
    for k in ("stress", "tangent", "conductivity", "heat_capacity"):
        assert np.array_equal(getattr(a.committed(), k), getattr(b.committed(), k)), k


def _same_response(ra, rb):
    for k in ("stress", "tangent", "conductivity", "heat_capacity"):
        assert np.array_equal(getattr(ra, k), getattr(rb, k)), k


def test_identical_points_are_computed_once_until_their_histories_diverge(packing):
    """share_identical: points with the same history and bitwise-equal inputs run one
    RVE and copy its trial; the answers, and the committed states, equal those of the
    unshared material bit for bit. Once inputs differ the points never share again."""
    n = 4
    ref, sh = make(packing, n), make(packing, n, share_identical=True)
    T = np.zeros(n)
    g = np.zeros((n, 2, 2))
    g[:2, 0, 0] = -1e-4                       # points 0, 1 alike
    g[2:, 1, 1], g[2:, 0, 1] = -1e-4, 5e-5    # points 2, 3 alike
    _same_response(ref.update(g, T), sh.update(g, T))
    assert np.all(ref.last_steps > 0)
    assert np.array_equal(sh.last_steps > 0, [True, False, True, False])
    assert sh.shared == 2
    ref.commit()
    sh.commit()
    _same_committed(ref, sh)
    for k, v in ref.outputs().items():
        assert np.array_equal(v, sh.outputs()[k]), k
    # point 1 leaves point 0: both run; 2 and 3 still share
    g2 = np.zeros((n, 2, 2))
    g2[:, 0, 0] = -1e-4
    g2[1, 0, 0] = -2e-4
    _same_response(ref.update(g2, T), sh.update(g2, T))
    assert np.array_equal(sh.last_steps > 0, [True, True, True, False])
    ref.commit()
    sh.commit()
    _same_committed(ref, sh)
    # the same input again: 0 and 1 have diverged and both still run
    g3 = np.zeros((n, 2, 2))
    g3[:, 0, 1] = 1e-4
    _same_response(ref.update(g3, T), sh.update(g3, T))
    assert np.array_equal(sh.last_steps > 0, [True, True, True, False])
    assert sh.shared == 4


def _step(ref, sh, gs, T, ran):
    """Newton iterations ``gs`` on both materials (same bits), then a commit."""
    for g in gs:
        _same_response(ref.update(g, T), sh.update(g, T))
    assert np.array_equal(sh.last_steps > 0, ran)
    ref.commit()
    sh.commit()
    _same_committed(ref, sh)


def test_sharing_with_warm_start(packing):
    """Continued trials (warm_start): a point that departs from its twin in a later
    Newton iteration continues from its copied trial; same bits as without sharing."""
    ref = make(packing, 3, warm_start=True)
    sh = make(packing, 3, warm_start=True, share_identical=True)
    T = np.zeros(3)
    g = np.zeros((3, 2, 2))
    g[:, 0, 0] = -1e-4
    g2 = 1.5 * g
    g2[1] *= 1.5                              # iteration 2: point 1 departs
    _step(ref, sh, [g, g2], T, [True, True, False])
    _step(ref, sh, [g], T, [True, True, False])   # 0 and 2 still alike, 1 not


def test_sharing_with_skipped_points(packing):
    """A point skipped (skip_tol) while its twins ran leaves their group, even when its
    accumulated input later equals theirs bit for bit."""
    ref = make(packing, 3, skip_tol=5e-5)
    sh = make(packing, 3, skip_tol=5e-5, share_identical=True)
    T = np.zeros(3)
    a, p = -2.0 ** -13, -2.0 ** -17           # loaded / idle increments (exact binary)
    g = np.zeros((3, 2, 2))
    g[:, 0, 0] = a, a, p
    _step(ref, sh, [g], T, [True, False, False])
    g[2, 0, 0] = a - p                        # point 2's total is now exactly a
    assert g[2, 0, 0] + p == a
    _step(ref, sh, [g], T, [True, False, True])
    assert sh.skipped == 1


def test_sharing_labels_are_checkpointed(packing):
    sh = make(packing, 3, share_identical=True)
    g = np.zeros((3, 2, 2))
    g[:, 0, 0] = -1e-4
    g[2, 0, 0] = -2e-4
    sh.update(g, np.zeros(3))
    sh.commit()
    state = sh.state()
    other = make(packing, 3, share_identical=True)
    other.set_state(state)
    assert np.array_equal(other._label == other._label[0], [True, True, False])
    del state["_label"]                      # an older checkpoint: nothing shared
    other.set_state(state)
    assert np.unique(other._label).size == 3


def test_copy_trial_needs_rves_of_the_same_size(packing):
    p400 = dem_kernel.Packing.load(dem_kernel.packing_path("disks_random_400_20kPa.h5"))
    b = dem_kernel.RVEBatch([packing, p400], dem_kernel.DEMParams())
    with pytest.raises(ValueError, match="particle count"):
        b.copy_trial([0], [1])
    with pytest.raises(ValueError, match="same length"):
        b.copy_trial([0, 1], [1])


def test_a_point_that_ran_keeps_running_until_the_attempt_ends(packing):
    """skip_tol: a point whose load crosses the tolerance back and forth between Newton
    iterations would switch between DEM and the tangent and make Newton cycle between
    two states (seen on the column's hold phases); once it ran, it keeps running until
    ``commit`` or ``discard``."""
    m = make(packing, 1, skip_tol=1e-5)
    T = np.zeros(1)
    above, below = np.zeros((1, 2, 2)), np.zeros((1, 2, 2))
    above[0, 0, 0], below[0, 0, 0] = -1.2e-5, -0.9e-5
    m.update(above, T)
    assert m.last_steps[0] > 0
    m.update(below, T)
    assert m.last_steps[0] > 0 and m.skipped == 0        # still running
    m.discard()
    m.update(below, T)
    assert m.last_steps[0] == 0 and m.skipped == 1       # a new attempt: skipped


def test_rewind_to_an_attempt_mark_reproduces_an_earlier_iterate(packing):
    """Because a point that ran keeps running, an update at an earlier iterate after a
    later one that crossed skip_tol is not the update measured there (the stall test's
    return to the best iterate committed the wrong state); ``rewind`` to the
    ``attempt_mark`` taken before it gives that update again, bit for bit."""
    m = make(packing, 2, skip_tol=1e-5)
    T = np.zeros(2)
    first, later = np.zeros((2, 2, 2)), np.zeros((2, 2, 2))
    first[:, 0, 0] = [-2e-5, -0.9e-5]           # point 1 below the tolerance: skipped
    later[:, 0, 0] = [-2.1e-5, -1.2e-5]         # ... now above: it runs
    mark = m.attempt_mark()
    r1 = m.update(first, T)
    m.update(later, T)
    again = m.update(first, T)                  # point 1 keeps running: another answer
    assert np.abs(again.stress[1] - r1.stress[1]).max() > 0
    m.rewind(mark)
    back = m.update(first, T)
    assert m.last_steps[1] == 0
    assert np.array_equal(back.stress, r1.stress) and np.array_equal(back.tangent, r1.tangent)


def test_warm_start_marks_what_can_be_gone_back_to(packing):
    """warm_start: every update continues the last trial, so an update at an earlier
    iterate after later ones is not the one measured there: it carries their slips (the
    stall test's return to the best iterate measured 689 instead of 347 on the 40 x 160
    hollow disk and failed the step). The attempt's first update (from the committed
    states) has a mark, and ``rewind`` to it repeats it bit for bit; once
    a trial is continued the mark is None: no later update can repeat it."""
    m, cold = make(packing, 2, warm_start=True), make(packing, 2)
    T = np.zeros(2)
    g = [np.zeros((2, 2, 2)) for _ in range(2)]
    for k, (exx, eyy) in enumerate(((-2e-4, -1e-4), (-3e-4, -0.5e-4))):
        g[k][:, 0, 0], g[k][:, 1, 1] = exx, eyy
    mark = m.attempt_mark()
    assert mark is not None
    measured = m.update(g[0], T)                # the attempt's first update: cold
    assert m.attempt_mark() is None             # the next one continues this trial
    m.update(g[1], T)
    drifted = m.update(g[0], T)                 # warm, from the trial of g[1]
    assert not np.array_equal(drifted.stress, measured.stress)
    m.rewind(mark)
    back = m.update(g[0], T)
    _same_response(back, measured)
    _same_response(back, cold.update(g[0], T))
    steps_cold = m.last_steps.sum()
    m.update(g[1], T)                           # warm starts go on from it
    assert 0 < m.last_steps.sum() < steps_cold


def test_inputs_equal_to_round_off_are_shared_within_share_tol(packing):
    """The macro assembly gives points under the same load inputs that differ by
    round-off: within ``share_tol`` they share one RVE; with share_tol = 0 they do not."""
    g = np.zeros((2, 2, 2))
    g[:, 0, 0] = -1e-4
    g[1, 0, 0] *= 1 + 1e-12                     # 1e-16 apart: round-off
    T = np.zeros(2)
    loose = make(packing, 2, share_identical=True)
    exact = make(packing, 2, share_identical=True, share_tol=0.0)
    loose.update(g, T)
    exact.update(g, T)
    assert loose.shared == 1 and loose.last_steps[1] == 0
    assert exact.shared == 0 and exact.last_steps[1] > 0
    with pytest.raises(ValueError, match="share_tol"):
        make(packing, 1, share_tol=-1.0)


def test_page_out_idle_points_keeps_results_and_releases_them(packing, tmp_path):
    """page_out_idle (file-backed batch): the answers equal the in-memory material's bit
    for bit over steps in which some points are idle (skip_tol); idle RVEs' pages are
    released at each commit; without storage the option is refused."""
    n = 4
    ref = make(packing, n, skip_tol=5e-5)
    paged = DEMMaterial(dem_kernel.RVEBatch.from_packing(packing, n, dem_kernel.DEMParams(),
                                                         storage=tmp_path),
                        skip_tol=5e-5, page_out_idle=True)
    released = []
    page_out = paged.batch.page_out
    paged.batch.page_out = lambda rves=None: released.append(
        n if rves is None else len(rves)) or page_out(rves)
    T = np.zeros(n)
    for k in range(3):
        g = np.zeros((n, 2, 2))
        g[:2, 0, 0] = -1e-4 * (k + 1)            # points 2, 3 stay idle
        g[2:, 0, 0] = -1e-6
        for _ in range(2):                        # two Newton iterations
            _same_response(ref.update(g, T), paged.update(g, T))
        ref.commit()
        paged.commit()
        _same_committed(ref, paged)
    assert released == [2, 2, 2]                  # the idle pair, after each commit
    with pytest.raises(ValueError, match="storage"):
        make(packing, n, page_out_idle=True)


def test_jumped_points_continue_from_their_trial(packing):
    """``jump_tol``: a point whose stress moved between two updates of an attempt by
    more than its tangent predicts is marked jumped and continues from its trial (no
    re-run from the commit); the others restart from their commits, bit for bit; a
    new attempt (discard) forgets the marks, and a second attempt since the last commit
    (a cut) marks none. ``rearranged`` counts the points the last update marked."""
    g1 = np.zeros((3, 2, 2))
    g1[:, 0, 1] = g1[:, 1, 0] = 1e-4
    g2 = g1.copy()
    g2[:2, 0, 0] = -3e-4                        # points 0, 1 move, point 2 does not
    T = np.zeros(3)
    plain = make(packing, 3)
    plain.update(g1, T)
    s2 = plain.update(g2, T).stress
    steps2 = plain.last_steps.copy()
    # every departure from the tangent counts, however far the iterate moved
    m = make(packing, 3, jump_tol=1e-12, jump_reach=10.0)
    m.update(g1, T)
    assert m.attempt_mark() is not None and m.jumps == 0
    assert np.array_equal(m.update(g2, T).stress, s2)    # marked after this update
    assert m.jumps == 2 and m.attempt_mark() is None
    assert m.rearranged() == 2                  # those of the last update (Newton's windows)
    s3 = m.update(g2, T).stress
    assert m.rearranged() == 0                  # a point jumps once per attempt
    assert np.all(m.last_steps[:2] <= 2) and np.all(steps2[:2] > 20)   # continued
    assert np.allclose(s3[:2], s2[:2], rtol=0, atol=1e-3 * np.abs(s2).max())
    assert m.last_steps[2] == steps2[2] and np.array_equal(s3[2], s2[2])  # restarted
    m.discard()                                 # a new attempt: from the commits again
    assert m.attempt_mark() is not None
    assert np.array_equal(m.update(g2, T).stress, s2)
    m.discard()                                 # a second attempt since the commit (the
    m.update(g1, T)                             # first failed): no point continues
    m.update(g2, T)
    assert m.jumps == 2 and m.attempt_mark() is not None and m.rearranged() == 0
    m.commit()                                  # the next step's first attempt marks again
    m.discard()
    m.update(g1, T)
    m.update(g2, T)
    assert m.jumps == 4
    loose = make(packing, 3, jump_tol=1e9)      # nothing jumps: the plain updates
    loose.update(g1, T)
    assert np.array_equal(loose.update(g2, T).stress, s2) and loose.jumps == 0
    with pytest.raises(ValueError, match="jump_tol"):
        make(packing, 3, jump_tol=-1.0)


def test_a_jumped_point_moved_beyond_jump_reach_restarts_from_its_commit(packing):
    """``jump_reach``: a move of the iterate larger than ``jump_reach`` times the
    increment marks no jump (points 0, 1: their increment changed by 0.8 of itself), and
    a jumped point moved that far by a later iterate loses its mark and restarts from
    its commit, bit for bit (an overshooting correction leaves no slip in the trial);
    one moved less continues. A point marked again in the attempt is no new jump."""
    g1 = np.zeros((3, 2, 2))
    g1[:, 0, 1] = g1[:, 1, 0] = 1e-4
    g1[:2, 0, 0] = -0.8e-4
    g2 = g1.copy()
    g2[:2, 0, 0] = -4e-4               # points 0, 1: move 3.2e-4 = 0.8 of |increment| 4e-4
    T = np.zeros(3)
    m = make(packing, 3, jump_tol=1e-12)            # default reach 0.6
    m.update(g1, T)
    m.update(g2, T)
    assert m.jumps == 0 and m.attempt_mark() is not None
    wide = make(packing, 3, jump_tol=1e-12, jump_reach=0.9)
    wide.update(g1, T)
    wide.update(g2, T)
    assert wide.jumps == 2 and not wide._jumped[2]
    g3 = g2.copy()
    g3[0, 0, 0] = -2e-4                # point 0 moves back by 2e-4 = 1.0 of 2e-4
    g3[1, 0, 0] = -3.9e-4              # point 1 moves by 1e-5: continues
    plain = make(packing, 3)
    plain.update(g3, T)
    s3 = wide.update(g3, T).stress
    assert np.array_equal(s3[0], plain.update(g3, T).stress[0])   # from its commit
    assert list(wide._jumped) == [False, True, False]
    assert wide.last_steps[1] < 0.5 * plain.last_steps[1]         # continued
    g4 = g3.copy()
    g4[0, 0, 0] = -2.01e-4             # a small move: point 0 is marked again, but
    wide.update(g4, T)                 # not counted as a new jump
    assert list(wide._jumped) == [True, True, False]
    assert wide.jumps == 2 and wide.rearranged() == 0
    wide.discard()                     # a new attempt may mark it again
    wide.update(g1, T)
    wide.update(g2, T)
    assert wide.jumps == 4
    with pytest.raises(ValueError, match="jump_reach"):
        make(packing, 3, jump_tol=0.02, jump_reach=0.0)


def test_unbound_lifts_jump_reach_until_restored(packing):
    """``DEMMaterial.unbound`` (NewtonOptions.unbound_fallback): lifted, the move of
    points 0, 1 by 0.8 of their increment marks them jumped as an unbounded reach
    would; restored, the default bound 0.6 marks none again. Without ``jump_tol`` it
    changes nothing and says so."""
    g1 = np.zeros((3, 2, 2))
    g1[:, 0, 1] = g1[:, 1, 0] = 1e-4
    g1[:2, 0, 0] = -0.8e-4
    g2 = g1.copy()
    g2[:2, 0, 0] = -4e-4
    T = np.zeros(3)
    m = make(packing, 3, jump_tol=1e-12)            # default reach 0.6
    assert m.unbound(True) and not m.unbound(True)  # a change once, then none
    m.update(g1, T)
    m.update(g2, T)
    assert m.jumps == 2 and list(m._jumped) == [True, True, False]
    assert m.unbound(False)
    m.discard()
    m.update(g1, T)
    m.update(g2, T)
    assert m.jumps == 2                              # bounded again: no new mark
    assert not make(packing, 3).unbound(True)        # jump_tol 0: nothing to lift


def test_a_trial_snapshot_is_what_commit_commits_after_later_updates(packing):
    """DEMMaterial.trial_snapshot / restore_trial (the door's optional pair): after
    updates that continue the last trial (here all points marked jumped, as with
    jump_tol), going back to an earlier update's copy commits exactly that update
    (stress, adapter and RVE states). A warm-started material takes no copies."""
    n = 3
    g = np.zeros((n, 2, 2))
    g[:, 0, 0], g[:, 0, 1] = -2e-4, 1e-4
    T = np.linspace(0.0, 10.0, n)
    warm = make(packing, n, warm_start=True)
    warm.update(g, T)
    assert warm.trial_snapshot() is None
    m, ref = make(packing, n, jump_tol=0.02), make(packing, n, jump_tol=0.02)
    assert m.trial_snapshot() is None                  # nothing to copy yet
    s1 = m.update(g, T).stress
    ref.update(g, T)
    snap = m.trial_snapshot()
    m._jumped[:] = True                                # the next update continues them
    assert not np.array_equal(m.update(1.5 * g, T + 2.0).stress, s1)
    assert m.restore_trial(snap)
    m.commit()
    ref.commit()
    assert np.array_equal(m.committed().stress, s1)
    assert np.array_equal(m.committed().stress, ref.committed().stress)
    assert np.array_equal(m.batch.committed.s, ref.batch.committed.s)
    assert np.array_equal(m.update(g, T).stress, ref.update(g, T).stress)
