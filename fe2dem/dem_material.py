"""DEM RVEs as a Gauss-point material (paper §2.2–2.3.2).

:class:`DEMMaterial` wraps a :class:`dem_kernel.RVEBatch` — one periodic RVE per Gauss
point — behind the :class:`fe2dem.material.GaussPointMaterial` door. The batch does all
the work over all RVEs at once (Numba, parallel over RVEs); this adapter converts the
DEM's full fourth-order stiffness (Eq. 18) to the Mandel matrices the macro solver
assembles, keeps the trial/commit discipline of the batch, and can skip the DEM at
Gauss points whose loading is negligible.

Skipping idle Gauss points
--------------------------
With ``skip_tol > 0`` a Gauss point whose displacement-gradient increment and thermal
strain increment (``beta * dT``), accumulated since its RVE last ran, are both below
``skip_tol`` (max-norm) does not run DEM: its response is the committed one extrapolated
linearly, ``sigma = sigma_c + D : (eps - beta dT I)`` with ``D`` the tangent chosen by
``skip_tangent``. Its RVE is not advanced; the skipped increment is kept and handed to
the RVE, whole, as soon as the accumulated loading exceeds the tolerance. The error this
introduces is of the order of ``|D| * skip_tol`` per point, so the tolerance ties
directly to the stress accuracy asked for.

Sharing identical Gauss points
------------------------------
With ``share_identical=True`` Gauss points whose RVEs are identical — same packing, same
loading history so far — are computed once. Every point carries a history label: at
construction, the batch's ``history_label`` (points whose RVEs were built from the same
``Packing`` and not committed since share one: all points of ``RVEBatch.from_packing``).
An ``update`` runs DEM on one representative of each set of active points with the same
label and the same input (increment since the last commit and ``beta * T``, equal within
``share_tol``, 1e-12 by default: the macro assembly gives points that see the same load
inputs that differ by round-off; 0: bit for bit) and copies its trial to the others
(``RVEBatch.copy_trial``); with identical inputs the answer is the one every point would
have computed, bit for bit. Labels split as soon as inputs differ (or a point is skipped
while the others run), so histories that diverged are never shared again. Useful where
many points see the same loading (uniform fields, symmetric or unloaded regions); costs
a sort of the inputs per update. Under MPI the sets span the ranks: the labels are then
hashes of the RVEs' contents and inputs (the same on every rank), each set is computed
on one rank and its result sent to the others (:mod:`fe2dem.sharing`).

Balancing the DEM work between MPI ranks
----------------------------------------
With ``balance="cost"`` (default) and more than one rank, the RVE updates are spread
over the ranks by their cost (each RVE's DEM steps in its last update), not by the mesh
partition, and the results come back to the ranks that own the Gauss points
(:mod:`fe2dem.balance`); the states, commits and checkpoints stay with their owners and
the answer is the unbalanced one bit for bit. Every rank must then call ``update``
together (as the macro solver does). ``balance="mesh"``: each rank computes its own
points (2D and 3D batches alike). On one rank both are the same.
"""

from __future__ import annotations

import hashlib

import numpy as np

from .material import (MANDEL_SIZE, MaterialResponse, mandel_to_stress, stress_to_mandel,
                       tensor_to_mandel)
from dem_kernel.contacts import STATUS_UNSTABLE

from .sharing import RankSharing, row_hash

#: the unit tensor in Mandel form, by dimension
_I_MANDEL = {2: np.array([1.0, 1.0, 0.0]), 3: np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0])}


def _balancer(balance, comm, batch):
    """The :class:`~fe2dem.balance.CostBalancer` of ``balance="cost"`` on more than one
    rank, else None."""
    from .balance import BALANCE_MODES, CostBalancer
    if balance not in BALANCE_MODES:
        raise ValueError(f"balance must be one of {BALANCE_MODES}, got {balance!r}")
    if balance != "cost":
        return None
    comm = _world(comm)
    return CostBalancer(comm, int(batch.n_rve)) if comm.size > 1 else None


def _rank_sharing(share_identical, comm):
    """The :class:`~fe2dem.sharing.RankSharing` of ``share_identical`` on more than one
    rank, else None."""
    if not share_identical:
        return None
    comm = _world(comm)
    return RankSharing(comm) if comm.size > 1 else None


