"""Sparse direct solve of an RVE stiffness matrix: reverse Cuthill–McKee ordering of the
grain graph and an envelope (variable-band) LU factorisation, all in Numba.

Why this and not SciPy: the relaxed tangent needs one factorisation per RVE for
thousands of RVEs per Newton iteration, inside a ``prange`` over RVEs; a Python loop
over ``scipy.sparse.linalg.splu`` costs ~3 ms of Python and SuperLU per 400-grain RVE
(``../shared/TANGENT.md``) and cannot run in a Numba thread. The matrices are small
(<= 3 dofs per grain), their pattern is symmetric (contacts couple both grains), and the
values are nearly symmetric (the initial-stress terms break symmetry by 1e-5..1e-4 of
the norm) and dominated by a positive semi-definite contact part: an LU without
pivoting on a bandwidth-reducing ordering is stable there (regularised, see
``dem_kernel.stiffness``).

Storage: ``A[i, j - i + b]`` holds entry (i, j) of an n x n matrix with half bandwidth
``b``; ``first[i]`` is the first column of row i's envelope (= first row of column i's,
the pattern being symmetric). Fill-in of an LU without pivoting stays in the envelope.
"""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy")
def _bfs(root, start, adj, deg, visited, order, cnt):
    """Cuthill–McKee breadth-first sweep from ``root``: appends to ``order`` from
    position ``cnt``, neighbours by increasing degree; returns (new count, index of the
    first node of the last level)."""
    order[cnt] = root
    visited[root] = True
    head = cnt
    cnt += 1
    level_end = cnt
    last_level = head
    while head < cnt:
        if head == level_end:
            last_level = head
            level_end = cnt
        v = order[head]
        head += 1
        first_new = cnt
        for e in range(start[v], start[v + 1]):
            w = adj[e]
            if not visited[w]:
                visited[w] = True
                order[cnt] = w
                # insertion sort of this node's new neighbours by degree
                k = cnt
                while k > first_new and deg[order[k - 1]] > deg[w]:
                    order[k] = order[k - 1]
                    k -= 1
                order[k] = w
                cnt += 1
    return cnt, last_level


@njit(cache=True, error_model="numpy")
def rcm_order(alive, start, adj, order):
    """Reverse Cuthill–McKee order of the alive nodes of a graph (CSR ``start``,
    ``adj``), each component from a pseudo-peripheral root (one refinement sweep).

    Returns the number of ordered nodes; ``order[:count]`` lists them.
    """
    n = alive.shape[0]
    deg = np.zeros(n, np.int64)
    for v in range(n):
        deg[v] = start[v + 1] - start[v]
    visited = np.zeros(n, np.bool_)
    cnt = 0
    for v in range(n):
        if not alive[v]:
            visited[v] = True
    while True:
        root = -1
        for v in range(n):                      # unvisited node of least degree
            if not visited[v] and (root < 0 or deg[v] < deg[root]):
                root = v
        if root < 0:
            break
        # one sweep to find a far node of small degree, then the real sweep from it
        c1, last = _bfs(root, start, adj, deg, visited, order, cnt)
        best = order[last]
        for q in range(last, c1):
            if deg[order[q]] < deg[best]:
                best = order[q]
        for q in range(cnt, c1):
            visited[order[q]] = False
        cnt, _ = _bfs(best, start, adj, deg, visited, order, cnt)
    # reverse
    for q in range(cnt // 2):
        t = order[q]
        order[q] = order[cnt - 1 - q]
        order[cnt - 1 - q] = t
    return cnt


@njit(cache=True, error_model="numpy")
def envelope_reach(first):
    """reach[k]: the last row i with first[i] <= k (rows that pivot k updates)."""
    n = first.shape[0]
    reach = np.empty(n, np.int64)
    top = np.full(n, -1, np.int64)
    for i in range(n):
        if i > top[first[i]]:
            top[first[i]] = i
    m = -1
    for k in range(n):
        if top[k] > m:
            m = top[k]
        reach[k] = max(m, k)
    return reach


@njit(cache=True, inline="always", fastmath=True)
def _axpy(y, x, alpha):
    """y -= alpha x (contiguous rows: vectorised)."""
    for t in range(x.shape[0]):
        y[t] -= alpha * x[t]


@njit(cache=True, error_model="numpy", fastmath=True)
def envelope_lu(A, b, first, tiny):
    """In-place LU without pivoting of the band matrix ``A`` (n, 2b+1): unit lower
    factor below the diagonal, upper factor on and above. Returns 0, or k + 1 if pivot
    k has |pivot| <= tiny (singular).

    Right-looking: pivot row k updates the rows i in (k, reach[k]] of its envelope over
    the columns (k, reach[k]]; each update is one contiguous row slice (``_axpy``),
    which Numba vectorises (4.5x faster than indexing ``A[i, j - i + b]`` per entry).
    """
    n = A.shape[0]
    reach = envelope_reach(first)
    for k in range(n):
        piv = A[k, b]
        if not abs(piv) > tiny:
            return k + 1
        last = reach[k]
        inv = 1.0 / piv
        urow = A[k, b + 1:b + 1 + last - k]
        for i in range(k + 1, last + 1):
            if first[i] > k:
                continue
            lik = A[i, k - i + b] * inv
            A[i, k - i + b] = lik
            if lik != 0.0:
                _axpy(A[i, k + 1 - i + b:last + 1 - i + b], urow, lik)
    return 0


@njit(cache=True, error_model="numpy")
def envelope_solve(A, b, first, X):
    """Solve (LU) X = X in place for the columns of X (n, m) with the factors of
    :func:`envelope_lu`."""
    n = A.shape[0]
    m = X.shape[1]
    for i in range(n):                         # forward: unit lower
        for j in range(first[i], i):
            lij = A[i, j - i + b]
            if lij != 0.0:
                for c in range(m):
                    X[i, c] -= lij * X[j, c]
    reach = envelope_reach(first)
    for i in range(n - 1, -1, -1):             # backward: upper
        for j in range(i + 1, reach[i] + 1):
            uij = A[i, j - i + b]
            if uij != 0.0:
                for c in range(m):
                    X[i, c] -= uij * X[j, c]
        d = 1.0 / A[i, b]
        for c in range(m):
            X[i, c] *= d
