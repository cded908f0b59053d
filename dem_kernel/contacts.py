"""Broad phase and contact history of one RVE: Verlet pair lists from a cell list.

Pairs are stored per RVE as sorted ``(i, j)`` with ``i < j`` (local particle indices) and
one tangential force ``ft`` each. In 2D the tangential direction is ``t = e_z x n``, so a
scalar history is carried along with the contact normal automatically (it is the 2D form
of "rotate the tangential history with the contact normal") and is objective under rigid
rotations.

Minimum image: the branch vector of a pair is ``h (ds - round(ds))`` with ``ds`` the
fractional difference. This is exact for any sheared cell as long as the cut-off is
below half of both perpendicular cell widths (checked, status -2 otherwise): then
``|ds_a| <= cut / w_a < 1/2`` for every pair within reach.
"""
from __future__ import annotations

import math

from numba import njit

from .cell import min_image, perpendicular_widths
from .state import set_history

STATUS_OK = 0
STATUS_NOT_CONVERGED = 1
STATUS_PAIR_OVERFLOW = -1
STATUS_CELL_TOO_SMALL = -2
STATUS_UNSTABLE = -3


@njit(cache=True, inline="always")
def _bin(s, i, n0, n1):
    """Cell-list bin (b0, b1) of grain i on an n0 x n1 grid of the unit cell."""
    b0 = int(s[i, 0] * n0)
    b1 = int(s[i, 1] * n1)
    return min(b0, n0 - 1), min(b1, n1 - 1)


@njit(cache=True, inline="always")
def _fill_bins(s, n0, n1, head, nxt):
    """Linked lists of the particles in each bin of an n0 x n1 grid, filled in reverse
    so that each bin's list is in increasing particle order."""
    for b in range(n0 * n1):
        head[b] = -1
    for i in range(s.shape[0] - 1, -1, -1):
        b0, b1 = _bin(s, i, n0, n1)
        b = b0 * n1 + b1
        nxt[i] = head[b]
        head[b] = i


@njit(cache=True, inline="always")
def _sort_partners(out_j, start, stop):
    """Insertion sort of ``out_j[start:stop]`` (one particle's partners)."""
    for a in range(start + 1, stop):
        key = out_j[a]
        b = a - 1
        while b >= start and out_j[b] > key:
            out_j[b + 1] = out_j[b]
            b -= 1
        out_j[b + 1] = key


@njit(cache=True, inline="always")
def _walk_bin(j, i, s, h, reach, skin, nxt, out_i, out_j, npair):
    """Append the partners ``j > i`` of grain ``i`` within ``reach_i + reach_j + skin``
    from the bin list that starts at ``j`` (2D; 3D builds its lists with a half-shell
    stencil, :func:`dem_kernel.contacts3d.build_pairs3`); returns the new pair count or
    STATUS_PAIR_OVERFLOW."""
    while j >= 0:
        if j > i:
            lx, ly = min_image(s, i, j, h)
            rr = reach[i] + reach[j] + skin
            if lx * lx + ly * ly < rr * rr:
                if npair >= out_i.shape[0]:
                    return STATUS_PAIR_OVERFLOW
                out_i[npair] = i
                out_j[npair] = j
                npair += 1
        j = nxt[j]
    return npair


@njit(cache=True, inline="always")
def history_slot(old_i, old_j, nold, a, key_i, key_j):
    """Merge step of a history transfer between sorted pair lists: advance ``a`` to the
    first old pair not below ``(key_i, key_j)``; returns ``(a, found)``."""
    while a < nold and (old_i[a] < key_i or (old_i[a] == key_i and old_j[a] < key_j)):
        a += 1
    return a, a < nold and old_i[a] == key_i and old_j[a] == key_j


