"""Checkpoints of an ``RVEBatch3D`` (HDF5 ``save_state`` / ``load_state``, in-memory
``snapshot`` / ``restore``), the 3D
counterpart of :mod:`dem_kernel.batch_io` (a mixin of
:class:`dem_kernel.batch3d.RVEBatch3D`)."""
from __future__ import annotations

import json

import numpy as np

from .packing import Packing
from .params import DEMParams

_COMMITTED = ("s", "pi", "pj", "ft", "npair", "h", "T")


class BatchIO3D:
    """Checkpoint of a 3D batch (methods of ``RVEBatch3D``)."""

    def save_state(self, path) -> None:
        """Write the committed state of the whole batch to HDF5; ``load_state`` rebuilds
        a batch whose later ``apply`` calls give bit-identical results."""
        import h5py
        st = self.committed
        with h5py.File(path, "w") as f:
            f.attrs["format"] = "dem_kernel.RVEBatch3D/1"
            f.attrs["params"] = json.dumps(self.params.to_dict())
            f.attrs["lock_rotation"] = bool(np.all(self.invI == 0))
            for name in ("poff", "coff_c", "rad"):
                f[name] = getattr(self, name)
            for name in _COMMITTED:
                f["committed/" + name] = getattr(st, name)

    def snapshot(self) -> dict:
        """In-memory copy of the committed state of every RVE; :meth:`restore` puts the
        batch back bit for bit (as :meth:`dem_kernel.batch.RVEBatch.snapshot`)."""
        snap = {name: np.array(getattr(self.committed, name), copy=True) for name in _COMMITTED}
        snap.update(coff_c=self.coff_c.copy(), history_label=self.history_label.copy(),
                    _next_label=self._next_label,
                    _resp_c={k: v.copy() for k, v in self._resp_c.items()},
                    _out_c={k: v.copy() for k, v in self._out_c.items()})
        return snap

    def restore(self, snap: dict) -> None:
        """Return to a :meth:`snapshot` (the trial is discarded). The committed pair
        layout is the snapshot's: the trial slots only grow, so its pairs still fit."""
        self.coff_c = snap["coff_c"].copy()
        self.committed.alloc_pairs(int(self.coff_c[-1]))
        for name in _COMMITTED:
            getattr(self.committed, name)[...] = snap[name]
        self.history_label[...] = snap["history_label"]
        self._next_label = snap["_next_label"]
        for key in ("_resp_c", "_out_c"):
            for k, v in getattr(self, key).items():
                v[...] = snap[key][k]
        self._dirty[:] = False

    @classmethod
    def load_state(cls, path):
        """Rebuild a batch written by ``save_state`` (trial = committed)."""
        import h5py
        with h5py.File(path, "r") as f:
            params = DEMParams.from_dict(json.loads(f.attrs["params"]))
            lock = bool(f.attrs["lock_rotation"])
            poff, coff_c, rad = f["poff"][()], f["coff_c"][()], f["rad"][()]
            c = {k: f["committed/" + k][()] for k in _COMMITTED}
        packings = []
        for r in range(len(poff) - 1):
            sl = slice(poff[r], poff[r + 1])
            k0, m = coff_c[r], c["npair"][r]
            pairs = np.stack([c["pi"][k0:k0 + m], c["pj"][k0:k0 + m]], 1).astype(np.int64)
            packings.append(Packing(cell=c["h"][r], positions=c["s"][sl] @ c["h"][r].T,
                                    radius=rad[sl], kind="sphere", dim=3, pairs=pairs,
                                    ft=c["ft"][k0:k0 + m]))
        b = cls(packings, params, lock_rotation=lock)
        # the exact committed arrays (positions without the round trip through x = h s)
        b.coff_c = coff_c.astype(np.int64)
        b.committed.alloc_pairs(int(b.coff_c[-1]))
        for name, arr in c.items():
            getattr(b.committed, name)[...] = arr
        for name in ("s", "h", "T"):
            getattr(b.trial, name)[...] = c[name]
        all_r = np.arange(b.n_rve, dtype=np.int64)
        b._homogenise(all_r, b.trial, b._resp_c, b._out_c)
        for src, dst in ((b._resp_c, b._resp_t), (b._out_c, b._out_t)):
            for k in dst:
                dst[k][...] = src[k]
        return b
