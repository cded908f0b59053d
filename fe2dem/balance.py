"""Cost-balanced RVE updates across MPI ranks, whatever the mesh partition.

Each rank owns the RVEs of its Gauss points (the mesh partition decides which) and keeps
their committed states, trials, checkpoints and snapshots as before. What
:class:`CostBalancer` changes is *who computes* an update:

1. every RVE to update has an expected cost: its DEM steps, x its particles. The steps
   of an update are the load ramp, known before it runs (``RVEBatch._set_load``:
   the increment over ``strain_per_step``), and the relaxation after it, taken as that
   of the RVE's last update. All ranks gather all costs (one ``Allgatherv``). An RVE
   that has not relaxed yet has no such figure: when most of an update's RVEs are new
   (the first update of a run) and there are at least 16 x ``sample_every`` of them, a
   *sample*, every ``sample_every``-th new RVE of each rank, runs first on its owner,
   and the relaxation of the others is predicted by least squares, fitted to every
   rank's sample, in the deviatoric, volumetric and thermal strains of their increments
   and their ramp lengths (:func:`_features`; the ramp length alone can predict it
   badly, and even run against it: the heated RVEs of a hollow sphere ramp long and
   hardly relax); otherwise a new RVE is given the mean relaxation of the known ones;
2. every rank computes the same assignment (:func:`assign`): if the owners' loads are
   within ``tol`` of their mean nothing moves; otherwise each rank keeps its own RVEs,
   largest first, while they fit under the mean load, and the rest go, largest first,
   to the least loaded rank (LPT). The heaviest rank then carries at most the mean
   plus one RVE's cost;
3. the owners send the RVEs handed to other ranks as work records (grains, committed
   state, trial state if the update continues it, load; :mod:`dem_kernel.records`)
   in one ``Alltoallv``; each rank runs its own RVEs in its batch and its guests in a
   batch built from their records, and sends the results back (``Alltoallv``), which
   the owners write into their batches as trials. An update that moves nothing (every
   rank knows it from the same assignment) exchanges no records;
4. the steps of a warm-started relaxation are not those of the RVE's last update (they
   vary by tens of per cent from one Newton iteration to the next), nor are a first
   update's those its sample predicts, so such an update (most of its RVEs continue
   their trials, or it ran a sample) with enough RVEs (``round_min`` per rank, on
   average) runs in two rounds when the work the ranks really did in the last update
   was off balance by more than ``tol`` (``last_real_imbalance``): first the most
   expensive RVEs, ``first_share`` of the expected cost (:func:`first_round`), assigned
   as above and computed in guest batches; then the rest, assigned on top of the work
   each rank *measured* before (the sample, the first round; ``assign(..., base=...)``),
   their expected costs scaled by the first round's measured over expected work, so
   that the second round makes up for the first's misprediction (the hollow disk at 8
   and 32 ranks: max/mean of the counted steps, see docs/performance.md). Updates from
   the committed states, whose last steps predict them well, stay in one round (two
   made the column's 1.018 at 32 ranks 1.089). The first round's results are written
   into the owners' batches after the second, as a sample's are.

The owner's batch thus holds, after an update, exactly the trial it would have computed
itself (the DEM of an RVE does not depend on the rest of its batch): ``commit``,
``discard``, warm starts, checkpoints and roll-backs are the serial ones, and the
results equal the unbalanced run's bit for bit (``tests/fem/test_mpi.py``). The DEM
steps are counted (``fe2dem.timing``) on the rank that runs them. On one rank the
balancer is not used.

Costs: a work record is 7 float64 per particle and 3 per pair (10 and 6 with a trial
to continue), some 45 kB for a 400-disk RVE, and its result about half of it, per
moved RVE and update: small against the tens of milliseconds of its DEM.
"""

from __future__ import annotations

import numba
import numpy as np

from dem_kernel import records