def _content_labels(batch) -> np.ndarray:
    """History labels that mean the same on every rank: RVEs with equal
    ``history_label`` (identical states) get a hash of their grains and committed
    state, so that identical RVEs on different ranks have equal labels."""
    lab = np.asarray(batch.history_label)
    out = np.empty(lab.size, np.int64)
    st = batch.committed
    for value in np.unique(lab):           # one per distinct initial state (packing)
        rves = np.flatnonzero(lab == value)
        r = int(rves[0])
        p = slice(batch.poff[r], batch.poff[r + 1])
        c = slice(batch.coff_c[r], batch.coff_c[r] + st.npair[r])
        h = hashlib.blake2b(digest_size=8)
        for a in (*(g[p] for g in batch._record_grains()), *(a[p] for a in st.particle_arrays()),
                  st.pi[c], st.pj[c], st.ft[c], st.h[r], st.T[r:r + 1]):
            h.update(np.ascontiguousarray(a).tobytes())
        out[rves] = np.frombuffer(h.digest(), np.int64)[0]
    return out


def _world(comm):
    """``comm``, or COMM_WORLD if None (mpi4py imported only when asked)."""
    if comm is None:
        from mpi4py import MPI
        comm = MPI.COMM_WORLD
    return comm


class DEMMaterial:
    """Gauss-point material backed by a batch of DEM RVEs.

    Parameters
    ----------
    batch : dem_kernel.RVEBatch
        One RVE per Gauss point, in the order of the macro quadrature arrays.
    skip_tol : float, optional
        Loading (strain and thermal strain, max-norm) below which a Gauss point reuses
        its committed response through the tangent instead of running DEM. 0 (default):
        every point always runs.
    skip_tangent : (m, m) or (n, m, m) array, optional
        Mandel tangent of that extrapolation (default: the RVE's committed Eq. 18 tangent).
    warm_start : bool, optional
        False (default): every ``update`` restarts each RVE from its committed state, so
        the trial is a function of the increment alone (as in the paper). True: after
        the first update of a Newton attempt each RVE continues from its previous trial
        and relaxes only the change of the increment (``RVEBatch.apply(start="trial")``):
        later iterations cost a fraction of the first, but the trial then carries the
        slips of the iterates' path. Measured (docs/performance.md): harmless for the
        near-frictionless hollow disk (mu = 0.001: same errors, half the DEM steps), 12 %
        on the NSR rise of the column's CV case with mu = 0.5.
    jump_tol : float, optional
        Avalanches (docs/cases.md §3): a frictional RVE near a critical state jumps to
        another equilibrium once its increment passes a threshold, so Newton iterates on
        either side of it get responses kilopascals apart and no iteration removes the
        residual. With ``jump_tol > 0``, a point whose trial stress moved between two
        iterates of an attempt by more than ``jump_tol`` times its committed stress
        (norms) beyond what its tangent predicts for the change of strain is marked
        jumped: its RVE then continues from its trial for the rest of the attempt
        (``RVEBatch.apply(start=mask)``, as ``warm_start`` does for every point), so it
        stays on the branch it jumped to and answers the iterates smoothly. The other
        points still restart from their commits. Only in the first attempt of a step
        (or sub-increment): once it fails, the cut attempts run every point from its
        commit (an avalanche still under way kept moving the continued RVEs, and the
        residual rose from one iterate to the next). 0 (default): off. Counted in
        ``jumps`` (and ``last_jumps``, those of the last update: :meth:`rearranged`,
        after which Newton starts its stall and stagnation windows again).
    jump_reach : float, optional
        How far an iterate may move a jumped point and still continue its trial: only
        while its strain increment changed since the last iterate by at most
        ``jump_reach`` times the increment itself (max-norms; default 0.6). A point
        moved further loses its mark and restarts from its commit, and such a move marks
        none: a trial continued through a correction as large as the step carries the
        slips of that excursion (a softened tangent's overshoot), and a stress change
        that follows a large move is no jump. A point may be marked again later in the
        attempt; only its first mark counts in ``jumps`` and :meth:`rearranged` (so
        Newton's restarts of its windows stay bounded). Measured (docs/performance.md
        "Bounding the continuation"): the 2 x 2 constant-volume column at 5 beta0 with
        ``--tangent scaled`` ends stress-free without the bound, at 15.6 kPa with it
        (15.7 kPa restarting every iterate from its commit).
    share_identical : bool, optional
        Compute the RVEs of points with the same history label and the same inputs once
        and copy the result to the others (module docstring). False (default): every
        active point runs its own RVE.
    share_tol : float, optional
        Inputs (displacement-gradient increment components, ``beta * T``) closer than
        this are the same for ``share_identical`` (default 1e-12; 0: bit for bit).
    tangent : {"affine", "relaxed"}, optional
        Tangent in the responses: "affine" (default) the RVE's Eq. 18 stiffness;
        "relaxed" the relaxed consistent tangent of each RVE at its trial (``update``)
        or committed (``committed``) contact state, from its own stiffness matrix
        (``RVEBatch.stiffness_tangent``, disks only; a few ms per 400-disk RVE, no DEM
        steps). An RVE whose relaxed tangent cannot be computed (singular stiffness
        matrix) or is not positive definite keeps its Eq. 18 tangent (counted in
        ``tangent_fallbacks``).
    page_out_idle : bool, optional
        For a batch with ``storage`` (file-backed RVE states, paper §2.3.4): release the
        memory of every RVE at construction and, after each commit, of the RVEs that
        did not run in that step; an RVE is read back from its file when it runs
        again. Only the RVEs at work stay in memory. Default False.
    balance : {"cost", "mesh"}, optional
        Who computes the RVE updates under MPI (module docstring): "cost" (default)
        spreads them over the ranks by their measured cost; "mesh": each rank its own.
    comm : mpi4py communicator, optional
        Ranks that share the updates with ``balance="cost"`` (default COMM_WORLD); all
        of them call ``update`` together.

    Attributes
    ----------
    last_steps : (n,) int
        DEM steps of each point in the last update (0: skipped or served by a copy).
    total_steps, skipped, shared : int
        DEM steps so far; Gauss-point updates served without DEM through the tangent
        (``skip_tol``) and by a copy of an identical point (``share_identical``).

    Notes
    -----
    ``update`` hands the batch the whole increment since the RVE's last commit;
    :meth:`discard` (called by the Newton solver before every attempt) forgets the
    trial, so the first update of an attempt always starts from the committed states.
    """

    def __init__(self, batch, skip_tol: float = 0.0, skip_tangent=None,
                 warm_start: bool = False, share_identical: bool = False,
                 share_tol: float = 1e-12, page_out_idle: bool = False,
                 tangent: str = "affine", balance: str = "cost", comm=None,
                 jump_tol: float = 0.0, jump_reach: float = 0.6):
        if tangent not in ("affine", "relaxed"):
            raise ValueError(f"tangent must be 'affine' or 'relaxed', got {tangent!r}")
        if tangent == "relaxed" and getattr(batch, "kind_name", "disk") != "disk":
            # (disks only: the stiffness matrix of ellipses and of 3D RVEs is not built)
            raise ValueError(f"tangent='relaxed' needs disk RVEs, got {batch.kind_name!r} "
                             "grains (use tangent='affine')")
        self.tangent = tangent
        if tangent == "relaxed" and hasattr(batch, "implicit_tangent"):
            batch.implicit_tangent = True      # a polished / implicit update returns it
        self._balancer = _balancer(balance, comm, batch)
        self._comm = comm
        self.balance = balance
        self.tangent_fallbacks = 0             # relaxed tangents replaced by Eq. 18
        if not (np.isfinite(skip_tol) and skip_tol >= 0):
            raise ValueError(f"skip_tol must be a finite number >= 0, got {skip_tol!r}")
        if not (np.isfinite(jump_tol) and jump_tol >= 0):
            raise ValueError(f"jump_tol must be a finite number >= 0, got {jump_tol!r}")
        self.batch = batch
        self.warm_start = bool(warm_start)
        self.jump_tol = float(jump_tol)
        if not (np.isfinite(jump_reach) and jump_reach > 0):
            raise ValueError(f"jump_reach must be a finite number > 0, got {jump_reach!r}")
        self.jump_reach = float(jump_reach)
        self._unbounded = False                # jump_reach lifted (unbound)
        self.jumps = 0                         # points marked jumped (jump_tol)
        self.last_jumps = 0                    # ... by the last update (rearranged())
        self.share_identical = bool(share_identical)
        if not (np.isfinite(share_tol) and share_tol >= 0):
            raise ValueError(f"share_tol must be a finite number >= 0, got {share_tol!r}")
        self.share_tol = float(share_tol)
        self.n_points = n = int(batch.n_rve)
        #: dimension of the RVEs (2: disks, ellipses; 3: spheres) and of their arrays
        self.dim = d = int(getattr(batch, "dim", 2))
        m = MANDEL_SIZE[d]
        self.beta = float(batch.params.beta)
        self.skip_tol = float(skip_tol)
        self.skip_tangent = None if skip_tangent is None else np.broadcast_to(
            np.asarray(skip_tangent, dtype=float), (n, m, m))
        self.last_steps = np.zeros(n, dtype=np.int64)
        self.total_steps = 0
        self.skipped = 0                       # Gauss-point updates served without DEM
        self.shared = 0                        # ... served by a copy of an identical point
        self.not_converged = 0                 # RVEs of the last update that hit max_steps
        # loading not yet applied to each RVE, and the temperature its state is at
        self._pending = np.zeros((n, d, d))
        self._T_rve = np.array(batch.committed.T, dtype=float)
        self._committed = self._convert(batch.committed_response())
        self._relax_tangent(self._committed, np.ones(n, bool), trial=False)
        self._rve_stress = self._committed.stress.copy()   # stress of each RVE's own state
        # history labels: equal labels = identical RVE, pending load and temperature
        self._sharing = _rank_sharing(self.share_identical, comm)
        self._label = (_content_labels(batch) if self._sharing is not None
                       else np.asarray(batch.history_label).copy() if self.share_identical
                       else np.arange(n))
        self._label_t = self._label             # labels of the current trials
        self._ran = np.zeros(n, bool)           # points run by DEM in this attempt
        self._jumped = np.zeros(n, bool)        # ... that jumped (jump_tol): continued
        self._marked = np.zeros(n, bool)        # ... marked jumped in this attempt
        self._attempts = 0                      # Newton attempts since the last commit
        self._trial = None
        self.page_out_idle = bool(page_out_idle)
        if self.page_out_idle:
            if getattr(batch, "store", None) is None:
                raise ValueError("page_out_idle needs a batch with storage "
                                 "(RVEBatch(..., storage=folder))")
            batch.page_out()

    @staticmethod
    def _convert(r) -> MaterialResponse:
        return MaterialResponse(
            stress=np.asarray(r.stress, dtype=float),
            tangent=tensor_to_mandel(r.tangent),  # Eq. 18, minor-symmetrised
            conductivity=np.asarray(r.conductivity, dtype=float),  # Eq. 13 (docs/physics.md §1)
            heat_capacity=np.asarray(r.heat_capacity, dtype=float),
        )

    def _relax_tangent(self, resp, pts, trial) -> None:
        """``tangent="relaxed"``: replace the Mandel tangent of points ``pts`` by the
        relaxed consistent tangent of their RVEs (trial or committed state); points
        where it is singular or not positive definite keep Eq. 18."""
        if self.tangent != "relaxed" or not np.any(pts):
            return
        D = tensor_to_mandel(self.batch.stiffness_tangent(active=pts, trial=trial))
        ok = pts & (np.asarray(self.batch.stiffness_info.status) == 0)
        ok[ok] = np.linalg.eigvalsh(0.5 * (D[ok] + D[ok].swapaxes(1, 2)))[:, 0] > 0
        self.tangent_fallbacks += int(np.sum(pts & ~ok))
        resp.tangent[ok] = D[ok]

    def committed(self) -> MaterialResponse:
        return self._committed.copy()

    def update(self, grad_du, temperature, active=None) -> MaterialResponse:
        n = self.n_points
        grad_du = self._grad(grad_du)
        temperature = np.ascontiguousarray(temperature, dtype=float).reshape(n)
        total = grad_du + self._pending
        act = np.ones(n, bool) if active is None else np.asarray(active, bool).copy()
        if self.skip_tol > 0:
            load = np.maximum(np.abs(total).max(axis=(1, 2)),
                              np.abs(self.beta * (temperature - self._T_rve)))
            # a point that ran once in this Newton attempt keeps running: an active set
            # that changes between iterations can make Newton cycle between two states
            act &= (load >= self.skip_tol) | self._ran
        previous = self._trial
        jumps = self.jump_tol > 0 and previous is not None
        near = self._near(total, previous[2]) if jumps else None
        if jumps:
            self._jumped &= near           # moved too far: back to the commit (jump_reach)
        # warm start: every point continues its trial; else the jumped ones (none
        # without a previous trial in this attempt: the marks go with it)
        start = "trial" if (self.warm_start and previous is not None) else self._jumped.copy()
        self._trial = None
        run, copied = act, None
        if self.share_identical:
            run, copied, rep, names = self._groups(total, temperature, act, start)
            if self._sharing is not None:
                run = self._sharing.split(names, run)
        if self._balancer is None:
            r = self.batch.apply(total, temperature, active=run, start=start)
        else:
            r = self._balancer.apply(self.batch, total, temperature, run, start)
        if copied is not None:
            if self._sharing is not None:
                self.shared += int(self._sharing.deliver(self.batch, r, total).size)
            dst = np.flatnonzero(copied)
            if dst.size:
                src = rep[dst]
                self.batch.copy_trial(src, dst)
                for a in (r.stress, r.tangent, r.conductivity, r.heat_capacity,
                          r.converged, r.unbalanced, r.status):
                    a[dst] = a[src]
                r.steps[dst] = 0
            self._label_t = names
        status = np.asarray(r.status)
        if np.any(status == STATUS_UNSTABLE):
            self.batch.discard()
            # the DEM exploded: a failure of this trial, not a result (Newton cuts the step)
            raise FloatingPointError(
                f"DEM unstable at {int(np.sum(status == STATUS_UNSTABLE))} Gauss point(s) "
                "(overlap above a quarter of the centre distance or NaN): the strain or "
                "temperature increment is too large for the RVE")
        if copied is not None:
            self.shared += int(copied.sum())
        self.not_converged = int(np.sum(act & ~np.asarray(r.converged)))
        resp = self._convert(r)
        self._relax_tangent(resp, act, trial=True)
        idle = ~act
        if np.any(idle):
            self._extrapolate(resp, idle, total, temperature)
            self.skipped += int(idle.sum())
        self.last_jumps = 0
        if jumps and self._attempts <= 1:
            self._mark_jumps(resp, previous, act & near, total)
        self._trial = (resp, act, total, temperature)
        self._ran |= act
        self.last_steps = np.asarray(r.steps)
        self.total_steps += int(np.sum(r.steps))
        return resp.copy()

    def _groups(self, total, temperature, act, start):
        """Groups of identical points (``share_identical``): one representative per
        (label, active, input bit for bit or within ``share_tol``); a continued trial
        (warm start) carries the labels of the last update. Returns (points to run,
        points copied, each point's representative, each point's group name: a hash
        of its key, the same on every rank, and its label after a commit)."""
        n = self.n_points
        cont = np.broadcast_to(np.asarray(start == "trial") if isinstance(start, str)
                               else start, (n,))
        base = np.where(cont, self._label_t, self._label)
        if self.share_tol > 0:          # equal within share_tol (round-off of assembly)
            qg = np.rint(total.reshape(n, -1) / self.share_tol).astype(np.int64)
            qT = np.rint(temperature * (self.beta if self.beta > 0 else 1.0)
                         / self.share_tol).astype(np.int64)
        else:                           # bit for bit
            qg, qT = total.reshape(n, -1).view(np.int64), temperature.view(np.int64)
        key = np.concatenate([base[:, None], act[:, None].astype(np.int64), qg,
                              qT[:, None]], axis=1)
        _, first, group = np.unique(key, axis=0, return_index=True, return_inverse=True)
        rep = first[group.reshape(n)]
        copied = act & (rep != np.arange(n))
        return act & ~copied, copied, rep, row_hash(key)

    def unbound(self, on: bool) -> bool:
        """Continue jumped points however far an iterate moves them (``on``), or within
        ``jump_reach`` again; True if that changes the updates (``jump_tol`` is on).
        ``NewtonOptions(unbound_fallback=True)``: the rest of a step that failed with
        the bound."""
        changes = self.jump_tol > 0 and self._unbounded != bool(on)
        self._unbounded = bool(on)
        return changes

    def _near(self, total, previous_total) -> np.ndarray:
        """The points whose increment moved since the previous iterate by at most
        ``jump_reach`` times itself (max-norms): those a jump may continue (all of them
        while :meth:`unbound`)."""
        if self._unbounded:
            return np.ones(total.shape[0], bool)
        move = np.abs(total - previous_total).max(axis=(1, 2))
        return move <= self.jump_reach * np.abs(total).max(axis=(1, 2))

    def _mark_jumps(self, resp, previous, act, total) -> None:
        """Mark the points whose stress jumped between the ``previous`` trial and
        ``resp`` (see ``jump_tol``): ``|sigma - sigma_prev - D_prev : d eps| >
        jump_tol |sigma_committed|``."""
        p_resp, p_act, p_total, _ = previous
        pts = np.flatnonzero(act & p_act & ~self._jumped)
        if pts.size == 0:
            return
        de = total[pts] - p_total[pts]
        de = stress_to_mandel(0.5 * (de + de.swapaxes(1, 2)))
        pred = p_resp.stress[pts] + mandel_to_stress(
            np.einsum("nab,nb->na", p_resp.tangent[pts], de))
        dev = np.linalg.norm((resp.stress[pts] - pred).reshape(pts.size, -1), axis=1)
        scale = np.linalg.norm(self._committed.stress[pts].reshape(pts.size, -1), axis=1)
        new = pts[dev > self.jump_tol * scale]
        first = int(np.sum(~self._marked[new]))      # a point marked again is no new jump
        self._jumped[new] = True
        self._marked[new] = True
        self.jumps += first
        self.last_jumps = first
        self.batch.timers.count("rve_jumps", first)

    def _extrapolate(self, resp, pts, total, temperature, tangent=None):
        """Response at points ``pts`` through the tangent, without DEM:
        ``sigma = sigma_rve + D : (eps - beta dT I)`` (the RVE's free thermal strain is
        exactly ``beta dT I``: every length of the packing scales with Eq. 16)."""
        if tangent is None:
            tangent = self._committed.tangent if self.skip_tangent is None else self.skip_tangent
        m = MANDEL_SIZE[self.dim]
        D = np.broadcast_to(tangent, (self.n_points, m, m))[pts]
        eps = 0.5 * (total[pts] + total[pts].swapaxes(1, 2))
        e = stress_to_mandel(eps)
        e -= self.beta * (temperature[pts] - self._T_rve[pts])[:, None] * _I_MANDEL[self.dim]
        resp.stress[pts] = self._rve_stress[pts] + mandel_to_stress(np.einsum("nab,nb->na", D, e))
        resp.tangent[pts] = D

    def predict(self, grad_du, temperature, tangent=None) -> MaterialResponse:
        """Extrapolated response of every point (no DEM run, nothing to commit): the
        predictor of ``MechanicsProblem(predictor=True)``.

        Parameters
        ----------
        grad_du, temperature : as for :meth:`update`
        tangent : (m, m) or (n, m, m) Mandel array, optional
            Tangent of the extrapolation (the solver passes its Newton tangent); default
            as for skipped points (``skip_tangent`` or the committed Eq. 18 tangent).
        """
        n = self.n_points
        grad_du = self._grad(grad_du)
        temperature = np.ascontiguousarray(temperature, dtype=float).reshape(n)
        self._forget_trial()
        resp = self._committed.copy()
        self._extrapolate(resp, np.ones(n, bool), grad_du + self._pending, temperature,
                          tangent)
        return resp

    def _grad(self, grad_du) -> np.ndarray:
        """``grad_du`` as (n, d, d), refused in one line if it has another dimension."""
        g = np.ascontiguousarray(grad_du, dtype=float)
        n, d = self.n_points, self.dim
        if g.size != n * d * d:
            raise ValueError(f"DEMMaterial of {d}D RVEs: grad_du must be ({n}, {d}, {d}), "
                             f"got shape {g.shape}")
        return g.reshape(n, d, d)

    def attempt_mark(self):
        """What an :meth:`update` depends on besides its inputs, within one Newton
        attempt: the points that ran DEM so far (with ``skip_tol`` they keep running).
        :meth:`rewind` to it before updating at an earlier iterate again reproduces that
        iterate's update bit for bit.

        None with ``warm_start`` once the attempt has a trial: the next update continues
        it, and no later update can repeat it (each continues the last trial, and the
        slips of the iterates' path pile up in it); the same once a point has jumped
        (``jump_tol``)."""
        if self._trial is not None and (self.warm_start or self._jumped_anywhere()):
            return None
        return self._ran.copy()

    def rearranged(self) -> int:
        """The points of this process marked jumped by the last :meth:`update`
        (``jump_tol``: an avalanche that went over to another branch in this iterate);
        Newton restarts its stall and stagnation windows after such an iterate."""
        return self.last_jumps

    def _jumped_anywhere(self) -> bool:
        """Has a point jumped in this attempt, on any rank (the solver's choice of
        iterate to go back to is collective)?"""
        if self.jump_tol == 0.0:
            return False
        from mpi4py import MPI
        self._comm = _world(self._comm)
        return bool(self._comm.allreduce(bool(self._jumped.any()), op=MPI.LOR))

    def rewind(self, mark) -> None:
        """Back to an :meth:`attempt_mark` of the current attempt: the next update
        starts from the committed states, as the marked one did (with ``warm_start``
        only the attempt's first update has a mark)."""
        self._ran[:] = mark
        self._jumped[:] = False
        self._trial = None
        self.last_jumps = 0

    def trial_snapshot(self):
        """The trial of the last :meth:`update` (the RVEs' trial states and responses,
        the adapter's trial and marks) as an in-memory copy, or None before the first
        update of an attempt: :meth:`restore_trial` makes it the trial again.

        None with ``warm_start`` too: there every iterate after the first continues a
        trial, and a copy at each new best would cost the trial's memory and a copy of
        it per iterate on runs of millions of grains (the solver then ends such an
        attempt at its last iterate). With ``jump_tol`` the copies are taken only once a
        point has jumped (``attempt_mark`` None), one trial's worth of memory."""
        if self._trial is None or self.warm_start:
            return None
        resp, act, total, temperature = self._trial
        return (self.batch.trial_snapshot(),
                (resp.copy(), act.copy(), total.copy(), temperature.copy()),
                self._ran.copy(), self._jumped.copy(), np.array(self._label_t, copy=True))

    def restore_trial(self, snap) -> bool:
        """Back to a :meth:`trial_snapshot` of this attempt, bit for bit; False if the
        batch cannot (its pair lists grew since)."""
        rves, (resp, act, total, temperature), ran, jumped, label = snap
        if not self.batch.restore_trial(rves):
            return False
        self._trial = (resp.copy(), act.copy(), total.copy(), temperature.copy())
        self._ran[:] = ran
        self._jumped[:] = jumped
        self._label_t = label.copy()
        return True

    def discard(self) -> None:
        """Forget the trial: nothing to commit, the next update starts from the committed
        RVE states. Newton calls it before every attempt: a second attempt since the
        last commit (the first failed and the increment was cut) continues no jumped
        point (``jump_tol``): the noise-floor tests take over."""
        self._attempts += 1
        self._forget_trial()

    def _forget_trial(self) -> None:
        self.batch.discard()
        self.last_jumps = 0
        self._ran[:] = False
        self._jumped[:] = False
        self._marked[:] = False
        self._trial = None

    def commit(self) -> None:
        if self._trial is None:
            return
        resp, act, total, temperature = self._trial
        self.batch.commit()
        if self.page_out_idle:        # the points that did no work in this attempt
            self.batch.page_out(np.flatnonzero(~self._ran))
        self._rve_stress[act] = resp.stress[act]
        self._pending[act] = 0.0
        self._pending[~act] = total[~act]
        self._T_rve[act] = temperature[act]
        self._label = self._label_t
        self._committed = resp
        self._ran[:] = False
        self._jumped[:] = False
        self._marked[:] = False
        self._attempts = 0
        self._trial = None

    def outputs(self) -> dict[str, np.ndarray]:
        return dict(self.batch.outputs())

    # -- checkpoints (fe2dem.checkpoint) ---------------------------------------------
    _ARRAYS = ("_pending", "_T_rve", "_rve_stress", "_label")

    def state(self) -> dict[str, np.ndarray]:
        """Adapter arrays of the committed state; the RVEs go through :meth:`save`
        (their own HDF5 file, ``RVEBatch.save_state``)."""
        c = self._committed
        out = {name: getattr(self, name).copy() for name in self._ARRAYS}
        out.update(stress=c.stress, tangent=c.tangent, conductivity=c.conductivity,
                   heat_capacity=c.heat_capacity)
        return out

    def set_state(self, state: dict) -> None:
        if state["_pending"].shape[0] != self.n_points:
            raise ValueError(f"checkpoint holds {state['_pending'].shape[0]} Gauss points, "
                             f"this material {self.n_points}")
        state = dict(state)
        state.setdefault("_label", np.arange(self.n_points))   # older checkpoints: none shared
        for name in self._ARRAYS:
            setattr(self, name, np.array(state[name], copy=True))
        self._committed = MaterialResponse(*(np.array(state[k], copy=True) for k in
                                             ("stress", "tangent", "conductivity",
                                              "heat_capacity")))
        self._label_t = self._label
        self._ran = np.zeros(self.n_points, bool)
        self._jumped = np.zeros(self.n_points, bool)
        self._marked = np.zeros(self.n_points, bool)
        self._attempts = 0
        self._trial = None

    def snapshot(self):
        """In-memory copy of the committed state, adapter and RVEs (see
        :meth:`restore`)."""
        state = {k: np.array(v, copy=True) for k, v in self.state().items()}
        return state, self.batch.snapshot()

    def restore(self, snap) -> None:
        """Return to a :meth:`snapshot`, bit for bit: the solver undoes the committed
        sub-increments of a load step that failed. The work counters
        (``total_steps`` ...) keep counting the work that was done."""
        state, rves = snap
        self.batch.restore(rves)
        self.set_state(state)
        if self.page_out_idle:
            self.batch.page_out()

    def use_timers(self, timers) -> None:
        """The batch's DEM, homogenisation and tangents are timed by ``timers``."""
        self.batch.timers = timers

    def memory_bytes(self) -> int:
        """Bytes of the batch's arrays (``RVEBatch.memory_bytes``)."""
        return self.batch.memory_bytes()

    def save(self, path) -> None:
        """Write the committed RVE states (positions, contacts, histories) to ``path``
        (the door's optional ``save``: checkpoints)."""
        self.batch.save_state(path)

    def load(self, path) -> None:
        """Replace the batch by the one saved in ``path`` by :meth:`save` (same number
        of RVEs)."""
        from dem_kernel import RVEBatch
        store = getattr(self.batch, "store", None)
        batch = RVEBatch.load_state(path, storage=None if store is None else store.root)
        if batch.n_rve != self.n_points:
            raise ValueError(f"checkpoint holds {batch.n_rve} RVEs, this material "
                             f"{self.n_points}")
        self.batch = batch
        if self.page_out_idle:
            batch.page_out()


