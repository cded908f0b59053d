"""``RVEBatch``: many periodic RVEs advanced together under Gauss-point loads.

Usage (the door between macro and micro, DESIGN.md)::

    batch = RVEBatch.from_packing(packing, n_rve, params)
    r = batch.apply(grad_du, temperature, active=None)   # trial, from the committed state
    batch.commit()                                       # accept the trial

``apply`` may be called any number of times between commits (Newton iterations); each
call starts again from the committed state, or with ``start="trial"`` continues from the
last trial. Only RVEs marked ``active`` are computed;
the others return their committed response.
"""
from __future__ import annotations

import numpy as np

from .batch_core import _CELL_BINS, _CHUNK, BatchCore
from .batch_core import Response, RunTimers  # noqa: F401 (re-exported)
from .batch_implicit import ImplicitUpdate
from .batch_io import BatchIO
from .contacts import STATUS_CELL_TOO_SMALL, STATUS_PAIR_OVERFLOW, build_pairs, transfer_history
from .homogenise import Outputs
from .geometry import KIND_DISK, KIND_SUPERELLIPSE
from .integrate import DISK_ROWS
from .mandel import stress_to_mandel, tangent_to_mandel  # noqa: F401 (re-exported)
from .params import DEMParams
from .probes import BatchProbes
from .shapes import areas, polar_moment_per_mass
from .superellipse import bounding_radii
from .tables import GrainTable, LoadTable, Workspace
from .state import MechState, copy_rves, move_pair_slots, pair_dtype