#: choices of ``DEMMaterial(balance=...)``
BALANCE_MODES = ("cost", "mesh")
#: fewest RVEs of a first-update sample (fewer new RVEs than this x sample_every: the
#: ramp alone; a larger share of the work in the sample would carry the mesh partition's
#: imbalance into the update)
_MIN_SAMPLES = 16


def imbalance(loads) -> float:
    """max / mean of ``loads`` (1: balanced; all zero: 1)."""
    loads = np.asarray(loads, dtype=float)
    mean = loads.mean() if loads.size else 0.0
    return float(loads.max() / mean) if mean > 0 else 1.0


@numba.njit(cache=True)
def _keep_then_lpt(cost, owner, n_ranks, target, base):
    order = np.argsort(-cost, kind="mergesort")
    load = base.copy()
    worker = np.full(cost.size, -1, np.int64)
    for i in order:                       # own RVEs, largest first, up to the mean
        o = owner[i]
        if load[o] + cost[i] <= target:
            load[o] += cost[i]
            worker[i] = o
    for i in order:                       # the rest: largest first to the least loaded
        if worker[i] < 0:
            q = np.argmin(load)
            load[q] += cost[i]
            worker[i] = q
    return worker


def assign(cost, owner, n_ranks: int, tol: float = 0.02, base=None) -> np.ndarray:
    """Rank that computes each RVE (module doc, step 2).

    Parameters
    ----------
    cost : (m,) float
        Expected work of each RVE (> 0).
    owner : (m,) int
        Rank that holds each RVE, in [0, n_ranks).
    n_ranks : int
    tol : float
        Leave everything with its owner if the owners' loads have max/mean <= 1 + tol.
    base : (n_ranks,) float, optional
        Work each rank has already done in this update (an earlier round): the loads
        to balance are ``base`` plus the assigned costs.

    Returns
    -------
    (m,) int64 ranks. The heaviest rank's load is at most the mean (of ``base`` plus
    the costs) + max(cost), unless ``base`` alone exceeds it; the function is
    deterministic, so every rank computes the same answer.
    """
    cost = np.ascontiguousarray(cost, dtype=float)
    owner = np.ascontiguousarray(owner, dtype=np.int64)
    if cost.shape != owner.shape or np.any(cost <= 0) or not np.all(np.isfinite(cost)):
        raise ValueError("assign: cost must be finite, > 0 and shaped as owner")
    if owner.size and (owner.min() < 0 or owner.max() >= n_ranks):
        raise ValueError(f"assign: owners must lie in [0, {n_ranks})")
    base = np.zeros(n_ranks) if base is None else np.asarray(base, dtype=float)
    loads = base + np.bincount(owner, weights=cost, minlength=n_ranks)
    if imbalance(loads) <= 1.0 + tol:
        return owner.copy()
    return _keep_then_lpt(cost, owner, int(n_ranks), float(loads.sum() / n_ranks), base)


def first_round(cost, share: float) -> np.ndarray:
    """The RVEs of an update's first round (module doc, step 4): the most expensive
    ones, largest first, while their costs add up to at most ``share`` of the total
    (deterministic: the same on every rank). (m,) bool."""
    cost = np.asarray(cost, dtype=float)
    order = np.argsort(-cost, kind="mergesort")
    take = np.cumsum(cost[order]) <= share * cost.sum()
    first = np.zeros(cost.size, bool)
    first[order[take]] = True
    return first


def _exchange(comm, data, counts):
    """``Alltoallv`` of ``data`` (float64 or int64), ``counts[q]`` items to rank q
    (in rank order); returns what the others sent, in rank order, and its counts."""
    from mpi4py import MPI
    counts = np.asarray(counts, np.int64)
    rcounts = np.asarray(comm.alltoall(counts.tolist()), np.int64)
    data = np.ascontiguousarray(data)
    recv = np.empty(int(rcounts.sum()), data.dtype)
    kind = MPI.DOUBLE if data.dtype == np.float64 else MPI.INT64_T

    def displ(c):
        return np.concatenate([[0], np.cumsum(c)[:-1]]).astype(np.int64)
    comm.Alltoallv([data, (counts, displ(counts)), kind], [recv, (rcounts, displ(rcounts)), kind])
    return recv, rcounts


