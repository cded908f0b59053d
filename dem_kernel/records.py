"""Per-RVE records of an ``RVEBatch``: RVE updates run by another process.

``fe2dem.balance`` hands the update of an RVE to a process that does not hold it. A
*work record* carries all that process needs: the RVE's grains, its committed state,
its trial state where the update continues it (``apply(start="trial")``), and its load.
The process builds a batch of its guests from the records it received
(:func:`guest_batch`), runs ``apply`` on it, and sends back a *result record* per RVE
(:func:`pack_results`): trial state, response, outputs, steps and status, which
:func:`take_results` writes into the owner's batch as if it had run ``apply`` itself.
The DEM of an RVE does not depend on the other RVEs of its batch, so the result is bit
for bit the owner's own (``tests/dem/test_records.py``).

Records are float64 vectors (integers, exact below 2**53) laid out RVE by RVE, so that
the records of any RVEs concatenate: a buffer received from several processes is one
stream. An (m, k) int64 *header* per batch of records gives their lengths. Disk and
superellipse batches (2D); not :class:`dem_kernel.RVEBatch3D`.
"""
from __future__ import annotations

import numpy as np

from .geometry import KIND_DISK
from .state import MechState, pair_dtype

#: work header columns: particles, pair slots, committed pairs, trial pairs, continued
WORK_HEADER = 5
#: result header columns: particles, trial pairs, status, steps
RESULT_HEADER = 4
_RVE_WORK = 24      # z_p solid_area_ref dt skin dt_crit | h_c T_c | g T | h_t T_t g_trial


def span(off, length) -> np.ndarray:
    """Flat indices ``off[i] + 0 .. length[i] - 1`` of every entry, concatenated."""
    length = np.asarray(length, np.int64).reshape(-1)
    end = np.cumsum(length)
    if end.size == 0 or end[-1] == 0:
        return np.zeros(0, np.int64)
    return np.repeat(np.asarray(off, np.int64).reshape(-1) - end + length, length) + \
        np.arange(int(end[-1]))


class Layout:
    """Offsets of the fields of consecutive records: ``lengths`` (m, F) int counts
    of field f in record i; record i starts at ``start[i]``."""

    def __init__(self, lengths):
        self.lengths = np.asarray(lengths, np.int64)
        self.record = self.lengths.sum(axis=1)
        self.start = np.concatenate([[0], np.cumsum(self.record)]).astype(np.int64)
        self.field = self.start[:-1, None] + np.cumsum(self.lengths, axis=1) - self.lengths
        self.size = int(self.start[-1])

    def index(self, f: int) -> np.ndarray:
        """Buffer indices of field ``f`` of every record, record by record."""
        return span(self.field[:, f], self.lengths[:, f])


def _grain_columns(batch) -> int:
    return 4 if batch.kind == KIND_DISK else 6


def _work_layout(header, k_grains) -> Layout:
    n, _, m_c, m_t, cont = np.asarray(header, np.int64).reshape(-1, WORK_HEADER).T
    return Layout(np.stack([k_grains * n, 3 * n, 3 * n * cont, 3 * m_c, 3 * m_t,
                            np.full_like(n, _RVE_WORK)], axis=1))


def _per_rve_fields(batch):
    """(dict, key, width) of the response and outputs arrays, in a fixed order."""
    return [(d, k, int(np.prod(d[k].shape[1:]))) for d in (batch._resp_t, batch._out_t)
            for k in sorted(d)]


def _result_layout(header, width) -> Layout:
    n, m_t = np.asarray(header, np.int64).reshape(-1, RESULT_HEADER).T[:2]
    return Layout(np.stack([3 * n, 3 * m_t, np.full_like(n, width)], axis=1))


def _state_rows(st, pidx):
    return np.column_stack([st.s[pidx], st.th[pidx]])


def _pair_rows(st, cidx):
    return np.column_stack([st.pi[cidx], st.pj[cidx], st.ft[cidx]])


