"""Checkpoints of the cases of a long run, and ``--resume`` after an interruption.

A demo that cycles a scene for hours (the column and anisotropy of the paper's §4) keeps,
under ``<out>/checkpoints/``, for each case ``name``:

* ``<name>.json``: the case's identity (``key``: every argument that changes its
  results), the step reached, the checkpoint prefix and the recorded history; written
  atomically *after* the checkpoint it names (:func:`fe2dem.checkpoint.save_checkpoint`,
  one HDF5 file per rank), so it never points at a half-written one;
* ``<name>.done.json`` (+ ``.done.npz`` for arrays): the result of a finished case.

With ``resume=True`` a finished case is read back instead of run again, and a started
one goes on from its last checkpoint, bit for bit as if it had not stopped. A checkpoint
written with other arguments (or another number of MPI ranks) is ignored, with a line
saying so, and the case starts afresh. Without ``resume`` the cases start afresh and
overwrite their checkpoints as they go.

    ck = CaseCheckpoints(out, "CSR_beta1e-05", key, comm, resume=args.resume, every=10)
    res = ck.result()                  # a finished case (resume) or None
    scene = Scene(...)                 # built as for a fresh start
    k, hist = ck.start(scene, hist)    # k = steps already done (0 when fresh)
    for ...: scene.step(); ck.after_step(scene, hist)
    ck.finish(res)
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
from mpi4py import MPI

from . import strict_json
from .checkpoint import load_checkpoint, save_checkpoint

FOLDER = "checkpoints"


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


class CaseCheckpoints:
    """Checkpoints, resume and the stored result of one case (collective).

    Parameters
    ----------
    out : path
        The run's output folder (``checkpoints/`` is made in it).
    name : str
        The case's file name stem, e.g. ``CSR_beta1e-05``.
    key : dict
        JSON-able values that define the case's results (arguments, case, beta).
    comm : mpi4py communicator
    resume : bool
        Use what an earlier run with the same key left.
    every : int
        Write a checkpoint every this many steps (0: never).
    say : callable, optional
        Rank 0's printer for the lines about resumed or ignored checkpoints.
    """

    def __init__(self, out, name: str, key: dict, comm, resume: bool, every: int,
                 say=print):
        self.dir = Path(out) / FOLDER
        self.name, self.comm = name, comm
        self.key = json.loads(strict_json.dumps({**key, "mpi_size": comm.size}))
        self.resume, self.every, self.say = bool(resume), int(every), say
        self.meta_path = self.dir / f"{name}.json"
        self.done_path = self.dir / f"{name}.done.json"
        if comm.rank == 0:
            self.dir.mkdir(parents=True, exist_ok=True)
        comm.barrier()
        self.step_index = 0

    def _read(self, path: Path):
        """The JSON at ``path`` if it exists and has this case's key (rank 0, then
        broadcast); otherwise None."""
        data = None
        if self.comm.rank == 0 and self.resume and path.exists():
            try:
                data = strict_json.loads(path.read_text())
            except (OSError, ValueError):
                data = None
            if data is not None and data.get("key") != self.key:
                self.say(f"{self.name}: ignoring {path.name}, written with other arguments")
                data = None
        return self.comm.bcast(data, root=0)

    def result(self) -> dict | None:
        """The stored result of the case if it finished in an earlier run (resume)."""
        data = self._read(self.done_path)
        if data is None:
            return None
        res = data["result"]
        plot = dict(data.get("plot_json") or {})
        npz = self.done_path.with_suffix(".npz")
        if self.comm.rank == 0 and npz.exists():
            with np.load(npz) as f:
                plot.update({k: f[k] for k in f.files})
        res["_plot"] = plot
        if self.comm.rank == 0:
            self.say(f"{self.name}: finished in an earlier run, read back")
        return res

    def start(self, scene, hist: dict) -> tuple[int, dict]:
        """Load the last checkpoint into ``scene`` (resume); returns the steps already
        done and the history recorded up to them (``hist`` itself when fresh)."""
        meta = self._read(self.meta_path)
        if meta is not None:       # its checkpoint files must still be there
            ok = self.comm.rank != 0 or (
                self.dir / f"{meta['prefix']}.rank0of{self.comm.size}.h5").exists()
            if not self.comm.allreduce(ok, op=MPI.LAND):
                meta = None
        if meta is None:
            return 0, hist
        load_checkpoint(scene, self.dir / meta["prefix"])
        self.step_index = int(meta["step"])
        if self.comm.rank == 0:
            self.say(f"{self.name}: resumed at step {self.step_index} (t = "
                     f"{scene.t / 3600.0:.4g} h) from {FOLDER}/{meta['prefix']}")
        return self.step_index, meta["hist"]

    def after_step(self, scene, hist: dict) -> None:
        """Count a step; every ``every`` steps write a checkpoint, then the case's
        JSON naming it, then remove the previous checkpoint."""
        self.step_index += 1
        if self.every <= 0 or self.step_index % self.every:
            return
        prefix = f"{self.name}.step{self.step_index:06d}"
        save_checkpoint(scene, self.dir / prefix)          # collective, ends on a barrier
        if self.comm.rank == 0:
            old = None
            if self.meta_path.exists():
                try:
                    old = strict_json.loads(self.meta_path.read_text()).get("prefix")
                except (OSError, ValueError):
                    old = None
            _write_atomic(self.meta_path, strict_json.dumps(
                {"key": self.key, "step": self.step_index, "prefix": prefix, "hist": hist}))
            if old and old != prefix:
                for f in self.dir.glob(f"{old}.rank*"):
                    f.unlink()
        self.comm.barrier()

    def finish(self, result: dict) -> None:
        """Store the finished case's result (rank 0's ``result``: its ``_plot`` arrays
        go to an ``.npz``, the rest to JSON) and drop its checkpoints."""
        if self.comm.rank == 0:
            plot = result.get("_plot", {})
            arrays = {k: np.asarray(v) for k, v in plot.items() if isinstance(v, np.ndarray)}
            rest = {k: v for k, v in plot.items() if k not in arrays}
            npz = self.done_path.with_suffix(".npz")
            tmp = npz.with_name(f".{npz.name}.tmp")
            with open(tmp, "wb") as f:
                np.savez(f, **arrays)
            os.replace(tmp, npz)
            _write_atomic(self.done_path, strict_json.dumps(
                {"key": self.key, "plot_json": rest,
                 "result": {k: v for k, v in result.items() if not k.startswith("_")}}))
            for f in self.dir.glob(f"{self.name}.step*"):
                f.unlink()
            self.meta_path.unlink(missing_ok=True)
        self.comm.barrier()


#: arguments that do not change a case's results (left out of its key; ``balance``:
#: the same results on any distribution of the RVE updates, tests/fem/test_mpi.py)
NOT_IN_KEY = ("resume", "checkpoint_every", "verbose", "plots", "debug", "out", "storage",
              "cases", "rves", "beta", "balance",
              # the damper and the unbounded fallback act only where a step would
              # otherwise fail, i.e. where a run without them ends: a run without them
              # is a prefix of the run with them
              "stabilize", "settle", "unbound_fallback")
#: arguments added after runs were checkpointed, with the value that gives those runs'
#: results: left out of the key at that value, so that such a run can be resumed
#: (``jump_reach``: checkpoints made before the bound existed continued jumped RVEs
#: without one; 1e9 reproduces that, so they resume with ``--jump-reach 1e9`` and are
#: refused under the bounded default.)
LATER_DEFAULTS = {"rve_solver": "explicit", "noise_cap": 0.05, "anderson": 0, "jump_tol": 0.0,
                  "max_iter": 25, "atol": None, "jump_reach": 1e9}
#: arguments that act only when another one is on: (that argument, its "off" value);
#: left out of the key while it is off
ACTS_ONLY_WITH = {"jump_reach": ("jump_tol", 0.0)}


def case_key(args, **case) -> dict:
    """The key of a case: every argument that changes its results (``args`` less
    :data:`NOT_IN_KEY`, less those of :data:`LATER_DEFAULTS` at their value and those of
    :data:`ACTS_ONLY_WITH` whose switch is off) and the case's own values (``case``,
    e.g. ``case="CSR", beta=1e-5``)."""
    given = vars(args)
    key = {k: v for k, v in sorted(given.items())
           if k not in NOT_IN_KEY and not (k in LATER_DEFAULTS and v == LATER_DEFAULTS[k])
           and not (k in ACTS_ONLY_WITH
                    and given.get(ACTS_ONLY_WITH[k][0], ACTS_ONLY_WITH[k][1])
                    == ACTS_ONLY_WITH[k][1])}
    return {**key, **case}


def run_steps(scene, n_steps: int, hist: dict, record, checkpoints: CaseCheckpoints,
              progress, label: str) -> None:
    """Take the steps ``checkpoints.step_index + 1 .. n_steps`` of ``scene``: each is
    recorded (``record(scene, info)``, appending to ``hist``), checkpointed when due and
    reported on the progress line."""
    for k in range(checkpoints.step_index, n_steps):
        info = scene.step()
        record(scene, info)
        checkpoints.after_step(scene, hist)
        progress.step(label, k + 1, n_steps, info)
