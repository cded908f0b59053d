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

import warnings

import numba
import numpy as np

from .batch import Response, RunTimers, RVEBatch
from .batch3d_io import BatchIO3D
from .cell3d import polar3, rotation_vector
from .contacts import (STATUS_CELL_TOO_SMALL, STATUS_NOT_CONVERGED, STATUS_PAIR_OVERFLOW,
                       STATUS_UNSTABLE)
from .contacts3d import build_pairs3, transfer_history3
from .homogenise3d import homogenise_batch3
from .integrate3d import relax_batch3
from .packing import Packing
from .params import DEMParams
from .store import DiskStore, runs
from .state3d import (MAX_SPHERES, PAIR_INDEX, MechState3, copy_rves3, history_counts3,
                      move_pair_slots3)
from .tables import ContactLaw, RelaxOut, RelaxParams
from .tables3d import GrainTable3, LoadTable3, Outputs3, Workspace3

_MAX_BINS = 16 ** 3
_SCHEMES = {"damped": 0, "fire": 1}
_EYE = np.eye(3)


class RVEBatch3D(BatchIO3D):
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

    #: where the batch's work is timed (as RVEBatch.timers)
    timers = RunTimers()

    def __init__(self, packings, params: DEMParams | None = None, lock_rotation: bool = False,
                 storage=None):
        params = DEMParams() if params is None else params
        params.validate()
        if len(packings) == 0:
            raise ValueError("need at least one packing")
        if any(p.dim != 3 for p in packings):
            raise ValueError("RVEBatch3D needs 3D (sphere) packings; use RVEBatch for 2D")
        if max(p.n for p in packings) > MAX_SPHERES:
            raise ValueError(f"an RVE holds at most {MAX_SPHERES} spheres")
        self.params = params
        self.kind_name = "sphere"
        self.n_rve = n_rve = len(packings)
        sizes = np.array([p.n for p in packings], dtype=np.int64)
        self.poff = np.zeros(n_rve + 1, dtype=np.int64)
        self.poff[1:] = np.cumsum(sizes)
        self.n_particles = N = int(self.poff[-1])
        self._set_grains(packings, sizes, lock_rotation)
        self.store = DiskStore(storage) if storage is not None else None
        alloc = self.store.zeros if self.store is not None else np.zeros
        self.committed = MechState3(N, 0, n_rve, alloc)
        self.trial = MechState3(N, 0, n_rve, alloc)
        for r, p in enumerate(packings):
            s = p.positions @ np.linalg.inv(p.cell).T
            self.committed.s[self.poff[r]:self.poff[r + 1]] = s - np.floor(s)
            self.committed.h[r] = p.cell
            self.committed.T[r] = params.T_ref
        self._alloc_load()
        self._init_pairs(packings)
        self._alloc_work()
        self._resp_c, self._out_c = self._empty_response(), self._empty_outputs()
        self._dirty = np.zeros(n_rve, dtype=bool)
        first: dict = {}
        self.history_label = np.array([first.setdefault(id(p), r)
                                       for r, p in enumerate(packings)], dtype=np.int64)
        self._next_label = n_rve
        self._homogenise(np.arange(n_rve, dtype=np.int64), self.trial, self._resp_c,
                         self._out_c)
        self._resp_t = {k: v.copy() for k, v in self._resp_c.items()}
        self._out_t = {k: v.copy() for k, v in self._out_c.items()}

    @classmethod
    def from_packing(cls, packing: Packing, n_rve: int, params: DEMParams | None = None,
                     lock_rotation: bool = False, storage=None) -> "RVEBatch3D":
        """Batch of ``n_rve`` identical copies of ``packing``."""
        if int(n_rve) != n_rve or n_rve < 1:
            raise ValueError(f"n_rve must be a positive integer, got {n_rve!r}")
        return cls([packing] * int(n_rve), params, lock_rotation=lock_rotation,
                   storage=storage)

    def __repr__(self) -> str:
        return (f"RVEBatch3D(n_rve={self.n_rve}, particles={self.n_particles}, "
                f"memory={self.memory_bytes() / 1e6:.1f} MB)")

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
        self.dt_crit = np.sqrt(mmin / max(p.kn, p.kt))
        if p.dt is not None:
            if np.any(p.dt > self.dt_crit):
                raise ValueError(f"DEM time step dt={p.dt:.3e} s exceeds the critical step "
                                 f"sqrt(m_min/k_max)={self.dt_crit.min():.3e} s")
            self.dt = np.full(self.n_rve, float(p.dt))
        else:
            self.dt = p.dt_safety * self.dt_crit
        self.skin = p.skin * np.add.reduceat(self.rad, self.poff[:-1]) / sizes

    def _build(self, r, s, cell, cap):
        """Verlet list of one RVE at T_ref (grown until it fits): (pi, pj, m)."""
        reach = np.ascontiguousarray(self.rad[self.poff[r]:self.poff[r + 1]]
                                     * self._a(self.params.T_ref))
        while True:
            oi = np.zeros(cap, PAIR_INDEX)
            oj = np.zeros(cap, PAIR_INDEX)
            m = build_pairs3(np.ascontiguousarray(s), reach, cell, self.skin[r], oi, oj,
                             np.zeros(_MAX_BINS, np.int32), np.zeros(len(s), np.int32))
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
                transfer_history3(np.ascontiguousarray(pp[:, 0]),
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

    @staticmethod
    def _regrow(st, off, new_caps):
        """Move the pair slots of state ``st`` (layout ``off``) into a layout of
        capacities ``new_caps``; returns the new offsets."""
        new_off = np.zeros_like(off)
        new_off[1:] = np.cumsum(new_caps)
        old = (st.pi, st.pj, st.ft)
        st.alloc_pairs(int(new_off[-1]))
        move_pair_slots3(off, new_off, st.npair, old, (st.pi, st.pj, st.ft))
        return new_off

    def _grow_pairs(self, factor=1.5):
        """More trial pair slots (after an overflow)."""
        caps = (np.diff(self.coff) * factor).astype(np.int64) + 16
        self.coff = self._regrow(self.trial, self.coff, caps)
        self._alloc_work()

    def _alloc_work(self):
        nw = numba.get_num_threads()
        nmax = int(np.diff(self.poff).max())
        cmax = int(np.diff(self.coff).max())
        self._nw = nw
        self._w = dict(f=np.zeros((nw, nmax, 3)), tq=np.zeros((nw, nmax, 3)),
                       disp=np.zeros((nw, nmax)), reach=np.zeros((nw, nmax)),
                       ti=np.zeros((nw, cmax), PAIR_INDEX), tj=np.zeros((nw, cmax), PAIR_INDEX),
                       tft=np.zeros((nw, cmax, 3)), head=np.zeros((nw, _MAX_BINS), np.int32),
                       nxt=np.zeros((nw, nmax), np.int32), mats=np.zeros((nw, 14, 3, 3)),
                       v=np.zeros((nw, nmax, 3)), om=np.zeros((nw, nmax, 3)))

    def _alloc_load(self):
        n = self.n_rve
        self._w_rot = np.zeros((n, 3))
        self._U = np.zeros((n, 3, 3))
        self._a0 = np.ones(n)
        self._a1 = np.ones(n)
        self._nramp = np.ones(n, np.int64)
        self._status = np.zeros(n, np.int64)
        self._steps = np.zeros(n, np.int64)
        self._ratio = np.zeros(n)
        self._a_arr = np.ones(n)
        self._h_start = np.zeros((n, 3, 3))
        self._g_trial = np.zeros((n, 3, 3))

    def _empty_response(self):
        n = self.n_rve
        return dict(stress=np.zeros((n, 3, 3)), tangent=np.zeros((n, 3, 3, 3, 3)),
                    conductivity=np.zeros((n, 3, 3)), heat_capacity=np.zeros(n))

    def _empty_outputs(self):
        n = self.n_rve
        return dict(void_ratio=np.zeros(n), porosity=np.zeros(n), coordination=np.zeros(n),
                    fabric=np.zeros((n, 3, 3)))

    def _a(self, T):
        """Grain length factor of Eq. 16: 1 + beta (T - T_ref)."""
        return 1.0 + self.params.beta * (np.asarray(T, dtype=float) - self.params.T_ref)

    def _copy(self, rves, src, dst):
        """Copy RVEs between the states: to the committed one, only the pairs with a
        tangential history (its slots grown first where they would not fit)."""
        if dst is self.committed:
            counts = np.zeros(self.n_rve, np.int64)
            history_counts3(rves, self.coff, src.npair, src.ft, counts)
            caps = np.diff(self.coff_c)
            if np.any(counts > caps):
                caps = np.maximum(caps, (1.1 * counts).astype(np.int64) + 16)
                self.coff_c = self._regrow(self.committed, self.coff_c, caps)
            copy_rves3(rves, self.poff, self.coff, self.coff_c, src.arrays(), dst.arrays(),
                       True)
        else:
            copy_rves3(rves, self.poff, self.coff_c, self.coff, src.arrays(), dst.arrays(),
                       False)

    def grain_table(self) -> GrainTable3:
        return GrainTable3(self.poff, self.coff, self.rad, self.invm, self.invI,
                           self.solid_ref, self.dt, self.skin)

    def _homogenise(self, rves, st, resp, out):
        p = self.params
        self._a_arr[:] = self._a(st.T)
        law = ContactLaw(float(p.kn), float(p.kt), float(p.mu), float(p.eta),
                         float(p.rho_s * p.c_s))
        homogenise_batch3(rves, self.grain_table(), st.arrays(), self._a_arr, law,
                          Outputs3(resp["stress"], resp["tangent"], resp["conductivity"],
                                   resp["heat_capacity"], out["fabric"], out["porosity"],
                                   out["void_ratio"], out["coordination"]))

    # -------------------------------------------------------------------- API
    def _check_inputs(self, grad_du, temperature, active):
        n = self.n_rve
        g = np.asarray(grad_du, dtype=float)
        if g.shape != (n, 3, 3):
            raise ValueError(f"grad_du must have shape ({n}, 3, 3), got {g.shape}")
        T = np.asarray(temperature, dtype=float)
        if T.shape == () and n == 1:
            T = T.reshape(1)
        if T.shape != (n,):
            raise ValueError(f"temperature must have shape ({n},), got {T.shape}")
        if not (np.all(np.isfinite(g)) and np.all(np.isfinite(T))):
            raise ValueError("grad_du or temperature contains NaN or inf")
        if np.any(np.linalg.det(_EYE + g) <= 0):
            raise ValueError("I + grad_du must have a positive determinant")
        if np.any(self._a(T) <= 0):
            raise ValueError("temperature gives non-positive grain sizes (1 + beta (T - T_ref) <= 0)")
        act = np.ones(n, dtype=bool) if active is None else np.asarray(active)
        if act.shape != (n,):
            raise ValueError(f"active must have shape ({n},), got {act.shape}")
        return g, T, act.astype(bool)

    def _set_load(self, rves, g, T, cont):
        """Ramp data of ``apply`` for RVEs ``rves`` (polar decomposition, grain length
        factors, ramp lengths, start cells); ``cont``: continue from the trial."""
        p = self.params
        c_r = cont[rves]
        F = _EYE + g[rves]
        Fl = _EYE + self._g_trial[rves]
        F = np.where(c_r[:, None, None], F @ np.linalg.inv(Fl), F)
        R, U = polar3(F)
        a0 = self._a(np.where(c_r, self.trial.T[rves], self.committed.T[rves]))
        a1 = self._a(T[rves])
        strain = np.abs(U - _EYE).max(axis=(1, 2))
        thermal = np.abs(a1 / a0 - 1.0)
        # (1 - 1e-9): a load whose rotated copy differs by round-off gets the same ramp
        nramp = np.maximum(1, np.ceil(np.maximum(strain, thermal) / p.strain_per_step
                                      * (1.0 - 1e-9)))
        self._w_rot[rves] = rotation_vector(R)
        self._U[rves] = U
        self._a0[rves] = a0
        self._a1[rves] = a1
        self._nramp[rves] = np.minimum(nramp, p.max_steps).astype(np.int64)
        self._h_start[rves] = np.where(c_r[:, None, None], self.trial.h[rves],
                                       self.committed.h[rves])

    def _relax(self, rves, g, T, act, cont):
        """Relax RVEs ``rves`` (trial from the committed state, or continued where
        ``cont``), growing the pair lists and restarting on an overflow."""
        p = self.params
        ctl = RelaxParams(float(p.kn), float(p.kt), float(p.mu), float(p.damping),
                          float(p.ftol), int(p.min_steps), int(p.max_steps),
                          _SCHEMES[p.relaxation], float(p.fire_dt_max))
        for attempt in range(12):
            self._copy(np.flatnonzero(act & ~cont).astype(np.int64), self.committed,
                       self.trial)
            if numba.get_num_threads() != self._nw:
                self._alloc_work()
            tr = self.trial
            self._status[rves] = 0
            relax_batch3(rves, self._nw, self.grain_table(), tr.arrays(),
                         LoadTable3(self._h_start, self._w_rot, self._U, self._a0, self._a1,
                                    self._nramp),
                         ctl, Workspace3(**self._w),
                         RelaxOut(self._status, self._steps, self._ratio))
            if np.any(self._status[rves] == STATUS_PAIR_OVERFLOW):
                self._grow_pairs()
                if np.any(cont):
                    cont[:] = False
                    self._set_load(rves, g, T, cont)
                continue
            return
        raise RuntimeError("pair list keeps overflowing")

    def apply(self, grad_du, temperature, active=None, start: str = "committed") -> Response:
        """Trial response to displacement-gradient increments ``grad_du`` (n, 3, 3) since
        the last commit and temperatures (n,), as :meth:`dem_kernel.batch.RVEBatch.apply`
        (``active``, ``start="trial"`` alike)."""
        if start not in ("committed", "trial"):
            raise ValueError(f"start must be 'committed' or 'trial', got {start!r}")
        cont = self._dirty.copy() if start == "trial" else np.zeros(self.n_rve, bool)
        self._dirty[:] = False
        g, T, act = self._check_inputs(grad_du, temperature, active)
        rves = np.flatnonzero(act).astype(np.int64)
        n = self.n_rve
        info = dict(steps=np.zeros(n, np.int64), converged=np.ones(n, bool),
                    unbalanced=np.zeros(n), status=np.zeros(n, np.int64))
        if rves.size:
            cont &= act
            self._set_load(rves, g, T, cont)
            with self.timers("dem"):
                self._relax(rves, g, T, act, cont)
            RVEBatch._count_steps(self, rves)
            st = self._status[rves]
            if np.any(st == STATUS_CELL_TOO_SMALL):
                raise ValueError("deformed RVE cell became too small or too sheared for its "
                                 "grains (cell width < 2 x cut-off)")
            n_bad = int(np.sum(st == STATUS_UNSTABLE))
            n_cap = int(np.sum(st == STATUS_NOT_CONVERGED))
            if n_bad or n_cap:
                warnings.warn(f"dem_kernel: {n_cap} RVE(s) hit max_steps="
                              f"{self.params.max_steps} before ftol={self.params.ftol:g}, "
                              f"{n_bad} unstable (see Response.status)", RuntimeWarning,
                              stacklevel=2)
            self.trial.T[rves] = T[rves]
            with self.timers("homogenisation"):
                self._homogenise(rves, self.trial, self._resp_t, self._out_t)
            info["steps"][rves] = self._steps[rves]
            info["converged"][rves] = st == 0
            info["unbalanced"][rves] = self._ratio[rves]
            info["status"][rves] = st
        for src, dst in ((self._resp_c, self._resp_t), (self._out_c, self._out_t)):
            for k in dst:
                dst[k][~act] = src[k][~act]
        self._g_trial[act] = g[act]
        self._dirty[:] = act
        return Response(**{k: v.copy() for k, v in self._resp_t.items()}, **info)

    def update(self, grad_du, temperature, active=None) -> Response:
        """Alias of ``apply``."""
        return self.apply(grad_du, temperature, active)

    def discard(self) -> None:
        """Forget the trial states."""
        self._dirty[:] = False

    def commit(self) -> None:
        """Accept the trial state of the RVEs computed by the last ``apply``."""
        rves = np.flatnonzero(self._dirty).astype(np.int64)
        if rves.size:
            self._copy(rves, self.trial, self.committed)
            self.history_label[rves] = self._next_label + np.arange(rves.size)
            self._next_label += rves.size
            for src, dst in ((self._resp_t, self._resp_c), (self._out_t, self._out_c)):
                for k in dst:
                    dst[k][rves] = src[k][rves]
        self._dirty[:] = False

    def committed_response(self) -> Response:
        """Response of the committed state (no DEM steps are run)."""
        n = self.n_rve
        return Response(**{k: v.copy() for k, v in self._resp_c.items()},
                        steps=np.zeros(n, np.int64), converged=np.ones(n, bool),
                        unbalanced=np.zeros(n), status=np.zeros(n, np.int64))

    def outputs(self, trial: bool = False) -> dict:
        """'void_ratio', 'porosity', 'coordination' (2 N_c / N_p) (n,) and 'fabric'
        (n, 3, 3) (contact normals, trace 1) of the committed (or trial) state."""
        src = self._out_t if trial else self._out_c
        return {k: v.copy() for k, v in src.items()}

    def memory_bytes(self) -> int:
        """Bytes held by the batch: both states, grains, per-RVE data, scratch, responses."""
        arrs = [self.poff, self.coff, self.coff_c, self.rad, self.invm, self.invI, self.solid_ref,
                self.dt, self.dt_crit, self.skin, self._w_rot, self._U, self._a0, self._a1,
                self._nramp, self._status, self._steps, self._ratio, self._a_arr,
                self._h_start, self._g_trial, self._dirty, self.history_label]
        total = sum(a.nbytes for a in arrs) + self.committed.nbytes() + self.trial.nbytes()
        total += sum(a.nbytes for a in self._w.values())
        for d in (self._resp_c, self._resp_t, self._out_c, self._out_t):
            total += sum(a.nbytes for a in d.values())
        return int(total)

    def page_out(self, rves=None) -> int:
        """Release the memory of the states of RVEs ``rves`` (default: all) of a batch
        with ``storage`` (read back on the next access; a no-op without storage).
        Returns the bytes released."""
        if self.store is None:
            return 0
        rves = np.arange(self.n_rve) if rves is None else np.asarray(rves, np.int64)
        done = 0
        for st, coff in ((self.committed, self.coff_c), (self.trial, self.coff)):
            done += self.store.page_out(st.s, *runs(rves, self.poff))
            for arr in (st.pi, st.pj, st.ft):
                done += self.store.page_out(arr, *runs(rves, coff))
        return done

    def copy_trial(self, src, dst) -> None:
        """Give RVEs ``dst`` the trial of RVEs ``src`` (state, response, outputs, load,
        something to commit), as :meth:`dem_kernel.batch.RVEBatch.copy_trial`: shares
        one computation between RVEs known to be identical. ``ValueError`` if a pair
        differs in sphere count, pair capacity or grains."""
        src = np.asarray(src, dtype=np.int64).reshape(-1)
        dst = np.asarray(dst, dtype=np.int64).reshape(-1)
        n = self.n_rve
        if src.shape != dst.shape or np.any((src < 0) | (src >= n) | (dst < 0) | (dst >= n)):
            raise ValueError(f"src and dst must be equally long lists of RVEs in [0, {n})")
        if np.unique(dst).size != dst.size:
            raise ValueError("dst lists an RVE more than once")
        if src.size == 0:
            return
        npart, caps = np.diff(self.poff), np.diff(self.coff)
        bad = (npart[src] != npart[dst]) | (caps[src] != caps[dst])
        if not bad.any():
            ps, pd = _span(self.poff, src, npart[src]), _span(self.poff, dst, npart[src])
            bad = bad | np.any([x[ps] != x[pd] for x in (self.rad, self.invm, self.invI)])
            bad |= (self.dt[src] != self.dt[dst]) | (self.skin[src] != self.skin[dst])
        if np.any(bad):
            raise ValueError("cannot copy the trial between RVEs of different spheres or "
                             "pair capacity")
        tr = self.trial
        tr.s[pd] = tr.s[ps]
        m = tr.npair[src]
        cs, cd = _span(self.coff, src, m), _span(self.coff, dst, m)
        for x in (tr.pi, tr.pj, tr.ft):
            x[cd] = x[cs]
        for x in (self.trial.npair, self.trial.h, self.trial.T, self._g_trial, self._dirty,
                  self._status, self._ratio, *self._resp_t.values(), *self._out_t.values()):
            x[dst] = x[src]
        self._steps[dst] = 0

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


def _span(off, rves, length):
    """Flat indices off[r] + 0 .. length[r] - 1 of the listed RVEs, concatenated."""
    end = np.cumsum(length)
    return np.repeat(off[rves] - end + length, length) + np.arange(int(end[-1]))


def make_batch(packing: Packing, n_rve: int, params: DEMParams | None = None, **kw):
    """Batch of ``n_rve`` copies of ``packing``: an :class:`~dem_kernel.batch.RVEBatch`
    for a 2D packing, an :class:`RVEBatch3D` for a 3D one (same methods)."""
    cls = RVEBatch3D if packing.dim == 3 else RVEBatch
    return cls.from_packing(packing, n_rve, params, **kw)