@njit(cache=True, error_model="numpy")
def build_pairs(s, reach, h, skin, out_i, out_j, head, nxt):
    """Find all pairs closer than ``reach_i + reach_j + skin`` (Verlet list).

    Parameters
    ----------
    s : (n, 2) float
        Fractional coordinates in [0, 1).
    reach : (n,) float
        Current bounding radius of each particle, m.
    h : (2, 2) float
        Cell matrix, m.
    skin : float
        Verlet skin, m.
    out_i, out_j : (cap,) int32
        Output pair arrays, sorted by (i, j), i < j.
    head : (nb,) int32
        Scratch: bin heads (nb >= number of bins used; bins per side are capped by it).
    nxt : (n,) int32
        Scratch: linked list of particles per bin.

    Returns
    -------
    int
        Number of pairs, or STATUS_PAIR_OVERFLOW / STATUS_CELL_TOO_SMALL.
    """
    n = s.shape[0]
    rmax = 0.0
    for i in range(n):
        if reach[i] > rmax:
            rmax = reach[i]
    cut = 2.0 * rmax + skin
    w0, w1 = perpendicular_widths(h)
    if cut >= 0.5 * w0 or cut >= 0.5 * w1:
        return STATUS_CELL_TOO_SMALL
    nside = int(math.sqrt(head.shape[0]))
    n0 = min(int(w0 / cut), nside)
    n1 = min(int(w1 / cut), nside)
    if n0 < 3:
        n0 = 1
    if n1 < 3:
        n1 = 1
    _fill_bins(s, n0, n1, head, nxt)
    d0 = 1 if n0 >= 3 else 0
    d1 = 1 if n1 >= 3 else 0
    npair = 0
    for i in range(n):
        b0, b1 = _bin(s, i, n0, n1)
        start = npair
        for e0 in range(-d0, d0 + 1):
            c0 = (b0 + e0) % n0
            for e1 in range(-d1, d1 + 1):
                c1 = (b1 + e1) % n1
                npair = _walk_bin(head[c0 * n1 + c1], i, s, h, reach, skin, nxt, out_i,
                                  out_j, npair)
                if npair < 0:
                    return npair
        _sort_partners(out_j, start, npair)
    return npair


@njit(cache=True, error_model="numpy")
def transfer_history(old_i, old_j, old_ft, nold, new_i, new_j, new_ft, nnew):
    """Carry tangential forces (C,) in 2D or force vectors (C, 3) in 3D from an old
    sorted pair list to a new one (merge)."""
    a = 0
    for k in range(nnew):
        a, found = history_slot(old_i, old_j, nold, a, new_i[k], new_j[k])
        set_history(new_ft, k, old_ft, a, found)


@njit(cache=True, error_model="numpy")
def adopt_pairs(pi, pj, ft, npair, new_i, new_j, new_ft, nnew):
    """Replace an RVE's pair list ``pi, pj, ft`` (``npair`` used) by the freshly built
    ``new_i, new_j`` (``nnew`` pairs), keeping the tangential history; returns nnew."""
    transfer_history(pi, pj, ft, npair, new_i, new_j, new_ft, nnew)
    for k in range(nnew):
        pi[k] = new_i[k]
        pj[k] = new_j[k]
        set_history(ft, k, new_ft, k, True)
    return nnew


@njit(cache=True, error_model="numpy")
def rebuild_pairs(s, reach, h, skin, pi, pj, ft, npair, tmp_i, tmp_j, tmp_ft, head, nxt):
    """Rebuild the RVE's pair list in place, keeping the tangential history.

    ``pi, pj, ft`` are the RVE's slots (capacity = len); ``tmp_*`` scratch of at least
    the same length. Returns the new pair count or a negative status.
    """
    cap = pi.shape[0]
    nnew = build_pairs(s, reach, h, skin, tmp_i[:cap], tmp_j[:cap], head, nxt)
    if nnew < 0:
        return nnew
    return adopt_pairs(pi, pj, ft, npair, tmp_i, tmp_j, tmp_ft, nnew)