class PrescribedThermal(DEMMaterial):
    """DEM RVEs for the mechanics with prescribed thermal properties: conductivity
    ``k I`` and heat capacity ``rho c`` at every Gauss point, in place of the RVEs'
    Eq. 13 conductivity and grain heat capacity. The paper's bar (§3.1) imposes
    k / (rho c) = 1 m^2/s this way (the defaults).

    Parameters
    ----------
    batch : dem_kernel.RVEBatch or RVEBatch3D
    conductivity : float
        ``k`` > 0, W/(m K).
    heat_capacity : float
        ``rho c`` > 0, J/(m^3 K).
    **options
        As for :class:`DEMMaterial`.
    """

    def __init__(self, batch, conductivity: float = 1.0, heat_capacity: float = 1.0,
                 **options):
        if not (conductivity > 0 and heat_capacity > 0):
            raise ValueError(f"conductivity and heat_capacity must be > 0, got "
                             f"{conductivity!r} and {heat_capacity!r}")
        self._k, self._rho_c = float(conductivity), float(heat_capacity)
        super().__init__(batch, **options)

    def committed(self) -> MaterialResponse:
        r = super().committed()
        r.conductivity[:] = self._k * np.eye(r.conductivity.shape[-1])
        r.heat_capacity[:] = self._rho_c
        return r
