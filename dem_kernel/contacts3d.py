"""Broad phase and contact history of one 3D RVE: Verlet pair lists from a cell list.

As :mod:`dem_kernel.contacts`, in 3D: pairs ``(i, j)``, ``i < j``, sorted, each with a
tangential force vector ``ft`` (3,) kept in the contact plane. Bins are cut in fractional
coordinates, ``n_a = floor(w_a / cut)`` along axis ``a`` (``w_a`` the perpendicular
width of the cell): two spheres closer than the cut-off differ by at most ``1 / n_a`` in
``s_a`` whatever the shear of the cell, so the 27 neighbouring bins hold every partner
and the cost stays linear in the number of spheres. Minimum image is exact while the
cut-off is below half of every perpendicular width (status -2 otherwise).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from .cell3d import branch3, cell_scalars, perpendicular_widths3
from .contacts import (STATUS_CELL_TOO_SMALL, STATUS_PAIR_OVERFLOW, _sort_partners,
                       adopt_pairs)


@njit(cache=True, inline="always")
def _bin3(s, i, nb):
    b0 = min(int(s[i, 0] * nb[0]), nb[0] - 1)
    b1 = min(int(s[i, 1] * nb[1]), nb[1] - 1)
    b2 = min(int(s[i, 2] * nb[2]), nb[2] - 1)
    return b0, b1, b2


@njit(cache=True, error_model="numpy")
def _grid(reach, h, skin, nbins):
    """Cut-off and bins per axis (capped so that their product fits ``nbins``);
    ``nb[0]`` = 0 when the cell is too small for the cut-off."""
    rmax = 0.0
    for i in range(reach.shape[0]):
        if reach[i] > rmax:
            rmax = reach[i]
    cut = 2.0 * rmax + skin
    w = perpendicular_widths3(h)
    nb = [0, 0, 0]
    if cut >= 0.5 * w[0] or cut >= 0.5 * w[1] or cut >= 0.5 * w[2]:
        return cut, nb
    nside = int(round(nbins ** (1.0 / 3.0)))
    while nside ** 3 > nbins:
        nside -= 1
    for a in range(3):
        nb[a] = min(int(w[a] / cut), nside)
        if nb[a] < 3:
            nb[a] = 1
    return cut, nb


@njit(cache=True, inline="always")
def _keep(pi, pj, m, a, b, close):
    """Write the candidate pair (a, b) at slot m and keep it when ``close`` (no branch on
    the outcome of the distance test); returns the new count, or STATUS_PAIR_OVERFLOW
    if a pair is kept with every slot taken."""
    if m >= pi.shape[0]:
        return STATUS_PAIR_OVERFLOW if close else m
    pi[m] = a
    pj[m] = b
    return m + close


@njit(cache=True, error_model="numpy")
def _sorted_pairs(pi, pj, m, n, out_i, out_j):
    """The m pairs ``(pi, pj)`` (first < second, in any order) into ``out_i, out_j``
    sorted by (first, second): a counting sort on the first index, then an insertion
    sort of each one's partners; returns m."""
    start = np.zeros(n + 1, np.int64)
    for k in range(m):
        start[pi[k] + 1] += 1
    for p in range(n):
        start[p + 1] += start[p]
    for k in range(m):
        a = pi[k]
        out_i[start[a]] = a
        out_j[start[a]] = pj[k]
        start[a] += 1
    first = 0
    for p in range(n):                      # start[p] is now the end of p's partners
        _sort_partners(out_j, first, start[p])
        first = start[p]
    return m


@njit(cache=True, error_model="numpy")
def build_pairs3(s, reach, h, skin, out_i, out_j, head, nxt):
    """All pairs closer than ``reach_i + reach_j + skin`` (Verlet list), sorted by (i, j).

    ``s`` (n, 3) fractional coordinates, ``reach`` (n,) current radii, ``h`` (3, 3),
    ``out_i, out_j`` (cap,) int32 outputs, ``head`` (nb,) / ``nxt`` (n,) int32 scratch.
    Returns the number of pairs, or STATUS_PAIR_OVERFLOW / STATUS_CELL_TOO_SMALL.

    Half-shell stencil: each sphere meets the later members of its own bin and every
    member of the 13 bins of the forward half of its neighbourhood (each pair of bins
    once), so every candidate is tested once, without a ``j > i`` branch; the pairs
    found are kept without a branch (the count grows by the test's outcome), then
    ordered by a counting sort on the first index and an insertion sort of each one's
    partners (:func:`_keep`, :func:`_sorted_pairs`).
    Against the full 27-bin stencil: the same list, 1.5-1.8x faster (500 spheres,
    docs/performance.md).
    """
    n = s.shape[0]
    cut, nb = _grid(reach, h, skin, head.shape[0])
    if nb[0] == 0:
        return STATUS_CELL_TOO_SMALL
    for b in range(nb[0] * nb[1] * nb[2]):
        head[b] = -1
    for i in range(n - 1, -1, -1):          # reverse: each bin's list in increasing order
        b0, b1, b2 = _bin3(s, i, nb)
        b = (b0 * nb[1] + b1) * nb[2] + b2
        nxt[i] = head[b]
        head[b] = i
    d0 = 1 if nb[0] >= 3 else 0
    d1 = 1 if nb[1] >= 3 else 0
    d2 = 1 if nb[2] >= 3 else 0
    hm = cell_scalars(h)
    pi = np.empty(out_i.shape[0], out_i.dtype)     # pairs as found: (min, max)
    pj = np.empty(out_j.shape[0], out_j.dtype)
    m = 0
    for i in range(n):
        b0, b1, b2 = _bin3(s, i, nb)
        ri = reach[i] + skin
        j = nxt[i]                          # own bin: the later (larger) members
        while j >= 0:
            lx, ly, lz = branch3(s, i, j, hm)
            rr = ri + reach[j]
            m = _keep(pi, pj, m, i, j, lx * lx + ly * ly + lz * lz < rr * rr)
            if m < 0:
                return m
            j = nxt[j]
        for e0 in range(0, d0 + 1):         # the forward half: (e0, e1, e2) > (0, 0, 0)
            c0 = (b0 + e0) % nb[0]
            for e1 in range(-d1 if e0 > 0 else 0, d1 + 1):
                c1 = (b1 + e1 + nb[1]) % nb[1]
                for e2 in range(-d2 if (e0 > 0 or e1 > 0) else 1, d2 + 1):
                    c2 = (b2 + e2 + nb[2]) % nb[2]
                    j = head[(c0 * nb[1] + c1) * nb[2] + c2]
                    while j >= 0:
                        lx, ly, lz = branch3(s, i, j, hm)
                        rr = ri + reach[j]
                        lo = min(i, j)
                        m = _keep(pi, pj, m, lo, i + j - lo,
                                  lx * lx + ly * ly + lz * lz < rr * rr)
                        if m < 0:
                            return m
                        j = nxt[j]
    return _sorted_pairs(pi, pj, m, n, out_i, out_j)


@njit(cache=True, error_model="numpy")
def rebuild_pairs3(s, reach, h, skin, pi, pj, ft, npair, tmp_i, tmp_j, tmp_ft, head, nxt):
    """Rebuild an RVE's pair list in place, keeping the tangential history; returns the
    new pair count or a negative status."""
    cap = pi.shape[0]
    nnew = build_pairs3(s, reach, h, skin, tmp_i[:cap], tmp_j[:cap], head, nxt)
    if nnew < 0:
        return nnew
    return adopt_pairs(pi, pj, ft, npair, tmp_i, tmp_j, tmp_ft, nnew)
