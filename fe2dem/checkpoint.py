"""Checkpoint and restart of a :class:`fe2dem.coupling.Scene` (issue #6).

A checkpoint holds everything a run needs to go on as if it had never stopped: time
and step counters, the committed displacement, the temperature fields, the Gauss-point
temperatures and stresses, and the material's committed state through the material
door (:mod:`fe2dem.material`): the arrays of its ``state()``, and, if it has ``save``,
what it writes to its own file (DEM RVEs: positions, cells, contact lists and tangential
spring histories; paper §2.3.4 notes that RVE histories can be dumped to disk). The
checkpoint knows nothing else about the material.

Files: one HDF5 file per MPI rank, ``<prefix>.rank<r>of<size>.h5`` (plus
``<prefix>.rank<r>of<size>.material.h5`` for a material with ``save``/``load``). A run resumes on the same mesh
and the same number of ranks (the partition, hence the local arrays, must match; this
is checked).

    scene.run(10)
    save_checkpoint(scene, "out/ckpt")
    ...                       # later, a new process: build the same scene, then
    load_checkpoint(scene, "out/ckpt")
    scene.run(10)             # same results as 20 uninterrupted steps
"""

from __future__ import annotations

import os
from pathlib import Path

import h5py
import numpy as np

from .material import optional_method

FORMAT = "fe2dem.checkpoint/1"


def _files(scene, prefix) -> tuple[Path, Path]:
    comm = scene.comm
    base = f"{prefix}.rank{comm.rank}of{comm.size}"
    return Path(base + ".h5"), Path(base + ".material.h5")


def _fields(scene) -> dict:
    return {"u_n": scene.mechanics.u_n, "u": scene.mechanics.u,
            "T": scene.heat.T, "T_n": scene.heat.T_n}


def save_checkpoint(scene, prefix) -> None:
    """Write the committed state of ``scene`` under ``prefix`` (collective)."""
    material = scene.material
    if optional_method(material, "state") is None:
        raise TypeError(f"material {type(material).__name__} has no state()/set_state(): "
                        "it cannot be checkpointed")
    main, extra = _files(scene, prefix)
    main.parent.mkdir(parents=True, exist_ok=True)
    tmp = main.with_suffix(".tmp")
    with h5py.File(tmp, "w") as f:
        f.attrs["format"] = FORMAT
        f.attrs["t"] = scene.t
        f.attrs["step_index"] = scene.step_index
        f.attrs["n_points"] = scene.spaces.n_points
        f.attrs["accepted_residual"] = scene.mechanics.newton.accepted_residual
        f.attrs["equilibrated"] = bool(scene.mechanics.equilibrated)
        f.attrs["stabilizing"] = bool(scene.mechanics.newton.stabilizing)
        for name, fn in _fields(scene).items():
            f["fields/" + name] = fn.x.array
        f["T_gauss"] = np.asarray(scene.T_gauss)
        f["committed_stress"] = scene.mechanics.committed_stress
        for k, v in material.state().items():
            f["material/" + k] = v
    save = optional_method(material, "save")
    if save is not None:
        save(extra.with_suffix(".tmp"))
        os.replace(extra.with_suffix(".tmp"), extra)
    os.replace(tmp, main)          # the main file last: its presence means complete
    scene.comm.Barrier()


def load_checkpoint(scene, prefix) -> None:
    """Restore ``scene`` (built like the one that was saved) from ``prefix``."""
    main, extra = _files(scene, prefix)
    if not main.exists():
        raise FileNotFoundError(f"no checkpoint {main} (was it written with "
                                f"{scene.comm.size} rank(s)?)")
    with h5py.File(main, "r") as f:
        if f.attrs.get("format") != FORMAT:
            raise ValueError(f"{main} is not an fe2dem checkpoint")
        if int(f.attrs["n_points"]) != scene.spaces.n_points:
            raise ValueError(f"{main} holds {int(f.attrs['n_points'])} Gauss points, this "
                             f"scene {scene.spaces.n_points}: different mesh or partition")
        fields = {k: f["fields/" + k][()] for k in f["fields"]}
        for name, fn in _fields(scene).items():
            if fields[name].shape != fn.x.array.shape:
                raise ValueError(f"{main}: field {name} has {fields[name].size} values, "
                                 f"this scene {fn.x.array.size}")
        state = {k: f["material/" + k][()] for k in f["material"]}
        T_gauss = f["T_gauss"][()]
        stress = f["committed_stress"][()]
        t, step = f.attrs["t"], int(f.attrs["step_index"])
        accepted = float(f.attrs.get("accepted_residual", 0.0))
        equilibrated = bool(f.attrs.get("equilibrated", step > 0))
        stabilizing = bool(f.attrs.get("stabilizing", False))
    material = scene.material
    load = optional_method(material, "load")
    if load is not None:
        load(extra)
    material.set_state(state)
    for name, fn in _fields(scene).items():
        fn.x.array[:] = fields[name]
    scene.T_gauss = T_gauss
    scene.mechanics.committed_stress = stress
    scene.t = scene.heat.t = float(t)
    scene.step_index = step
    mech = scene.mechanics          # what the Newton solver knows of the committed state
    mech.newton.accepted_residual, mech.equilibrated = accepted, equilibrated
    mech.newton.stabilizing = stabilizing
    mech.set_loads(scene.t)
    mech.loads_committed = mech.load_values()