def pack_work(batch, rves, grad_du, temperature, cont):
    """Work records of RVEs ``rves`` of ``batch`` under loads ``grad_du`` (n, 2, 2),
    ``temperature`` (n,); ``cont`` (n,) bool: the RVE continues from its trial state.
    Returns (header (m, 5) int64, buffer float64, record lengths (m,))."""
    rves = np.asarray(rves, np.int64)
    n = np.diff(batch.poff)[rves]
    cap = np.diff(batch.coff)[rves]
    c, t = batch.committed, batch.trial
    cf = np.asarray(cont, bool)[rves].astype(np.int64)
    header = np.stack([n, cap, c.npair[rves], t.npair[rves] * cf, cf], axis=1)
    k = _grain_columns(batch)
    lay = _work_layout(header, k)
    buf = np.zeros(lay.size)
    pidx = span(batch.poff[rves], n)
    cols = [batch.rx, batch.reach_ref, batch.invm, batch.invI]
    if k == 6:
        cols += [batch.ry, batch.ep]
    buf[lay.index(0)] = np.column_stack([a[pidx] for a in cols]).ravel()
    buf[lay.index(1)] = _state_rows(c, pidx).ravel()
    buf[lay.index(2)] = _state_rows(t, span(batch.poff[rves], n * cf)).ravel()
    buf[lay.index(3)] = _pair_rows(c, span(batch.coff_c[rves], header[:, 2])).ravel()
    buf[lay.index(4)] = _pair_rows(t, span(batch.coff[rves], header[:, 3])).ravel()
    m = rves.size
    buf[lay.index(5)] = np.concatenate([
        np.stack([batch.z_p[rves], batch.solid_area_ref[rves], batch.dt[rves],
                  batch.skin[rves], batch.dt_crit[rves]], axis=1),
        c.h[rves].reshape(m, 4), c.T[rves, None],
        np.asarray(grad_du, float)[rves].reshape(m, 4),
        np.asarray(temperature, float)[rves, None],
        t.h[rves].reshape(m, 4), t.T[rves, None], batch._g_trial[rves].reshape(m, 4)],
        axis=1).ravel()
    return header, buf, lay.record


def _fill_state(st, poff, coff, rves_n, rows, pair_rows, npair):
    """Write state rows (s, th) and pair rows (pi, pj, ft) of RVEs with ``rves_n``
    particles and ``npair`` pairs at offsets ``poff``, ``coff``."""
    pidx = span(poff, rves_n)
    st.s[pidx] = rows[:, :2]
    st.th[pidx] = rows[:, 2]
    cidx = span(coff, npair)
    st.pi[cidx] = pair_rows[:, 0].astype(st.pi.dtype)
    st.pj[cidx] = pair_rows[:, 1].astype(st.pj.dtype)
    st.ft[cidx] = pair_rows[:, 2]


def guest_batch(template, header, buf):
    """A batch of the RVEs of work records (:func:`pack_work`), with the parameters,
    grain kind and timers of ``template`` (a batch of the same material). Returns
    (batch, grad_du (m, 2, 2), temperature (m,)); ``batch._dirty`` flags the RVEs
    that continue from their trial state (run it with ``apply(start="trial")``)."""
    header = np.asarray(header, np.int64).reshape(-1, WORK_HEADER)
    k = _grain_columns(template)
    lay = _work_layout(header, k)
    n, cap, m_c, m_t, cont = header.T
    m = header.shape[0]
    b = object.__new__(type(template))
    b.params, b.kind, b.kind_name = template.params, template.kind, template.kind_name
    b.timers, b.store, b._zeros = template.timers, None, np.zeros
    b.n_rve = m
    b.poff = np.concatenate([[0], np.cumsum(n)]).astype(np.int64)
    b.coff = np.concatenate([[0], np.cumsum(cap)]).astype(np.int64)       # the owner's
    b.coff_c = np.concatenate([[0], np.cumsum((1.1 * m_c).astype(np.int64) + 16)])
    b.n_particles = N = int(b.poff[-1])
    b.pair_dtype = pair_dtype(int(n.max()))
    g = buf[lay.index(0)].reshape(N, k)
    b.rx, b.reach_ref, b.invm, b.invI = (np.ascontiguousarray(g[:, i]) for i in range(4))
    b.ry, b.ep = ((np.ascontiguousarray(g[:, 4]), np.ascontiguousarray(g[:, 5])) if k == 6
                  else (np.zeros(1), np.ones(1)))
    rv = buf[lay.index(5)].reshape(m, _RVE_WORK)
    b.z_p, b.solid_area_ref, b.dt, b.skin, b.dt_crit = (rv[:, i].copy() for i in range(5))
    b.committed, b.trial = (MechState(N, int(off[-1]), m, with_velocity=False,
                                      pairs=b.pair_dtype) for off in (b.coff_c, b.coff))
    _fill_state(b.committed, b.poff[:-1], b.coff_c[:-1], n, buf[lay.index(1)].reshape(-1, 3),
                buf[lay.index(3)].reshape(-1, 3), m_c)
    b.committed.npair[:] = m_c
    b.committed.h[:] = rv[:, 5:9].reshape(m, 2, 2)
    b.committed.T[:] = rv[:, 9]
    _fill_state(b.trial, b.poff[:-1], b.coff[:-1], n * cont, buf[lay.index(2)].reshape(-1, 3),
                buf[lay.index(4)].reshape(-1, 3), m_t)
    b.trial.npair[:] = m_t
    b.trial.h[:] = rv[:, 15:19].reshape(m, 2, 2)
    b.trial.T[:] = rv[:, 19]
    b._alloc_load()
    b._alloc_implicit()
    b._alloc_work()
    b._g_trial[:] = rv[:, 20:24].reshape(m, 2, 2)
    b._resp_c, b._resp_t = b._empty_response(), b._empty_response()
    b._out_c, b._out_t = b._empty_outputs(), b._empty_outputs()
    b._dirty = cont.astype(bool)
    b.history_label = np.arange(m, dtype=np.int64)
    b._next_label = m
    return b, rv[:, 10:14].reshape(m, 2, 2).copy(), rv[:, 14].copy()


