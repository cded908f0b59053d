"""``RVEBatch3D``: many periodic 3D sphere RVEs advanced together under Gauss-point loads.

The 3D sibling of :class:`dem_kernel.batch.RVEBatch`, behind the same methods::

    batch = RVEBatch3D.from_packing(packing, n_rve, params)   # packing.dim == 3
    r = batch.apply(grad_du, temperature)    # (n, 3, 3), (n,): trial from the committed
    r.stress, r.tangent, r.conductivity      # (n, 3, 3), (n, 3, 3, 3, 3), (n, 3, 3)
    r.stress_mandel, r.tangent_mandel        # (n, 6), (n, 6, 6)
    batch.commit()
    batch.save_state(path); RVEBatch3D.load_state(path)   # checkpoint

``make_batch`` picks the class from ``packing.dim``. Same
:class:`~dem_kernel.params.DEMParams` (``z_p`` unused). With ``uniform_mass`` (mass
scaling of the dynamics) every sphere of an RVE gets the mass ``m`` of its lightest one
and the moment of inertia ``m R^2`` (2.5 x the solid sphere's): the rotational modes
then stay below the translational critical step also in a 12-contact lattice;
equilibria do not depend on inertia.
"""
from __future__ import annotations

import numpy as np

from .batch import RVEBatch
from .batch_core import _CELL_BINS, BatchCore
from .batch3d_io import BatchIO3D
from .cell3d import polar3, rotation_vector
from .contacts import STATUS_CELL_TOO_SMALL, STATUS_PAIR_OVERFLOW, transfer_history
from .contacts3d import build_pairs3
from .integrate import row_length
from .integrate3d import SPHERE_ROWS, TILE3
from .packing import Packing
from .params import DEMParams
from .state3d import MAX_SPHERES, PAIR_INDEX, MechState3, copy_rves3, history_counts3
from .tables3d import GrainTable3, LoadTable3, Outputs3, Workspace3



