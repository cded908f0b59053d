"""Identical Gauss points shared across MPI ranks (``DEMMaterial(share_identical=True)``).

Within a rank, points whose RVEs are identical (same history label, same load, bit for
bit or within ``share_tol``) run one RVE update and copy it (``RVEBatch.copy_trial``).
Points on *different* ranks can be identical too — the bar of ``demos/bar_1d.py`` is 1D,
and a mesh partition cut along it gives every rank a copy of each cross-section — and
without this module each rank would compute its own copy. :class:`RankSharing` makes
one update serve all ranks:

1. each rank names the representatives of its own groups by a 64-bit hash of their
   keys (:func:`row_hash`; the history labels are such hashes too, so equal histories
   have equal labels on every rank), and all ranks gather all names (``allgather``);
2. a name held by several ranks is computed by the lowest of them only; the others
   leave those points out of the update (:meth:`RankSharing.split`);
3. after the update, each computing rank sends the result record of the point
   (:mod:`dem_kernel.records`: trial state, response, outputs) to every other rank
   holding the name, in one ``Alltoallv``, and they write it into their batches as if
   they had computed it (:meth:`RankSharing.deliver`); their local copies follow.

The copies report 0 DEM steps, as local copies do; results are those of the serial run
to within ``share_tol`` (which point of a group is its representative may change with
the rank count).
"""

from __future__ import annotations

import numpy as np

from dem_kernel import records

from .balance import _send, take_into

_MIX = (np.uint64(0xBF58476D1CE4E5B9), np.uint64(0x94D049BB133111EB))


def _splitmix(x):
    """The finaliser of splitmix64 (an invertible mixing of 64-bit integers)."""
    x = (x ^ (x >> np.uint64(30))) * _MIX[0]
    x = (x ^ (x >> np.uint64(27))) * _MIX[1]
    return x ^ (x >> np.uint64(31))


def row_hash(rows) -> np.ndarray:
    """(n,) int64 hash of each row of the int64 array ``rows`` (n, k): equal rows give
    equal hashes on every process; different rows collide with probability ~ 2**-64."""
    rows = np.ascontiguousarray(rows, dtype=np.int64).view(np.uint64)
    h = np.full(rows.shape[0], np.uint64(0x9E3779B97F4A7C15))
    with np.errstate(over="ignore"):
        for c in range(rows.shape[1]):
            h = _splitmix(h ^ rows[:, c]) + np.uint64(c + 1)
    return h.view(np.int64)


class RankSharing:
    """One RVE update per group of identical points over the ranks of ``comm`` (module
    doc); collective: every rank calls :meth:`split` and :meth:`deliver` for every
    update.

    Attributes
    ----------
    received : int
        Points of this rank served by another rank's update so far.
    """

    def __init__(self, comm):
        self.comm = comm
        self.received = 0
        self._plan = None

    def split(self, names, run) -> np.ndarray:
        """``run`` (n,) bool (this rank's representatives) less the ones another rank
        computes; ``names`` (n,) int64 their group names (:func:`row_hash`, distinct
        within a rank)."""
        comm, me = self.comm, self.comm.rank
        mine = np.flatnonzero(run)
        every = comm.allgather(np.ascontiguousarray(names[mine], np.int64))
        sizes = [a.size for a in every]
        rank_of = np.repeat(np.arange(comm.size), sizes)
        allnames = np.concatenate(every)
        # rank-major order: the first occurrence of a name is on its lowest rank
        _, first, inv = np.unique(allnames, return_index=True, return_inverse=True)
        owner = rank_of[first][inv.reshape(-1)]
        lo = int(np.sum(sizes[:me]))
        mine_owner = owner[lo:lo + mine.size]
        receive = mine[mine_owner != me]
        # for each other rank, the points of this rank it receives, in its own order
        sorter = np.argsort(names[mine], kind="stable")
        want = (owner == me) & (rank_of != me)
        pos = np.searchsorted(names[mine][sorter], allnames[want])
        send_pts = mine[sorter[pos]] if pos.size else np.zeros(0, np.int64)
        dest = rank_of[want]
        self._plan = (send_pts, dest, receive, mine_owner[mine_owner != me])
        out = run.copy()
        out[receive] = False
        return out

    def deliver(self, batch, resp, grad_du) -> np.ndarray:
        """Send the results of this rank's points that other ranks share and write the
        ones received into ``batch`` and ``resp`` (after the update); returns the points
        served from elsewhere."""
        send_pts, dest, receive, sender = self._plan
        comm = self.comm
        hdr, buf, lens = records.pack_results(batch, send_pts)
        r_hdr, r_buf, _ = _send(comm, hdr, buf, lens, dest, comm.size)
        # records arrive by sending rank, each in the order of this rank's own list
        got = receive[np.argsort(sender, kind="stable")]
        r_hdr[:, records.RESULT_STEPS] = 0     # the copies ran no steps here
        take_into(resp, batch, got, grad_du, r_hdr, r_buf)
        self.received += got.size
        self._plan = None
        return got