def _send(comm, header, buf, lengths, dest, n_ranks):
    """Records (header rows, buffer, record lengths) grouped by destination rank
    ``dest`` (sorted): what this rank receives."""
    rows = np.bincount(dest, minlength=n_ranks)
    size = np.bincount(dest, weights=lengths, minlength=n_ranks).astype(np.int64)
    h, hc = _exchange(comm, header.reshape(-1), rows * header.shape[1])
    b, _ = _exchange(comm, buf, size)
    return h.reshape(-1, header.shape[1]), b, hc // header.shape[1]


class CostBalancer:
    """Cost-balanced ``apply`` of an :class:`dem_kernel.RVEBatch` over ``comm``
    (module doc); collective: every rank calls :meth:`apply` for every update.

    Parameters
    ----------
    comm : mpi4py communicator
    n_rve : int
        RVEs of this rank's batch.
    tol : float
        Imbalance of the owners' expected loads (max/mean - 1) below which no RVE moves.

    Attributes
    ----------
    relax_steps : (n_rve,) int
        Relaxation steps (after the ramp) of each local RVE's last update.
    known : (n_rve,) bool
        The RVEs that relaxed at least once (``relax_steps`` is theirs).
    sample_every : int
        Every how many-th new RVE of a rank runs first when most are new.
    first_share : float
        Share of an update's expected cost that runs in its first round (module doc,
        step 4; 0: one round).
    round_min : int
        Fewest active RVEs per rank (on average) for two rounds.
    last_real_imbalance : float
        max/mean over the ranks of the work (DEM steps x particles) they really did in
        the last update (inf before the first): an update runs in two rounds only if
        the last one's exceeded ``1 + tol`` (a round costs three collectives and a guest
        batch, which updates that one round balances, the bar's, do not repay).
    moved, updates, sampled, two_rounds : int
        RVE updates this rank handed to others; updates balanced so far; RVE updates
        run first as a sample; updates run in two rounds.
    last_imbalance : (float, float)
        Expected max/mean of the owners' loads and of the assigned loads, last update.
    """

    def __init__(self, comm, n_rve: int, tol: float = 0.02, sample_every: int = 8,
                 first_share: float = 0.8, round_min: int = 32):
        if not (np.isfinite(tol) and tol >= 0):
            raise ValueError(f"balance tolerance must be a finite number >= 0, got {tol!r}")
        if int(sample_every) != sample_every or sample_every < 2:
            raise ValueError(f"sample_every must be an integer >= 2, got {sample_every!r}")
        if not 0.0 <= first_share < 1.0:
            raise ValueError(f"first_share must lie in [0, 1), got {first_share!r}")
        self.comm, self.tol, self.sample_every = comm, float(tol), int(sample_every)
        self.first_share, self.round_min = float(first_share), int(round_min)
        self.last_real_imbalance = np.inf
        self.relax_steps = np.zeros(int(n_rve), np.int64)
        self.known = np.zeros(int(n_rve), bool)
        self.moved = self.updates = self.sampled = self.two_rounds = 0
        self.last_imbalance = (1.0, 1.0)

    def _expected_relaxation(self, batch, run, g, T, cont):
        """Relaxation steps expected of each RVE of this update (the last ones, or a
        prediction for RVEs that never relaxed: module doc, step 1), and the sample run
        first as ``(rves, result records, its work here)`` (``None`` when there is none)."""
        comm = self.comm
        new = run & ~self.known
        n_new, n_run = comm.allreduce(np.array([new.sum(), run.sum()], np.int64))
        relax = self.relax_steps.astype(float)
        if n_new == 0:
            return relax, None
        sample = None
        if 2 * n_new > n_run and n_new >= _MIN_SAMPLES * self.sample_every:
            rves = np.flatnonzero(new)[::self.sample_every]   # mostly new: a sample first
            err, steps = None, np.zeros(0)
            try:
                sample = (rves, None, 0.0)
                if rves.size:
                    guest = _run_guest(batch, *records.pack_work(batch, rves, g, T, cont)[:2])
                    steps = np.maximum(guest._steps - guest._nramp, 0).astype(float)
                    sample = (rves, records.pack_results(guest), _work(guest, guest._steps))
            except ValueError as e:
                err = e
            _raise_everywhere(comm, err)
            X = np.concatenate(comm.allgather(_features(batch, rves)))
            y = np.concatenate(comm.allgather(steps))
            self.sampled += rves.size
            if y.size > 2 * X.shape[1]:
                c = np.linalg.lstsq(X, y, rcond=None)[0]
                relax[new] = np.maximum(_features(batch, np.flatnonzero(new)) @ c, 0.0)
            elif y.size:
                relax[new] = y.mean()
            return relax, sample
        known = run & self.known        # a few new ones: the known ones' mean (0: none)
        total, count = comm.allreduce(np.array([relax[known].sum(), known.sum()], float))
        relax[new] = total / count if count else 0.0
        return relax, sample

    def _costs(self, expected, run):
        """(this rank's active RVEs, every rank's costs of theirs, their owners, the
        offset of this rank's among them): one ``Allgatherv``."""
        comm, P = self.comm, self.comm.size
        local = np.flatnonzero(run)
        counts = np.asarray(comm.allgather(local.size), np.int64)
        cost = np.empty(int(counts.sum()))
        comm.Allgatherv(np.ascontiguousarray(expected[local], dtype=float), [cost, counts])
        return local, cost, np.repeat(np.arange(P), counts), int(counts[:comm.rank].sum())

    def _plan(self, expected, run, base=None, costs=None):
        """(RVEs kept, RVEs sent and their ranks, whether any rank sends any) of this
        update's active RVEs, from their ``expected`` costs (n_rve,), on top of the
        work ``base`` each rank did in an earlier round (``costs``: :meth:`_costs`
        of ``run``, if known)."""
        comm, P = self.comm, self.comm.size
        local, cost, owner, lo = self._costs(expected, run) if costs is None else costs
        worker = assign(cost, owner, P, self.tol, base)
        done = np.zeros(P) if base is None else base
        self.last_imbalance = (imbalance(done + np.bincount(owner, cost, P)),
                               imbalance(done + np.bincount(worker, cost, P)))
        mine = worker[lo:lo + local.size]
        away = np.flatnonzero(mine != comm.rank)
        order = away[np.argsort(mine[away], kind="stable")]
        return local[mine == comm.rank], local[order], mine[order], bool(np.any(worker != owner))

    def _first_round(self, batch, expected, run, g, T, cont, base=None):
        """Run the first round of a two-round update (module doc, step 4): the most
        expensive RVEs, ``first_share`` of the expected cost, assigned as one update
        and computed in guest batches (a rank's own RVEs too), on top of the work
        ``base`` (n_ranks,) each rank did before it (a sample); returns ``((rves, result
        records, work), costs)``: this rank's RVEs of the round, their results, the work
        each rank did in it and before it, measured (DEM steps x particles), and
        :meth:`_costs` of the rest; ``(None, costs of run)`` when the update is cold
        (no sample: its costs, the last steps, predict it well), too small, or the last
        one was balanced."""
        comm, P = self.comm, self.comm.size
        local, cost, owner, lo = self._costs(expected, run)
        # the same answer on every rank (global counts and measures); the count of
        # continued RVEs, a collective, only when the others leave two rounds possible
        if (self.first_share <= 0.0 or cost.size < self.round_min * P
                or self.last_real_imbalance <= 1.0 + self.tol
                or (base is None and 2 * comm.allreduce(int(np.count_nonzero(cont[run])))
                    <= cost.size)):
            return None, (local, cost, owner, lo)
        first = first_round(cost, self.first_share)
        self.two_rounds += 1
        worker = assign(cost[first], owner[first], P, self.tol, base)
        mine = np.flatnonzero(first[lo:lo + local.size])
        dest = worker[np.cumsum(first)[lo + mine] - 1]
        order = np.argsort(dest, kind="stable")
        rves, dest = local[mine[order]], dest[order]
        err, done = None, 0.0
        result = (np.zeros((0, records.RESULT_HEADER), np.int64), np.zeros(0),
                  np.zeros(0, np.int64))
        hdr, buf, lens = records.pack_work(batch, rves, g, T, cont)
        moves = bool(np.any(worker != owner[first]))
        if moves:
            hdr, buf, came = _send(comm, hdr, buf, lens, dest, P)
        try:
            if hdr.shape[0]:
                guest = _run_guest(batch, hdr, buf)
                done = _work(guest, guest._steps)
                result = records.pack_results(guest)
        except ValueError as e:
            err = e
        _raise_everywhere(comm, err)
        if moves:
            result = _send(comm, *result, np.repeat(np.arange(P), came), P)
        rest = run.copy()
        rest[rves] = False
        done = np.asarray(comm.allgather(done), float)
        # the rest's costs in the measured scale: a warm-started update's relaxations are
        # shorter than the last ones by a common factor, and costs that keep the old
        # scale would hand the ranks that did little in the first round too little work
        planned = cost[first].sum()
        scale = done.sum() / planned if done.sum() > 0 and planned > 0 else 1.0
        costs = (np.flatnonzero(rest), cost[~first] * scale, owner[~first],
                 int((~first[:lo]).sum()))
        return (rves, result[:2], done + (0.0 if base is None else base)), costs

    def apply(self, batch, grad_du, temperature, active, start="committed"):
        """``batch.apply(grad_du, temperature, active, start)``, computed where
        :func:`assign` says; returns its ``Response``. A failure on any rank (bad
        input, a deformed cell too small) raises ValueError on every rank."""
        comm = self.comm
        err = None
        try:
            g, T, run = batch._check_inputs(grad_du, temperature, active)
        except ValueError as e:
            err = e
        _raise_everywhere(comm, err)
        cont = batch.continued(start)
        done = np.flatnonzero(run)
        batch._set_load(done, g, T, cont.copy())    # the ramps (apply sets them again)
        relax, sample = self._expected_relaxation(batch, run, g, T, cont)
        expected = (batch._nramp + relax) * np.diff(batch.poff)
        rest = run.copy()
        base = None
        if sample is not None:              # the sample's work is done: assign on top
            rest[sample[0]] = False
            base = np.asarray(comm.allgather(sample[2]), float)
        # two rounds: the larger RVEs first, the rest on top of their measured work
        early, costs = self._first_round(batch, expected, rest, g, T, cont, base)
        if early is not None:
            rest[early[0]] = False
            base = early[2]
        kept, away, dest, moves = self._plan(expected, rest, base, costs)
        w_hdr = None                        # guests' work records (none if nothing moves)
        if moves:
            hdr, buf, lens = records.pack_work(batch, away, g, T, cont)
            w_hdr, w_buf, w_from = _send(comm, hdr, buf, lens, dest, comm.size)
        here = np.zeros(batch.n_rve, bool)
        here[kept] = True
        resp = result = None
        work = 0.0 if base is None else float(base[comm.rank])   # DEM work done here
        try:
            resp = batch.apply(grad_du, temperature, active=here, start=start)
            work += _work(batch, resp.steps, kept)
            if w_hdr is not None and w_hdr.shape[0]:
                guest = _run_guest(batch, w_hdr, w_buf)
                work += _work(guest, guest._steps)
                result = records.pack_results(guest)
        except ValueError as e:
            err = e
        _raise_everywhere(comm, err)
        if moves:
            if result is None:              # no guests here: nothing to send back
                result = (np.zeros((0, records.RESULT_HEADER), np.int64), np.zeros(0),
                          np.zeros(0, np.int64))
            src = np.repeat(np.arange(comm.size), w_from)
            r_hdr, r_buf, _ = _send(comm, *result, src, comm.size)
            take_into(resp, batch, away, g, r_hdr, r_buf)
        if sample is not None and sample[1] is not None:
            take_into(resp, batch, sample[0], g, *sample[1][:2])
        if early is not None:
            take_into(resp, batch, early[0], g, *early[1])
        self.relax_steps[done] = np.maximum(resp.steps[done] - batch._nramp[done], 0)
        self.known[done] = True
        self.moved += away.size
        self.updates += 1
        self.last_real_imbalance = imbalance(comm.allgather(work))
        return resp


