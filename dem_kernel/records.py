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
stream. An (m, k) int64 *header* per batch of records gives their lengths. Disk,
superellipse (:class:`dem_kernel.RVEBatch`) and sphere (:class:`dem_kernel.RVEBatch3D`)
batches: what a record holds per grain, per pair and per RVE is the batch class's
(``_record_grains``, ``_record_rves``, the states' ``particle_arrays``), and a guest
batch is built by the class's own ``_guest``.
"""
from __future__ import annotations

import numpy as np


#: work header columns: particles, pair slots, committed pairs, trial pairs, continued
WORK_HEADER = 5
#: result header columns: particles, trial pairs, status, steps
RESULT_HEADER = 4
#: the result header's column of the DEM steps
RESULT_STEPS = 3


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


def _width(a) -> int:
    """Columns of one row of ``a`` (entries per particle, pair or RVE)."""
    return int(np.prod(a.shape[1:]))


class _Widths:
    """Columns of the records of a batch's class: per grain (its constants, its state:
    ``particle_arrays``), per pair (i, j, tangential force) and per RVE (constants and
    the work fields h_c T_c | g T | h_t T_t g_trial, d x d matrices)."""

    def __init__(self, batch):
        st = batch.trial
        d2 = batch.dim ** 2
        self.d2 = d2
        self.grain = len(batch._record_grains())
        self.state = sum(_width(a) for a in st.particle_arrays())
        self.pair = 2 + _width(st.ft)
        self.consts = len(batch._record_rves())
        self.rve = self.consts + 4 * d2 + 3


def _work_layout(header, w: _Widths) -> Layout:
    n, _, m_c, m_t, cont = np.asarray(header, np.int64).reshape(-1, WORK_HEADER).T
    return Layout(np.stack([w.grain * n, w.state * n, w.state * n * cont, w.pair * m_c,
                            w.pair * m_t, np.full_like(n, w.rve)], axis=1))


def _per_rve_fields(batch):
    """(dict, key, width) of the response and outputs arrays, in a fixed order."""
    return [(d, k, _width(d[k])) for d in (batch._resp_t, batch._out_t) for k in sorted(d)]


def _result_layout(header, w: _Widths, fields) -> Layout:
    """Layout of result records: trial state, trial pairs, and per RVE its cell, T, the
    unbalanced ratio and the response and output ``fields`` (:func:`_per_rve_fields`)."""
    n, m_t = np.asarray(header, np.int64).reshape(-1, RESULT_HEADER).T[:2]
    width = w.d2 + 2 + sum(k for _, _, k in fields)
    return Layout(np.stack([w.state * n, w.pair * m_t, np.full_like(n, width)], axis=1))


def _state_rows(st, pidx):
    return np.column_stack([a[pidx].reshape(pidx.size, _width(a))
                            for a in st.particle_arrays()])


def _pair_rows(st, cidx):
    return np.column_stack([st.pi[cidx], st.pj[cidx],
                            st.ft[cidx].reshape(cidx.size, _width(st.ft))])


def _columns(rv, widths):
    """Split the per-RVE rows ``rv`` (m, k) into consecutive fields of ``widths``."""
    out, col = [], 0
    for w in widths:
        out.append(rv[:, col:col + w])
        col += w
    return out


def pack_work(batch, rves, grad_du, temperature, cont):
    """Work records of RVEs ``rves`` of ``batch`` under loads ``grad_du`` (n, d, d),
    ``temperature`` (n,); ``cont`` (n,) bool: the RVE continues from its trial state.
    Returns (header (m, 5) int64, buffer float64, record lengths (m,))."""
    rves = np.asarray(rves, np.int64)
    n = np.diff(batch.poff)[rves]
    cap = np.diff(batch.coff)[rves]
    c, t = batch.committed, batch.trial
    cf = np.asarray(cont, bool)[rves].astype(np.int64)
    header = np.stack([n, cap, c.npair[rves], t.npair[rves] * cf, cf], axis=1)
    w = _Widths(batch)
    lay = _work_layout(header, w)
    buf = np.zeros(lay.size)
    pidx = span(batch.poff[rves], n)
    buf[lay.index(0)] = np.column_stack([a[pidx] for a in batch._record_grains()]).ravel()
    buf[lay.index(1)] = _state_rows(c, pidx).ravel()
    buf[lay.index(2)] = _state_rows(t, span(batch.poff[rves], n * cf)).ravel()
    buf[lay.index(3)] = _pair_rows(c, span(batch.coff_c[rves], header[:, 2])).ravel()
    buf[lay.index(4)] = _pair_rows(t, span(batch.coff[rves], header[:, 3])).ravel()
    m, d2 = rves.size, w.d2
    buf[lay.index(5)] = np.concatenate([
        np.stack([a[rves] for a in batch._record_rves()], axis=1),
        c.h[rves].reshape(m, d2), c.T[rves, None],
        np.asarray(grad_du, float)[rves].reshape(m, d2),
        np.asarray(temperature, float)[rves, None],
        t.h[rves].reshape(m, d2), t.T[rves, None], batch._g_trial[rves].reshape(m, d2)],
        axis=1).ravel()
    return header, buf, lay.record


def _fill_state(st, poff, coff, rves_n, rows, pair_rows, npair):
    """Write state rows (``particle_arrays`` side by side) and pair rows (i, j, tangential
    force) of RVEs with ``rves_n`` particles and ``npair`` pairs at offsets ``poff``,
    ``coff``."""
    pidx = span(poff, rves_n)
    col = 0
    for a in st.particle_arrays():
        k = _width(a)
        a[pidx] = rows[:, col:col + k].reshape((pidx.size,) + a.shape[1:])
        col += k
    cidx = span(coff, npair)
    st.pi[cidx] = pair_rows[:, 0].astype(st.pi.dtype)
    st.pj[cidx] = pair_rows[:, 1].astype(st.pj.dtype)
    st.ft[cidx] = pair_rows[:, 2:].reshape((cidx.size,) + st.ft.shape[1:])


def guest_batch(template, header, buf):
    """A batch of the RVEs of work records (:func:`pack_work`), with the class,
    parameters, grain kind and timers of ``template`` (a batch of the same material).
    Returns (batch, grad_du (m, d, d), temperature (m,)); ``batch._dirty`` flags the
    RVEs that continue from their trial state (run it with ``apply(start="trial")``)."""
    header = np.asarray(header, np.int64).reshape(-1, WORK_HEADER)
    w = _Widths(template)
    lay = _work_layout(header, w)
    n, cap, m_c, m_t, cont = header.T
    m, d = header.shape[0], template.dim
    N = int(n.sum())
    g = buf[lay.index(0)].reshape(N, w.grain)
    rv = buf[lay.index(5)].reshape(m, w.rve)
    consts, h_c, T_c, g_in, T_in, h_t, T_t, g_t = _columns(
        rv, [w.consts, w.d2, 1, w.d2, 1, w.d2, 1, w.d2])
    b = type(template)._guest(
        template, n, cap, (1.1 * m_c).astype(np.int64) + 16,
        [np.ascontiguousarray(g[:, i]) for i in range(w.grain)],
        [consts[:, i].copy() for i in range(w.consts)])
    _fill_state(b.committed, b.poff[:-1], b.coff_c[:-1], n,
                buf[lay.index(1)].reshape(-1, w.state), buf[lay.index(3)].reshape(-1, w.pair),
                m_c)
    b.committed.npair[:] = m_c
    b.committed.h[:] = h_c.reshape(m, d, d)
    b.committed.T[:] = T_c[:, 0]
    _fill_state(b.trial, b.poff[:-1], b.coff[:-1], n * cont,
                buf[lay.index(2)].reshape(-1, w.state), buf[lay.index(4)].reshape(-1, w.pair),
                m_t)
    b.trial.npair[:] = m_t
    b.trial.h[:] = h_t.reshape(m, d, d)
    b.trial.T[:] = T_t[:, 0]
    b._g_trial[:] = g_t.reshape(m, d, d)
    b._dirty = cont.astype(bool)
    return b, g_in.reshape(m, d, d).copy(), T_in[:, 0].copy()


def pack_results(guest, rves=None):
    """Result records of RVEs ``rves`` (default all) of a batch after its ``apply``
    (or of trials written into it by :func:`take_results`): (header (m, 4) int64,
    buffer float64, record lengths (m,))."""
    rves = np.arange(guest.n_rve) if rves is None else np.asarray(rves, np.int64)
    m = rves.size
    n = np.diff(guest.poff)[rves]
    t = guest.trial
    w = _Widths(guest)
    fields = _per_rve_fields(guest)
    header = np.stack([n, t.npair[rves], guest._status[rves], guest._steps[rves]],
                      axis=1).astype(np.int64)
    lay = _result_layout(header, w, fields)
    buf = np.zeros(lay.size)
    buf[lay.index(0)] = _state_rows(t, span(guest.poff[rves], n)).ravel()
    buf[lay.index(1)] = _pair_rows(t, span(guest.coff[rves], t.npair[rves])).ravel()
    buf[lay.index(2)] = np.concatenate(
        [t.h[rves].reshape(m, w.d2), t.T[rves, None], guest._ratio[rves, None]]
        + [d[key][rves].reshape(m, k) for d, key, k in fields], axis=1).ravel()
    return header, buf, lay.record


def take_results(batch, rves, grad_du, header, buf) -> None:
    """Write result records (:func:`pack_results`, in the order of ``rves``) into
    ``batch``: trial states, responses, outputs, steps, status and the load
    ``grad_du`` (n, d, d) of its last update; the RVEs then have a trial to commit.
    Call after the batch's own ``apply`` of the update (which resets what it did
    not compute). Pair lists grow where a result needs more slots."""
    rves = np.asarray(rves, np.int64)
    if rves.size == 0:
        return
    header = np.asarray(header, np.int64).reshape(-1, RESULT_HEADER)
    n, m_t, status, steps = header.T
    while np.any(m_t > np.diff(batch.coff)[rves]):
        batch._grow_pairs()
    w = _Widths(batch)
    fields = _per_rve_fields(batch)
    lay = _result_layout(header, w, fields)
    t = batch.trial
    _fill_state(t, batch.poff[rves], batch.coff[rves], n,
                buf[lay.index(0)].reshape(-1, w.state), buf[lay.index(1)].reshape(-1, w.pair),
                m_t)
    t.npair[rves] = m_t
    m, d = rves.size, batch.dim
    rv = buf[lay.index(2)].reshape(m, -1)
    h, T, ratio, *out = _columns(rv, [w.d2, 1, 1] + [k for _, _, k in fields])
    t.h[rves] = h.reshape(m, d, d)
    t.T[rves] = T[:, 0]
    batch._ratio[rves] = ratio[:, 0]
    for (dct, key, _), col in zip(fields, out):
        dct[key][rves] = col.reshape((m,) + dct[key].shape[1:])
    batch._status[rves] = status
    batch._steps[rves] = steps
    batch._g_trial[rves] = np.asarray(grad_du, float)[rves]
    batch._dirty[rves] = True
    implicit = getattr(batch, "implicit_info", None)     # 2D disks: Newton on the RVE
    if implicit is not None:
        implicit["implicit"][rves] = False     # their tangents stayed with the guest
