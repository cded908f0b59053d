"""File-backed storage of RVE states: keep idle RVEs on disk (paper §2.3.4).

The paper notes that the RVE histories dominate the memory of a FEM x DEM run and that,
since RVEs are computed independently, the history of idle ones "can be temporarily
dumped into a disk file". :class:`DiskStore` allocates the large per-particle and
per-contact arrays of a batch as memory maps of unnamed temporary files in a folder of
the user's choice; :meth:`DiskStore.page_out` tells the kernel that the pages of some
RVEs are not needed for now (``MADV_PAGEOUT``: write them to the file and free the
memory; ``MADV_DONTNEED`` where the kernel lacks it). The next access reads them back
transparently, so the DEM kernels see ordinary arrays and results are bit for bit those
of an in-memory batch. The files have no name (they vanish with the arrays, also after
a crash).
"""

from __future__ import annotations

import mmap
import tempfile

import numpy as np

_MADV_PAGEOUT = getattr(mmap, "MADV_PAGEOUT", 21)      # Linux >= 5.4
_PAGE = mmap.PAGESIZE


class DiskStore:
    """Allocator of file-backed arrays in the folder ``root``."""

    def __init__(self, root):
        self.root = str(root)
        tempfile.TemporaryFile(dir=self.root).close()     # fail early: folder usable?
        self._advice = _MADV_PAGEOUT

    def zeros(self, shape, dtype=np.float64) -> np.ndarray:
        """A zero-filled array backed by an unnamed file (an ordinary array if empty)."""
        shape = tuple(int(s) for s in np.atleast_1d(shape))
        if int(np.prod(shape)) == 0:
            return np.zeros(shape, dtype)
        return np.memmap(tempfile.TemporaryFile(dir=self.root), dtype=dtype, mode="w+",
                         shape=shape)

    def page_out(self, arr: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> int:
        """Release the memory of rows ``starts[i]:ends[i]`` of ``arr`` (whole pages
        inside each range); returns the bytes advised."""
        mm = getattr(arr, "_mmap", None)
        if mm is None or len(starts) == 0:
            return 0
        row = arr.strides[0]
        lo = -(-(np.asarray(starts, np.int64) * row) // _PAGE) * _PAGE   # round up
        hi = (np.asarray(ends, np.int64) * row) // _PAGE * _PAGE          # round down
        done = 0
        for a, b in zip(lo.tolist(), hi.tolist()):
            if b <= a:
                continue
            try:
                mm.madvise(self._advice, a, b - a)
            except OSError:                  # kernel without MADV_PAGEOUT
                self._advice = mmap.MADV_DONTNEED
                mm.madvise(self._advice, a, b - a)
            done += b - a
        return done


def runs(rves: np.ndarray, off: np.ndarray):
    """Merged ``[start, end)`` ranges of the spans ``off[r]:off[r+1]`` of sorted RVEs."""
    rves = np.unique(np.asarray(rves, np.int64))
    if rves.size == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    brk = np.flatnonzero(np.diff(rves) != 1) + 1
    first = np.concatenate([[0], brk])
    last = np.concatenate([brk - 1, [rves.size - 1]])
    return off[rves[first]], off[rves[last] + 1]