def _features(batch, rves) -> np.ndarray:
    """(m, 5) regressors of the relaxation steps of RVEs ``rves`` after the ramp that
    ``batch._set_load`` set: 1, the deviatoric and the volumetric strain of the
    increment (``U - I``, d x d), its thermal strain ``|a1 / a0 - 1|`` (Eq. 16) and the
    ramp length. On the hollow disk's first update at 8 ranks they explain R^2 = 0.76
    of the variance of the relaxation, the ramp length alone 0.14."""
    d = batch.dim
    eps = batch._U[rves] - np.eye(d)
    vol = np.trace(eps, axis1=1, axis2=2) / d
    dev = np.sqrt(((eps - vol[:, None, None] * np.eye(d)) ** 2).sum(axis=(1, 2)))
    thermal = np.abs(batch._a1[rves] / batch._a0[rves] - 1.0)
    return np.column_stack([np.ones(len(rves)), dev, vol, thermal, batch._nramp[rves]])


def _work(batch, steps, rves=slice(None)) -> float:
    """DEM work (steps x particles) of RVEs ``rves`` of ``batch`` that took ``steps``
    (n_rve,): the unit of the expected costs."""
    return float(np.sum(steps[rves] * np.diff(batch.poff)[rves]))


def _run_guest(batch, header, buf):
    """The batch of the work records (header, buf), updated: the RVEs that continue
    from their trial state do, the others start from their committed state."""
    guest, g_in, T_in = records.guest_batch(batch, header, buf)
    guest.apply(g_in, T_in, start="trial" if guest._dirty.any() else "committed")
    return guest