def pack_results(guest):
    """Result records of every RVE of a batch after its ``apply``: (header (m, 4)
    int64, buffer float64, record lengths (m,))."""
    m = guest.n_rve
    n = np.diff(guest.poff)
    t = guest.trial
    fields = _per_rve_fields(guest)
    width = 6 + sum(w for _, _, w in fields)
    header = np.stack([n, t.npair, guest._status, guest._steps], axis=1).astype(np.int64)
    lay = _result_layout(header, width)
    buf = np.zeros(lay.size)
    buf[lay.index(0)] = _state_rows(t, np.arange(guest.n_particles)).ravel()
    buf[lay.index(1)] = _pair_rows(t, span(guest.coff[:-1], t.npair)).ravel()
    buf[lay.index(2)] = np.concatenate(
        [t.h.reshape(m, 4), t.T[:, None], guest._ratio[:, None]]
        + [d[key].reshape(m, w) for d, key, w in fields], axis=1).ravel()
    return header, buf, lay.record


def take_results(batch, rves, grad_du, header, buf) -> None:
    """Write result records (:func:`pack_results`, in the order of ``rves``) into
    ``batch``: trial states, responses, outputs, steps, status and the load
    ``grad_du`` (n, 2, 2) of its last update; the RVEs then have a trial to commit.
    Call after the batch's own ``apply`` of the update (which resets what it did
    not compute). Pair lists grow where a result needs more slots."""
    rves = np.asarray(rves, np.int64)
    if rves.size == 0:
        return
    header = np.asarray(header, np.int64).reshape(-1, RESULT_HEADER)
    n, m_t, status, steps = header.T
    while np.any(m_t > np.diff(batch.coff)[rves]):
        batch._grow_pairs()
    fields = _per_rve_fields(batch)
    width = 6 + sum(w for _, _, w in fields)
    lay = _result_layout(header, width)
    t = batch.trial
    _fill_state(t, batch.poff[rves], batch.coff[rves], n, buf[lay.index(0)].reshape(-1, 3),
                buf[lay.index(1)].reshape(-1, 3), m_t)
    t.npair[rves] = m_t
    m = rves.size
    rv = buf[lay.index(2)].reshape(m, width)
    t.h[rves] = rv[:, :4].reshape(m, 2, 2)
    t.T[rves] = rv[:, 4]
    batch._ratio[rves] = rv[:, 5]
    col = 6
    for d, key, w in fields:
        d[key][rves] = rv[:, col:col + w].reshape((m,) + d[key].shape[1:])
        col += w
    batch._status[rves] = status
    batch._steps[rves] = steps
    batch._g_trial[rves] = np.asarray(grad_du, float)[rves]
    batch._dirty[rves] = True
    batch.implicit_info["implicit"][rves] = False    # their tangents stayed with the guest