class RVEBatch(ImplicitUpdate, BatchCore, BatchIO, BatchProbes):
    """A batch of periodic 2D RVEs (struct of arrays, per-RVE offsets).

    Build with ``RVEBatch.from_packing(packing, n_rve, params)`` or
    ``RVEBatch(packings, params)`` for different packings of the same grain kind.

    Parameters
    ----------
    packings : list of Packing
    params : DEMParams
    lock_rotation : bool
        Freeze grain rotations (used while preparing packings).
    storage : str or path, optional
        Folder for file-backed RVE states (:mod:`dem_kernel.store`): the per-particle and
        per-contact arrays of both states become memory maps of unnamed files there, and
        :meth:`page_out` can release the memory of idle RVEs (paper §2.3.4). Results are
        bit for bit those of the default in-memory batch.

    Attributes
    ----------
    history_label : (n_rve,) int
        RVEs with equal labels are in identical committed states: at construction, the
        RVEs built from the same ``Packing`` object (all of ``from_packing``); every
        ``commit`` gives the RVEs it updates new labels of their own (conservative:
        RVEs committed with equal inputs are not recognised as equal again). Used by
        ``fe2dem.DEMMaterial(share_identical=True)``.
    """

    dim = 2
    _LoadTable = LoadTable
    _Workspace = Workspace
    _Outputs = Outputs
    _WORK_INDEX = np.int32          # scratch pair lists (the states': pair_dtype)
    _N_MATS = 10                    # rows of the kernel's 2 x 2 matrices (integrate.py)
    _PAIR_ROWS = DISK_ROWS          # per-pair rows of the disk force loop

    def __init__(self, packings, params: DEMParams | None = None, lock_rotation: bool = False,
                 storage=None):
        if len(packings) == 0:
            raise ValueError("need at least one packing")
        kinds = {p.kind for p in packings}
        if "sphere" in kinds:
            raise ValueError("RVEBatch holds 2D packings; 3D (sphere) packings go to "
                             "dem_kernel.RVEBatch3D (or dem_kernel.make_batch)")
        if len(kinds) != 1:
            raise ValueError("all packings of a batch must have the same grain kind")
        for p in {id(p): p for p in packings}.values():     # each distinct packing once
            p.validate()
        self.kind_name = packings[0].kind
        self.kind = KIND_DISK if self.kind_name == "disk" else KIND_SUPERELLIPSE
        sizes = self._start(packings, params, storage)
        params = self.params
        self._set_grains(packings, sizes, lock_rotation)
        # ---- states
        self._zeros = self.store.zeros if self.store is not None else np.zeros
        self.pair_dtype = pair_dtype(int(sizes.max()))
        self.committed, self.trial = self._new_state(0), self._new_state(0)
        frac = {}                               # fractional positions per distinct packing
        for r, p in enumerate(packings):
            sl = slice(self.poff[r], self.poff[r + 1])
            if id(p) not in frac:
                s = p.positions @ np.linalg.inv(p.cell).T
                frac[id(p)] = s - np.floor(s)
            self.committed.s[sl] = frac[id(p)]
            self.committed.th[sl] = p.orientation
            self.committed.h[r] = p.cell
            self.committed.T[r] = params.T_ref
            self._set_up_chunk_done(r)
        self._check_solver()
        self._warn_friction(packings)
        self._alloc_load()
        self._alloc_implicit()
        self._init_pairs(packings, params.pair_capacity)
        self._alloc_work()
        self._label_histories(packings)
        self._start_responses(self.committed)

    def _set_grains(self, packings, sizes, lock_rotation):
        """Grain table: shapes, inertia, time steps and Verlet skins (constant; lengths
        scale with T, mass does not)."""
        params = self.params
        N = self.n_particles
        z_p = np.array([params.z_p if params.z_p is not None else p.z_p for p in packings])
        self.z_p = z_p
        self.rx = np.concatenate([p.radius for p in packings])
        if self.kind == KIND_DISK:
            self.ry = np.zeros(1)
            self.ep = np.ones(1)
            self.reach_ref = self.rx                   # bounding radius = radius (shared)
            area = np.pi * self.rx ** 2
            j_per_m = 0.5 * self.rx ** 2
        else:
            self.ry = np.concatenate([p.ry for p in packings])
            self.ep = np.concatenate([p.eps for p in packings])
            self.reach_ref = bounding_radii(self.rx, self.ry, self.ep)
            area = areas(self.rx, self.ry, self.ep)
            j_per_m = polar_moment_per_mass(self.rx, self.ry, self.ep)
        zp_part = np.repeat(z_p, sizes)
        mass = params.rho_s * area * zp_part * params.density_scale
        mmin = np.minimum.reduceat(mass, self.poff[:-1])
        if params.uniform_mass:            # mass scaling of the dynamics (see DEMParams)
            mass = np.repeat(mmin, sizes)
        self.invm = 1.0 / mass
        self.invI = np.zeros(N) if lock_rotation else 1.0 / (mass * j_per_m)
        self.solid_area_ref = np.add.reduceat(area, self.poff[:-1])
        self._set_time_steps(mmin)
        rmean = np.add.reduceat(self.rx, self.poff[:-1]) / sizes
        self.skin = params.skin * rmean

    def _init_pairs(self, packings, per_particle):
        """Verlet lists of the committed state (layout ``coff_c``), with the packings'
        tangential history, copied to the trial state (layout ``coff``)."""
        n_rve = self.n_rve
        lists = []
        cache = {}
        for r, p in enumerate(packings):
            key = id(p)
            if key not in cache:
                sl = slice(self.poff[r], self.poff[r + 1])
                s = np.ascontiguousarray(self.committed.s[sl])
                reach = np.ascontiguousarray(self.reach_ref[sl] * self._a(self.params.T_ref))
                cap = int(per_particle * p.n) + 16
                while True:
                    oi = np.zeros(cap, np.int32)
                    oj = np.zeros(cap, np.int32)
                    head = np.zeros(_CELL_BINS, np.int32)
                    nxt = np.zeros(p.n, np.int32)
                    m = build_pairs(s, reach, p.cell, self.skin[r], oi, oj, head, nxt)
                    if m == STATUS_PAIR_OVERFLOW:
                        cap *= 2
                        continue
                    if m == STATUS_CELL_TOO_SMALL:
                        raise ValueError("RVE cell too small for its grains (needs > 2 grain "
                                         "diameters per side)")
                    break
                order = np.lexsort((p.pairs[:, 1], p.pairs[:, 0]))
                pp = p.pairs[order].astype(np.int32)
                pf = p.ft[order].astype(float)
                ft = np.zeros(m)
                transfer_history(np.ascontiguousarray(pp[:, 0]), np.ascontiguousarray(pp[:, 1]),
                                 pf, len(pp), oi[:m], oj[:m], ft, m)
                cache[key] = (oi[:m].copy(), oj[:m].copy(), ft, cap)
            lists.append(cache[key])
        n_list = np.array([len(c[0]) for c in lists], dtype=np.int64)
        caps = np.maximum([c[3] for c in lists], (1.5 * n_list).astype(np.int64) + 16)
        self.coff = np.zeros(n_rve + 1, dtype=np.int64)        # trial: room to grow
        self.coff[1:] = np.cumsum(caps)
        self.coff_c = np.zeros(n_rve + 1, dtype=np.int64)      # committed: tight
        self.coff_c[1:] = np.cumsum((1.1 * n_list).astype(np.int64) + 16)
        self.trial.alloc_pairs(int(self.coff[-1]))
        self.committed.alloc_pairs(int(self.coff_c[-1]))
        for r, (oi, oj, ft, _) in enumerate(lists):
            c0 = self.coff_c[r]
            m = len(oi)
            self.committed.pi[c0:c0 + m] = oi
            self.committed.pj[c0:c0 + m] = oj
            self.committed.ft[c0:c0 + m] = ft
            self.committed.npair[r] = m
            self._set_up_chunk_done(r)
        self._each_chunk(lambda rv: self._copy(rv, self.committed, self.trial))

    def _set_up_chunk_done(self, r):
        """File-backed batch: page out the set-up chunk of ``_CHUNK`` RVEs that RVE
        ``r`` completes (so that the set-up never holds the whole batch in memory)."""
        if self.store is not None and ((r + 1) % _CHUNK == 0 or r + 1 == self.n_rve):
            self.page_out(np.arange((r // _CHUNK) * _CHUNK, r + 1))

    _SLOT_WORK = ("psi",)

    def _more_work(self, nw, cmax) -> dict:
        # warm-start normals of superellipse pairs, per trial pair slot (see
        # integrate.worker_view; file-backed and paged out with the trial state when the
        # batch has storage); disks need none
        if self.kind == KIND_DISK:
            return dict(psi=np.zeros((1, 2)))
        return dict(psi=self._zeros((int(self.coff[-1]), 2)))

    def _pair_row_length(self, cmax) -> int:
        # superellipses do not run the disk force loop: rows of length 1
        return super()._pair_row_length(cmax) if self.kind == KIND_DISK else 1

    def _relax_seeds(self):
        return self._w["psi"] if self.kind != KIND_DISK else super()._relax_seeds()

    def _empty_outputs(self):
        n = self.n_rve
        return dict(void_ratio=np.zeros(n), coordination=np.zeros(n),
                    fabric=np.zeros((n, 2, 2)), orientation_fabric=np.zeros((n, 2, 2)))

    def _copy(self, rves, src: MechState, dst: MechState):
        """Copy RVEs between the states (the destination's slots grown where needed)."""
        if dst is self.committed:
            self.coff_c = self._fit(dst, self.coff_c, rves, src.npair)
        else:
            self.coff = self._fit(dst, self.coff, rves, src.npair)
        copy_rves(rves, self.poff, self._offsets(src), self._offsets(dst), src.arrays(),
                  dst.arrays())

    def grain_table(self, st=None) -> GrainTable:
        """The grain table of the kernels, with the pair-slot layout of state ``st``
        (default the trial's; rebuilt per call: the layouts grow)."""
        return GrainTable(self.kind, self.poff, self._offsets(st), self.rx, self.ry, self.ep,
                          self.reach_ref, self.invm, self.invI, self.z_p,
                          self.solid_area_ref, self.dt, self.skin)


    @staticmethod
    def _polar(F):
        """Rotation angle and right stretch U (symmetrised) of the 2D increments F."""
        theta = np.arctan2(F[:, 1, 0] - F[:, 0, 1], F[:, 0, 0] + F[:, 1, 1])
        c, s = np.cos(theta), np.sin(theta)
        RT = np.stack([np.stack([c, s], -1), np.stack([-s, c], -1)], -2)
        U = RT @ F
        return theta, 0.5 * (U + U.swapaxes(-1, -2))

    def _grain_fields(self):
        grains = [self.rx, self.invm, self.invI]
        return grains if self.kind == KIND_DISK else grains + [self.ry, self.ep]

    def _rve_fields(self):
        return [self.dt, self.z_p, self.skin]

    def _record_grains(self):
        """Per-grain constants of a work record (:mod:`dem_kernel.records`)."""
        cols = [self.rx, self.reach_ref, self.invm, self.invI]
        return cols if self.kind == KIND_DISK else cols + [self.ry, self.ep]

    def _record_rves(self):
        """Per-RVE constants of a work record."""
        return [self.z_p, self.solid_area_ref, self.dt, self.skin, self.dt_crit]

    def _guest_fields(self, template, grains, rve_constants):
        """Grains, per-RVE constants and empty states of a guest batch
        (:meth:`BatchCore._guest`), from the columns of the two lists above."""
        self.kind, self.kind_name = template.kind, template.kind_name
        self._zeros = np.zeros
        self.pair_dtype = pair_dtype(int(np.diff(self.poff).max()))
        self.rx, self.reach_ref, self.invm, self.invI = grains[:4]
        self.ry, self.ep = ((grains[4], grains[5]) if self.kind != KIND_DISK
                            else (np.zeros(1), np.ones(1)))
        self.z_p, self.solid_area_ref, self.dt, self.skin, self.dt_crit = rve_constants
        self.committed, self.trial = (self._new_state(int(off[-1]))
                                      for off in (self.coff_c, self.coff))
        self._alloc_implicit()

    def _new_state(self, n_slots: int) -> MechState:
        """An empty state of this batch's grains and RVEs with ``n_slots`` pair slots."""
        return MechState(self.n_particles, n_slots, self.n_rve, with_velocity=False,
                         alloc=self._zeros, pairs=self.pair_dtype)

    def snapshot(self) -> dict:
        """In-memory copy of the committed state of every RVE (for undoing commits).

        ``restore(snapshot)`` puts the batch back exactly (bit for bit) where it was,
        even if pair lists grew in between. Used by the macro Newton to undo the
        committed sub-increments of a load step that fails in the end
        (``fe2dem.mechanics``). Costs a copy of the committed arrays (about half of
        :meth:`memory_bytes`); a file-backed batch's copy is in memory.
        """
        st = self.committed
        snap = {name: np.array(getattr(st, name), copy=True)
                for name in ("s", "th", "pi", "pj", "ft", "npair", "h", "T")}
        snap["coff"] = self.coff_c.copy()
        snap["history_label"] = self.history_label.copy()
        snap["_next_label"] = self._next_label
        snap["_resp_c"] = {k: v.copy() for k, v in self._resp_c.items()}
        snap["_out_c"] = {k: v.copy() for k, v in self._out_c.items()}
        return snap

    def restore(self, snap: dict) -> None:
        """Return to a :meth:`snapshot` (the trial is discarded)."""
        st = self.committed
        for name in ("s", "th", "npair", "h", "T"):
            getattr(st, name)[...] = snap[name]
        if np.array_equal(snap["coff"], self.coff_c):
            for name in ("pi", "pj", "ft"):
                getattr(st, name)[...] = snap[name]
        else:                      # pair lists grew since: move the saved ones over
            for name in ("pi", "pj", "ft"):
                getattr(st, name)[...] = 0
            move_pair_slots(snap["coff"], self.coff_c, snap["npair"],
                            (snap["pi"], snap["pj"], snap["ft"]), (st.pi, st.pj, st.ft))
        self.history_label[...] = snap["history_label"]
        self._next_label = snap["_next_label"]
        for k in self._resp_c:
            self._resp_c[k][...] = snap["_resp_c"][k]
        for k in self._out_c:
            self._out_c[k][...] = snap["_out_c"][k]
        self._dirty[:] = False