def take_into(resp, batch, rves, grad_du, header, buf) -> None:
    """Write the result records (header, buf) of RVEs ``rves`` computed elsewhere into
    ``batch`` (:func:`dem_kernel.records.take_results`) and into ``resp``, the
    ``Response`` of the batch's own ``apply`` of the update."""
    records.take_results(batch, rves, grad_du, header, buf)
    _patch(resp, batch, rves)


def _patch(resp, batch, rves) -> None:
    """The response of RVEs ``rves`` computed elsewhere, from the batch's trial."""
    from dem_kernel.contacts import STATUS_OK
    for k in ("stress", "tangent", "conductivity", "heat_capacity"):
        getattr(resp, k)[rves] = batch._resp_t[k][rves]
    resp.steps[rves] = batch._steps[rves]
    resp.status[rves] = batch._status[rves]
    resp.converged[rves] = batch._status[rves] == STATUS_OK
    resp.unbalanced[rves] = batch._ratio[rves]


def _raise_everywhere(comm, err) -> None:
    """Collective: raise ``err`` where it happened and a ValueError on the other ranks
    (so that no rank waits in a later exchange)."""
    bad = comm.allgather(err is not None)
    if err is not None:
        raise err
    if any(bad):
        raise ValueError(f"RVE update failed on rank {bad.index(True)}")


__all__ = ["BALANCE_MODES", "CostBalancer", "assign", "imbalance"]