class RVEBatch3D(BatchCore, BatchIO3D):
    """A batch of periodic 3D sphere RVEs (struct of arrays, per-RVE offsets).

    Parameters
    ----------
    packings : list of Packing (``dim == 3``)
    params : DEMParams
    lock_rotation : bool
        Freeze sphere rotations.
    storage : str or path, optional
        Folder for file-backed states (:mod:`dem_kernel.store`); :meth:`page_out`
        releases the memory of idle RVEs. Results are bit for bit those in memory.

    Attributes
    ----------
    history_label : (n_rve,) int
        RVEs with equal labels are in identical committed states (as in 2D).
    """

    dim = 3
    _LoadTable = LoadTable3
    _Workspace = Workspace3
    _Outputs = Outputs3
    _ramp_round = 1.0 - 1e-9
    _WORK_INDEX = PAIR_INDEX
    _N_MATS = 14                    # rows of the kernel's 3 x 3 matrices (integrate3d.py)
    _PAIR_ROWS = SPHERE_ROWS        # per-pair rows of the force loop

    def _pair_row_length(self, cmax) -> int:
        # the force loop runs its pairs in tiles of TILE3 (integrate3d.compute_forces3)
        return super()._pair_row_length(min(cmax, TILE3))

    def _row_work(self, nw, nmax, cmax) -> dict:
        # The force loop's pair rows, the grain sums' rows and the rebuild's springs are
        # live one after the other in a step: one per-worker array holds all three
        # (``integrate3d.shared_rows``), with rows added where the sums or the springs
        # need more than the force loop's SPHERE_ROWS rows (7 B per particle of a
        # 64-RVE batch on two threads).
        length = self._pair_row_length(cmax)
        rows = max(SPHERE_ROWS, -(-4 * row_length(nmax) // length), -(-3 * cmax // length))
        return dict(pw=np.zeros((nw, rows, length)))

    def __init__(self, packings, params: DEMParams | None = None, lock_rotation: bool = False,
                 storage=None):
        if len(packings) == 0:
            raise ValueError("need at least one packing")
        if any(p.dim != 3 for p in packings):
            raise ValueError("RVEBatch3D needs 3D (sphere) packings; use RVEBatch for 2D")
        if max(p.n for p in packings) > MAX_SPHERES:
            raise ValueError(f"an RVE holds at most {MAX_SPHERES} spheres")
        self.kind_name = "sphere"
        sizes = self._start(packings, params, storage)
        params = self.params
        self._set_grains(packings, sizes, lock_rotation)
        self.committed, self.trial = self._new_state(0), self._new_state(0)
        for r, p in enumerate(packings):
            s = p.positions @ np.linalg.inv(p.cell).T
            self.committed.s[self.poff[r]:self.poff[r + 1]] = s - np.floor(s)
            self.committed.h[r] = p.cell
            self.committed.T[r] = params.T_ref
        if self.params.solver != "explicit":
            raise ValueError(f"DEMParams.solver={self.params.solver!r} needs disk RVEs; "
                             "sphere RVEs relax explicitly (solver='explicit')")
        self._warn_friction(packings)
        self._alloc_load()
        self._init_pairs(packings)
        self._alloc_work()
        self._label_histories(packings)
        # the trial holds every Verlet pair, the committed state only those with a history
        self._start_responses(self.trial)

    # ----------------------------------------------------------------- set-up
    def _set_grains(self, packings, sizes, lock_rotation):
        """Radii, inverse masses and inertia, solid volumes, time steps, skins."""
        p = self.params
        self.rad = np.concatenate([pk.radius for pk in packings])
        vol = 4.0 / 3.0 * np.pi * self.rad ** 3
        mass = p.rho_s * vol * p.density_scale
        mmin = np.minimum.reduceat(mass, self.poff[:-1])
        inertia = 0.4 * mass * self.rad ** 2
        if p.uniform_mass:              # mass scaling of the dynamics (module docstring)
            mass = np.repeat(mmin, sizes)
            inertia = mass * self.rad ** 2
        self.invm = 1.0 / mass
        self.invI = np.zeros(self.n_particles) if lock_rotation else 1.0 / inertia
        self.solid_ref = np.add.reduceat(vol, self.poff[:-1])
        self._set_time_steps(mmin)
        self.skin = p.skin * np.add.reduceat(self.rad, self.poff[:-1]) / sizes

    def _build(self, r, s, cell, cap):
        """Verlet list of one RVE at T_ref (grown until it fits): (pi, pj, m)."""
        reach = np.ascontiguousarray(self.rad[self.poff[r]:self.poff[r + 1]]
                                     * self._a(self.params.T_ref))
        while True:
            oi = np.zeros(cap, PAIR_INDEX)
            oj = np.zeros(cap, PAIR_INDEX)
            m = build_pairs3(np.ascontiguousarray(s), reach, cell, self.skin[r], oi, oj,
                             np.zeros(_CELL_BINS, np.int32), np.zeros(len(s), np.int32))
            if m == STATUS_PAIR_OVERFLOW:
                cap *= 2
                continue
            if m == STATUS_CELL_TOO_SMALL:
                raise ValueError("RVE cell too small for its grains (needs > 2 grain "
                                 "diameters across every face)")
            return oi[:m].copy(), oj[:m].copy(), m

    def _init_pairs(self, packings):
        """Verlet lists of the trial state (layout ``coff``) with the packings'
        tangential history, the committed state (layout ``coff_c``: its pairs with a
        history only) copied from it."""
        cache = {}
        lists = []
        for r, p in enumerate(packings):
            if id(p) not in cache:
                s = self.committed.s[self.poff[r]:self.poff[r + 1]]
                oi, oj, m = self._build(r, s, p.cell, int(self.params.pair_capacity * p.n) + 16)
                order = np.lexsort((p.pairs[:, 1], p.pairs[:, 0]))
                pp = p.pairs[order].astype(PAIR_INDEX)
                ft = np.zeros((m, 3))
                transfer_history(np.ascontiguousarray(pp[:, 0]),
                                 np.ascontiguousarray(pp[:, 1]),
                                 np.ascontiguousarray(p.ft[order]), len(pp), oi, oj, ft, m)
                cache[id(p)] = (oi, oj, ft, max(int(1.1 * m) + 16, p.n))
            lists.append(cache[id(p)])
        self.coff = np.zeros(self.n_rve + 1, dtype=np.int64)
        self.coff[1:] = np.cumsum([c[3] for c in lists])
        tr = self.trial
        tr.alloc_pairs(int(self.coff[-1]))
        for r, (oi, oj, ft, _) in enumerate(lists):
            c0 = self.coff[r]
            m = len(oi)
            tr.pi[c0:c0 + m] = oi
            tr.pj[c0:c0 + m] = oj
            tr.ft[c0:c0 + m] = ft
            tr.npair[r] = m
        for name in ("s", "h", "T"):
            getattr(tr, name)[...] = getattr(self.committed, name)
        self.coff_c = np.zeros_like(self.coff)
        self._copy(np.arange(self.n_rve, dtype=np.int64), tr, self.committed)

    def _empty_outputs(self):
        n = self.n_rve
        return dict(void_ratio=np.zeros(n), porosity=np.zeros(n), coordination=np.zeros(n),
                    fabric=np.zeros((n, 3, 3)))

    def _copy(self, rves, src, dst):
        """Copy RVEs between the states: to the committed one, only the pairs with a
        tangential history (the destination's slots grown where they would not fit)."""
        if dst is self.committed:
            counts = np.zeros(self.n_rve, np.int64)
            history_counts3(rves, self.coff, src.npair, src.ft, counts)
            self.coff_c = self._fit(dst, self.coff_c, rves, counts)
            copy_rves3(rves, self.poff, self.coff, self.coff_c, src.arrays(), dst.arrays(),
                       True)
        else:
            self.coff = self._fit(dst, self.coff, rves, src.npair)
            copy_rves3(rves, self.poff, self.coff_c, self.coff, src.arrays(), dst.arrays(),
                       False)

    def grain_table(self, st=None) -> GrainTable3:
        return GrainTable3(self.poff, self._offsets(st), self.rad, self.invm, self.invI,
                           self.solid_ref, self.dt, self.skin)

    @staticmethod
    def _polar(F):
        """Rotation vector and right stretch U of the 3D increments F."""
        R, U = polar3(F)
        return rotation_vector(R), U

    def _grain_fields(self):
        return [self.rad, self.invm, self.invI]

    def _rve_fields(self):
        return [self.dt, self.skin]

    def _record_grains(self):
        """Per-sphere constants of a work record (:mod:`dem_kernel.records`)."""
        return [self.rad, self.invm, self.invI]

    def _record_rves(self):
        """Per-RVE constants of a work record."""
        return [self.solid_ref, self.dt, self.skin, self.dt_crit]

    def _guest_fields(self, template, grains, rve_constants):
        """Grains, per-RVE constants and empty states of a guest batch
        (:meth:`~dem_kernel.batch_core.BatchCore._guest`)."""
        self.kind_name = template.kind_name
        self.rad, self.invm, self.invI = grains
        self.solid_ref, self.dt, self.skin, self.dt_crit = rve_constants
        self.committed, self.trial = (self._new_state(int(off[-1]))
                                      for off in (self.coff_c, self.coff))

    def _new_state(self, n_slots: int) -> MechState3:
        """An empty state of this batch's spheres and RVEs with ``n_slots`` pair slots
        (file-backed where the batch has a store)."""
        alloc = self.store.zeros if self.store is not None else np.zeros
        return MechState3(self.n_particles, n_slots, self.n_rve, alloc)

    def to_packing(self, r: int = 0, trial: bool = False) -> Packing:
        """Packing of RVE ``r`` at its committed (or trial) state, at T_ref radii."""
        st = self.trial if trial else self.committed
        sl = slice(self.poff[r], self.poff[r + 1])
        h = st.h[r].copy()
        c0 = (self.coff if trial else self.coff_c)[r]
        m = int(st.npair[r])
        pairs = np.stack([st.pi[c0:c0 + m], st.pj[c0:c0 + m]], 1).astype(np.int64)
        ft = st.ft[c0:c0 + m].copy()
        keep = np.any(ft != 0.0, axis=1)
        return Packing(cell=h, positions=st.s[sl] @ h.T, radius=self.rad[sl].copy(),
                       kind="sphere", dim=3, pairs=pairs[keep], ft=ft[keep])


def make_batch(packing: Packing, n_rve: int, params: DEMParams | None = None, **kw):
    """Batch of ``n_rve`` copies of ``packing``: an :class:`~dem_kernel.batch.RVEBatch`
    for a 2D packing, an :class:`RVEBatch3D` for a 3D one (same methods)."""
    cls = RVEBatch3D if packing.dim == 3 else RVEBatch
    return cls.from_packing(packing, n_rve, params, **kw)
