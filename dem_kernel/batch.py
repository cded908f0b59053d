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

import contextlib
import sys
import warnings
from dataclasses import dataclass

import numba
import numpy as np

from .batch_io import BatchIO
from .contacts import (STATUS_CELL_TOO_SMALL, STATUS_NOT_CONVERGED, STATUS_OK,
                       STATUS_PAIR_OVERFLOW, STATUS_UNSTABLE, build_pairs, transfer_history)
from .homogenise import Outputs, homogenise_batch
from .geometry import KIND_DISK, KIND_SUPERELLIPSE
from .integrate import relax_batch
from .mandel import stress_to_mandel, tangent_to_mandel  # noqa: F401 (re-exported)
from .packing import Packing
from .params import DEMParams
from .probes import BatchProbes
from .shapes import areas, polar_moment_per_mass
from .store import DiskStore, runs
from .superellipse import bounding_radii
from .tables import ContactLaw, GrainTable, LoadTable, RelaxOut, RelaxParams, Workspace
from .state import MechState, copy_rves, move_pair_slots, pair_dtype

_MAX_BINS_SIDE = 64
_CHUNK = 256        # RVEs per set-up chunk of a file-backed batch
_SCHEMES = {"damped": 0, "fire": 1}       # DEMParams.relaxation -> relax_rve's scheme


@dataclass
class Response:
    """Homogenised response of a batch (arrays are copies, shape leading dim n_rve).

    Attributes
    ----------
    stress : (n, 2, 2)          Love stress (Eq. 17), Pa, tension positive, not symmetrised
    tangent : (n, 2, 2, 2, 2)   D_ijkl (Eq. 18), Pa: d sigma_ij = D_ijkl d u_k,l
    conductivity : (n, 2, 2)    k_ij (Eq. 13 rebuilt), W/(m K)
    heat_capacity : (n,)        volumetric heat capacity rho c, J/(m^3 K)
    steps : (n,) int            DEM steps taken in the last apply (0: not recomputed)
    converged : (n,) bool       equilibrium reached (unbalanced ratio < ftol)
    unbalanced : (n,)           final unbalanced-force ratio
    status : (n,) int           0 ok, 1 step cap hit, -1 pair overflow, -2 cell too small,
                                -3 unstable (an overlap > 1/4 of its centre distance, or NaN)
    """

    stress: np.ndarray
    tangent: np.ndarray
    conductivity: np.ndarray
    heat_capacity: np.ndarray
    steps: np.ndarray
    converged: np.ndarray
    unbalanced: np.ndarray
    status: np.ndarray

    @property
    def stress_mandel(self) -> np.ndarray:
        """(n, 3) symmetrised stress [s11, s22, sqrt2 s12]."""
        return stress_to_mandel(self.stress)

    @property
    def tangent_mandel(self) -> np.ndarray:
        """(n, 3, 3) minor- and major-symmetrised tangent in Mandel form."""
        return tangent_to_mandel(self.tangent)


class RunTimers:
    """The run's timers (``fe2dem.timing.RUN``) where fe2dem is loaded, else none: the
    batch times its DEM (``"dem"``) and homogenisation sections and counts its ramp and
    relaxation steps there without depending on fe2dem. A Scene gives its batch its own
    timers (``batch.timers``)."""

    @staticmethod
    def _run():
        timing = sys.modules.get("fe2dem.timing")
        return None if timing is None else timing.RUN

    def __call__(self, name: str, absorb: bool = False):
        run = self._run()
        return contextlib.nullcontext() if run is None else run(name, absorb)

    def count(self, name: str, n: int) -> None:
        run = self._run()
        if run is not None:
            run.count(name, n)


class RVEBatch(BatchIO, BatchProbes):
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

    #: where the batch's work is timed (fe2dem.timing.Timers or :class:`RunTimers`)
    timers = RunTimers()

    def __init__(self, packings, params: DEMParams | None = None, lock_rotation: bool = False,
                 storage=None):
        params = DEMParams() if params is None else params
        params.validate()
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
        self.params = params
        self.kind_name = packings[0].kind
        self.kind = KIND_DISK if self.kind_name == "disk" else KIND_SUPERELLIPSE
        self.n_rve = n_rve = len(packings)
        sizes = np.array([p.n for p in packings], dtype=np.int64)
        self.poff = np.zeros(n_rve + 1, dtype=np.int64)
        self.poff[1:] = np.cumsum(sizes)
        N = int(self.poff[-1])
        self.n_particles = N
        self._set_grains(packings, sizes, lock_rotation)
        # ---- states
        self.store = DiskStore(storage) if storage is not None else None
        self._zeros = self.store.zeros if self.store is not None else np.zeros
        self.pair_dtype = pair_dtype(int(sizes.max()))
        self.committed = MechState(N, 0, n_rve, with_velocity=False, alloc=self._zeros,
                                   pairs=self.pair_dtype)
        self.trial = MechState(N, 0, n_rve, with_velocity=False, alloc=self._zeros,
                               pairs=self.pair_dtype)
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
        self._alloc_load()
        self._init_pairs(packings, params.pair_capacity)
        self._alloc_work()
        # ---- responses
        self._resp_c = self._empty_response()
        self._resp_t = self._empty_response()
        self._out_c = self._empty_outputs()
        self._out_t = self._empty_outputs()
        self._dirty = np.zeros(n_rve, dtype=bool)
        # history labels: RVEs built from the same Packing object start in identical
        # states (same grains, pair lists, cell, time step); a commit gives each RVE it
        # touches a label of its own (see ``history_label``)
        first: dict = {}
        self.history_label = np.array([first.setdefault(id(p), r)
                                       for r, p in enumerate(packings)], dtype=np.int64)
        self._next_label = n_rve
        self._each_chunk(lambda rv: self._homogenise(rv, self.committed, self._resp_c,
                                                     self._out_c))
        self._resp_t = {k: v.copy() for k, v in self._resp_c.items()}
        self._out_t = {k: v.copy() for k, v in self._out_c.items()}

    def _set_grains(self, packings, sizes, lock_rotation):
        """Grain table: shapes, inertia, time steps and Verlet skins (constant; lengths
        scale with T, mass does not)."""
        params = self.params
        n_rve = self.n_rve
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
        # ---- time step: safety * critical step sqrt(m_min / k_max) per RVE
        kmax = max(params.kn, params.kt)
        self.dt_crit = np.sqrt(mmin / kmax)
        if params.dt is not None:
            if np.any(params.dt > self.dt_crit):
                raise ValueError(
                    f"DEM time step dt={params.dt:.3e} s exceeds the critical step "
                    f"sqrt(m_min/k_max)={self.dt_crit.min():.3e} s")
            self.dt = np.full(n_rve, float(params.dt))
        else:
            self.dt = params.dt_safety * self.dt_crit
            if params.dt_safety > 1.0:
                raise ValueError("dt_safety > 1 gives a time step above the critical one")
        rmean = np.add.reduceat(self.rx, self.poff[:-1]) / sizes
        self.skin = params.skin * rmean

    def __repr__(self) -> str:
        return (f"RVEBatch(n_rve={self.n_rve}, kind={self.kind_name!r}, "
                f"particles={self.n_particles}, memory={self.memory_bytes() / 1e6:.1f} MB)")

    @classmethod
    def from_packing(cls, packing: Packing, n_rve: int, params: DEMParams | None = None,
                     lock_rotation: bool = False, storage=None) -> "RVEBatch":
        """Batch of ``n_rve`` identical copies of ``packing``."""
        if int(n_rve) != n_rve or n_rve < 1:
            raise ValueError(f"n_rve must be a positive integer, got {n_rve!r}")
        return cls([packing] * int(n_rve), params, lock_rotation=lock_rotation,
                   storage=storage)

    # ----------------------------------------------------------------- set-up
    def _init_pairs(self, packings, per_particle):
        """Verlet lists of the committed state, with the packings' tangential history."""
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
                    head = np.zeros(_MAX_BINS_SIDE ** 2, np.int32)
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
        caps = np.array([max(c[3], int(1.5 * len(c[0])) + 16) for c in lists], dtype=np.int64)
        self.coff = np.zeros(n_rve + 1, dtype=np.int64)
        self.coff[1:] = np.cumsum(caps)
        C = int(self.coff[-1])
        for st in (self.committed, self.trial):
            st.pi = self._zeros(C, self.pair_dtype)
            st.pj = self._zeros(C, self.pair_dtype)
            st.ft = self._zeros(C, np.float64)
        for r, (oi, oj, ft, _) in enumerate(lists):
            c0 = self.coff[r]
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

    def _each_chunk(self, fn):
        """``fn(rves)`` over all RVEs: at once in memory, by chunks of ``_CHUNK`` RVEs
        (each paged out after) for a file-backed batch."""
        all_r = np.arange(self.n_rve, dtype=np.int64)
        if self.store is None:
            fn(all_r)
            return
        for a in range(0, self.n_rve, _CHUNK):
            fn(all_r[a:a + _CHUNK])
            self.page_out(all_r[a:a + _CHUNK])

    def _grow_pairs(self, factor=1.5):
        """Re-allocate pair slots with more capacity (after an overflow)."""
        caps = np.diff(self.coff)
        new_caps = (caps * factor).astype(np.int64) + 16
        new_off = np.zeros_like(self.coff)
        new_off[1:] = np.cumsum(new_caps)
        C = int(new_off[-1])
        for st in (self.committed, self.trial):
            pi = self._zeros(C, self.pair_dtype)
            pj = self._zeros(C, self.pair_dtype)
            ft = self._zeros(C, np.float64)
            move_pair_slots(self.coff, new_off, st.npair, st.pi, st.pj, st.ft, pi, pj, ft)
            st.pi, st.pj, st.ft = pi, pj, ft
        self.coff = new_off
        self._alloc_work()

    def _alloc_work(self, nworkers=None):
        nw = numba.get_num_threads() if nworkers is None else nworkers
        nmax = int(np.diff(self.poff).max())
        cmax = int(np.diff(self.coff).max())
        self._nw = nw
        self._w = dict(
            f=np.zeros((nw, nmax, 2)), tq=np.zeros((nw, nmax)), disp=np.zeros((nw, nmax)),
            reach=np.zeros((nw, nmax)), ti=np.zeros((nw, cmax), np.int32),
            tj=np.zeros((nw, cmax), np.int32), tft=np.zeros((nw, cmax)),
            head=np.zeros((nw, _MAX_BINS_SIDE ** 2), np.int32),
            nxt=np.zeros((nw, nmax), np.int32), mats=np.zeros((nw, 10, 2, 2)),
            psi=np.zeros((nw, cmax if self.kind != KIND_DISK else 1, 2)),
            v=np.zeros((nw, nmax, 2)), om=np.zeros((nw, nmax)))

    def _alloc_load(self):
        """Per-RVE load and result buffers of ``apply`` (allocated once)."""
        n = self.n_rve
        self._theta = np.zeros(n)
        self._U = np.zeros((n, 2, 2))
        self._a0 = np.ones(n)
        self._a1 = np.ones(n)
        self._nramp = np.ones(n, np.int64)
        self._status = np.zeros(n, np.int64)
        self._steps = np.zeros(n, np.int64)
        self._ratio = np.zeros(n)
        self._a_arr = np.ones(n)
        self._h_start = np.zeros((n, 2, 2))
        self._g_trial = np.zeros((n, 2, 2))     # grad_du of the current trial states

    def _empty_response(self):
        n = self.n_rve
        return dict(stress=np.zeros((n, 2, 2)), tangent=np.zeros((n, 2, 2, 2, 2)),
                    conductivity=np.zeros((n, 2, 2)), heat_capacity=np.zeros(n))

    def _empty_outputs(self):
        n = self.n_rve
        return dict(void_ratio=np.zeros(n), coordination=np.zeros(n),
                    fabric=np.zeros((n, 2, 2)), orientation_fabric=np.zeros((n, 2, 2)))

    def _a(self, T):
        """Grain length factor of Eq. 16: 1 + beta (T - T_ref)."""
        return 1.0 + self.params.beta * (np.asarray(T, dtype=float) - self.params.T_ref)

    def _copy(self, rves, src: MechState, dst: MechState):
        copy_rves(rves, self.poff, self.coff, src.arrays(), dst.arrays())

    def grain_table(self) -> GrainTable:
        """The grain table of the kernels (rebuilt per call: ``coff`` grows on overflow)."""
        return GrainTable(self.kind, self.poff, self.coff, self.rx, self.ry, self.ep,
                          self.reach_ref, self.invm, self.invI, self.z_p,
                          self.solid_area_ref, self.dt, self.skin)

    def _homogenise(self, rves, st: MechState, resp, out):
        with self.timers("homogenisation"):
            self._homogenise_now(rves, st, resp, out)

    def _homogenise_now(self, rves, st: MechState, resp, out):
        p = self.params
        self._a_arr[:] = self._a(st.T)
        law = ContactLaw(float(p.kn), float(p.kt), float(p.mu), float(p.eta),
                         float(p.rho_s * p.c_s))
        homogenise_batch(rves, self.grain_table(), st.arrays(), self._a_arr, law,
                         Outputs(resp["stress"], resp["tangent"], resp["conductivity"],
                                 resp["heat_capacity"], out["fabric"],
                                 out["orientation_fabric"], out["void_ratio"],
                                 out["coordination"]))

    # -------------------------------------------------------------------- API
    def _check_inputs(self, grad_du, temperature, active):
        n = self.n_rve
        g = np.asarray(grad_du, dtype=float)
        if g.shape != (n, 2, 2):
            raise ValueError(f"grad_du must have shape ({n}, 2, 2), got {g.shape}")
        T = np.asarray(temperature, dtype=float)
        if T.shape == () and n == 1:
            T = T.reshape(1)
        if T.shape != (n,):
            raise ValueError(f"temperature must have shape ({n},), got {T.shape}")
        if not np.all(np.isfinite(g)):
            raise ValueError("grad_du contains NaN or inf")
        if not np.all(np.isfinite(T)):
            raise ValueError("temperature contains NaN or inf")
        F = np.eye(2) + g
        det = F[:, 0, 0] * F[:, 1, 1] - F[:, 0, 1] * F[:, 1, 0]
        if np.any(det <= 0):
            raise ValueError("I + grad_du must have a positive determinant")
        if np.any(self._a(T) <= 0):
            raise ValueError("temperature gives non-positive grain sizes (1 + beta (T - T_ref) <= 0)")
        if active is None:
            act = np.ones(n, dtype=bool)
        else:
            act = np.asarray(active)
            if act.shape != (n,):
                raise ValueError(f"active must have shape ({n},), got {act.shape}")
            act = act.astype(bool)
        return g, T, act

    def _set_load(self, rves, g, T, cont):
        """Ramp data of ``apply`` for RVEs ``rves``: polar decomposition of the cell
        increment, grain length factors, ramp lengths and start cells. RVEs flagged in
        ``cont`` start from their trial state (``apply(start="trial")``)."""
        p = self.params
        c_r = cont[rves]
        F = np.eye(2) + g[rves]
        # continued RVEs: the increment from their trial cell, F_new F_last^-1
        Fl = np.eye(2) + self._g_trial[rves]
        F = np.where(c_r[:, None, None], F @ np.linalg.inv(Fl), F)
        theta = np.arctan2(F[:, 1, 0] - F[:, 0, 1], F[:, 0, 0] + F[:, 1, 1])
        c, s = np.cos(theta), np.sin(theta)
        RT = np.stack([np.stack([c, s], -1), np.stack([-s, c], -1)], -2)
        U = RT @ F
        U = 0.5 * (U + U.swapaxes(-1, -2))
        a0 = self._a(np.where(c_r, self.trial.T[rves], self.committed.T[rves]))
        a1 = self._a(T[rves])
        strain = np.abs(U - np.eye(2)).max(axis=(1, 2))
        thermal = np.abs(a1 / a0 - 1.0)
        nramp = np.maximum(1, np.ceil(np.maximum(strain, thermal) / p.strain_per_step))
        self._theta[rves] = theta
        self._U[rves] = U
        self._a0[rves] = a0
        self._a1[rves] = a1
        self._nramp[rves] = np.minimum(nramp, p.max_steps).astype(np.int64)
        self._h_start[rves] = np.where(c_r[:, None, None], self.trial.h[rves],
                                       self.committed.h[rves])

    def _relax(self, rves, g, T, act, cont):
        """Relax RVEs ``rves`` under the load set by ``_set_load`` (trial states from the
        committed ones, or continued where ``cont``), growing the pair lists and
        restarting on an overflow."""
        p = self.params
        for attempt in range(8):
            self._copy(np.flatnonzero(act & ~cont).astype(np.int64), self.committed,
                       self.trial)
            if numba.get_num_threads() != self._nw:
                self._alloc_work()
            tr = self.trial
            self._status[rves] = 0
            relax_batch(rves, self._nw, self.grain_table(), tr.arrays(),
                        LoadTable(self._h_start, self._theta, self._U, self._a0, self._a1,
                                  self._nramp),
                        RelaxParams(float(p.kn), float(p.kt), float(p.mu), float(p.damping),
                                    float(p.ftol), int(p.min_steps), int(p.max_steps),
                                    _SCHEMES[p.relaxation], float(p.fire_dt_max)),
                        Workspace(**self._w),
                        RelaxOut(self._status, self._steps, self._ratio))
            if np.any(self._status[rves] == STATUS_PAIR_OVERFLOW):
                self._grow_pairs()
                if np.any(cont):     # the continued trial states are spoilt: restart
                    cont[:] = False
                    self._set_load(rves, g, T, cont)
                continue
            break
        else:
            raise RuntimeError("pair list keeps overflowing")

    def apply(self, grad_du, temperature, active=None, start: str = "committed") -> Response:
        """Trial response to a displacement-gradient increment and a temperature.

        Parameters
        ----------
        grad_du : (n, 2, 2)
            Displacement-gradient increment since the last commit (strain + rigid spin);
            the cell goes from ``h_c`` to ``(I + grad_du) h_c``.
        temperature : (n,)
            Absolute temperature of each RVE (grain sizes follow Eq. 16).
        active : (n,) bool, optional
            RVEs to recompute; the others keep (and return) their committed response.
        start : {"committed", "trial"}
            "committed" (default): every RVE starts again from its committed state, so
            the trial depends on ``grad_du`` alone. "trial": an RVE computed by the last
            ``apply`` continues from that trial state and is loaded only by the
            difference ``(I + grad_du)(I + grad_du_last)^-1`` (and the temperature
            change); the others start from their committed state. Newton iterations
            then cost a short relaxation of a small perturbation instead of a whole
            ramp, at the price of a trial that depends (through friction) on the path
            of the iterates. See ``docs/performance.md``.

        Returns
        -------
        Response
        """
        if start not in ("committed", "trial"):
            raise ValueError(f"start must be 'committed' or 'trial', got {start!r}")
        cont = self._dirty.copy() if start == "trial" else np.zeros(self.n_rve, bool)
        self._dirty[:] = False          # a failed call leaves nothing to commit
        g, T, act = self._check_inputs(grad_du, temperature, active)
        p = self.params
        rves = np.flatnonzero(act).astype(np.int64)
        n = self.n_rve
        steps = np.zeros(n, np.int64)
        conv = np.ones(n, dtype=bool)
        unb = np.zeros(n)
        status = np.zeros(n, np.int64)
        if rves.size:
            cont &= act
            self._set_load(rves, g, T, cont)
            with self.timers("dem"):
                self._relax(rves, g, T, act, cont)
            self._count_steps(rves)
            st = self._status[rves]
            if np.any(st == STATUS_CELL_TOO_SMALL):
                raise ValueError("deformed RVE cell became too small or too sheared for its "
                                 "grains (cell width < 2 x cut-off)")
            n_bad = int(np.sum(st == STATUS_UNSTABLE))
            n_cap = int(np.sum(st == STATUS_NOT_CONVERGED))
            if n_bad or n_cap:
                warnings.warn(f"dem_kernel: {n_cap} RVE(s) hit max_steps={p.max_steps} "
                              f"before ftol={p.ftol:g}, {n_bad} unstable (see "
                              "Response.status)", RuntimeWarning, stacklevel=2)
            self.trial.T[rves] = T[rves]
            self._homogenise(rves, self.trial, self._resp_t, self._out_t)
            steps[rves] = self._steps[rves]
            conv[rves] = st == STATUS_OK
            unb[rves] = self._ratio[rves]
            status[rves] = st
        idle = ~act
        for k in self._resp_t:
            self._resp_t[k][idle] = self._resp_c[k][idle]
        for k in self._out_t:
            self._out_t[k][idle] = self._out_c[k][idle]
        self._g_trial[act] = g[act]
        self._dirty[:] = act
        return Response(stress=self._resp_t["stress"].copy(),
                        tangent=self._resp_t["tangent"].copy(),
                        conductivity=self._resp_t["conductivity"].copy(),
                        heat_capacity=self._resp_t["heat_capacity"].copy(),
                        steps=steps, converged=conv, unbalanced=unb, status=status)

    def _count_steps(self, rves) -> None:
        """Ramp (the first ``n_ramp`` of each RVE) and relaxation steps of the last
        ``relax_batch`` to the timers: the one Numba call is timed whole."""
        steps = int(self._steps[rves].sum())
        ramp = int(np.minimum(self._steps[rves], self._nramp[rves]).sum())
        self.timers.count("dem_ramp_steps", ramp)
        self.timers.count("dem_relaxation_steps", steps - ramp)

    def update(self, grad_du, temperature, active=None) -> Response:
        """Alias of ``apply`` (the Gauss-point material interface of DESIGN.md)."""
        return self.apply(grad_du, temperature, active)

    def discard(self) -> None:
        """Forget the trial states: nothing to commit, the next ``apply`` starts from the
        committed states whatever its ``start``."""
        self._dirty[:] = False

    def commit(self) -> None:
        """Accept the trial state of the RVEs computed by the last ``apply``."""
        rves = np.flatnonzero(self._dirty).astype(np.int64)
        if rves.size:
            self._copy(rves, self.trial, self.committed)
            self.history_label[rves] = self._next_label + np.arange(rves.size)
            self._next_label += rves.size
            for k in self._resp_c:
                self._resp_c[k][rves] = self._resp_t[k][rves]
            for k in self._out_c:
                self._out_c[k][rves] = self._out_t[k][rves]
        self._dirty[:] = False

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
        snap["coff"] = self.coff.copy()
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
        if np.array_equal(snap["coff"], self.coff):
            for name in ("pi", "pj", "ft"):
                getattr(st, name)[...] = snap[name]
        else:                      # pair lists grew since: move the saved ones over
            for name in ("pi", "pj", "ft"):
                getattr(st, name)[...] = 0
            move_pair_slots(snap["coff"], self.coff, snap["npair"], snap["pi"],
                            snap["pj"], snap["ft"], st.pi, st.pj, st.ft)
        self.history_label[...] = snap["history_label"]
        self._next_label = snap["_next_label"]
        for k in self._resp_c:
            self._resp_c[k][...] = snap["_resp_c"][k]
        for k in self._out_c:
            self._out_c[k][...] = snap["_out_c"][k]
        self._dirty[:] = False

    def page_out(self, rves=None) -> int:
        """Release the memory of the states of RVEs ``rves`` (default: all) of a batch
        with ``storage``: their pages go to the backing files and are read back on the
        next access (a no-op without storage). Returns the bytes released."""
        if self.store is None:
            return 0
        rves = np.arange(self.n_rve) if rves is None else np.asarray(rves, np.int64)
        p_runs = runs(rves, self.poff)
        c_runs = runs(rves, self.coff) if hasattr(self, "coff") else None   # set-up
        done = 0
        for st in (self.committed, self.trial):
            for arr, per_particle in st.large_arrays():
                if arr.size:
                    done += self.store.page_out(arr, *(p_runs if per_particle else c_runs))
        return done

    def committed_response(self) -> Response:
        """Response of the committed state (no DEM steps are run)."""
        n = self.n_rve
        return Response(stress=self._resp_c["stress"].copy(),
                        tangent=self._resp_c["tangent"].copy(),
                        conductivity=self._resp_c["conductivity"].copy(),
                        heat_capacity=self._resp_c["heat_capacity"].copy(),
                        steps=np.zeros(n, np.int64), converged=np.ones(n, bool),
                        unbalanced=np.zeros(n), status=np.zeros(n, np.int64))

    def outputs(self, trial: bool = False) -> dict:
        """Micro-structure descriptors of the committed (default) or the trial state:
        'void_ratio' (n,), 'coordination' (n,) (2 N_c / N_p), 'fabric' (n, 2, 2)
        (contact normals, trace 1), 'orientation_fabric' (n, 2, 2) (particle major axes).
        """
        src = self._out_t if trial else self._out_c
        return {k: v.copy() for k, v in src.items()}

    def memory_bytes(self) -> int:
        """Bytes held by the batch's arrays, each counted once: both states, shapes,
        per-RVE data, load buffers, scratch, responses and outputs."""
        arrays: dict[int, int] = {}

        def add(obj):
            if isinstance(obj, np.ndarray):
                arrays[id(obj)] = obj.nbytes
            elif isinstance(obj, dict):
                for v in obj.values():
                    add(v)
            elif isinstance(obj, MechState):
                add(vars(obj))
        add(vars(self))
        return int(sum(arrays.values()))

    def copy_trial(self, src, dst) -> None:
        """Give RVEs ``dst`` the trial of RVEs ``src``, as if they had computed it.

        Copies the trial state (positions, orientations, velocities, pair lists and
        tangential histories, cell, temperature), the trial response and outputs, the
        load of the last ``apply`` and whether there is something to commit: a later
        ``commit`` accepts the copies, ``apply(start="trial")`` continues from them. This
        shares one computation between RVEs known to be identical (same grains, same
        committed state, same load); the copies report 0 DEM steps.

        Parameters
        ----------
        src, dst : (m,) int
            RVE indices, pairwise. ``src`` may repeat, ``dst`` may not.

        Raises
        ------
        ValueError
            If a pair differs in particle count, pair capacity (``np.diff(poff)``,
            ``np.diff(coff)``) or grains (sizes, masses, time step, skin).
        """
        src = np.asarray(src, dtype=np.int64).reshape(-1)
        dst = np.asarray(dst, dtype=np.int64).reshape(-1)
        if src.shape != dst.shape:
            raise ValueError(f"src and dst must have the same length, got {src.size} "
                             f"and {dst.size}")
        if src.size == 0:
            return
        n = self.n_rve
        if np.any((src < 0) | (src >= n) | (dst < 0) | (dst >= n)):
            raise ValueError(f"RVE indices must lie in [0, {n})")
        if np.unique(dst).size != dst.size:
            raise ValueError("dst lists an RVE more than once")
        npart = np.diff(self.poff)
        bad = (npart[src] != npart[dst]) | (np.diff(self.coff)[src] != np.diff(self.coff)[dst])
        if np.any(bad):
            k = int(np.flatnonzero(bad)[0])
            raise ValueError(f"cannot copy RVE {src[k]} to RVE {dst[k]}: different particle "
                             "count or pair capacity")

        def span(off, rves, length):
            """Flat indices off[r] + 0..length-1 of every listed RVE, concatenated."""
            end = np.cumsum(length)
            return np.repeat(off[rves] - end + length, length) + np.arange(int(end[-1]))

        ps = span(self.poff, src, npart[src])
        pd = span(self.poff, dst, npart[src])
        grains = [self.rx, self.invm, self.invI]
        if self.kind != KIND_DISK:
            grains += [self.ry, self.ep]
        if (any(np.any(a[ps] != a[pd]) for a in grains)
                or any(np.any(a[src] != a[dst]) for a in (self.dt, self.z_p, self.skin))):
            raise ValueError("cannot copy the trial between RVEs of different grains")
        tr = self.trial
        for a in (tr.s, tr.th):
            a[pd] = a[ps]
        m = tr.npair[src]
        cs = span(self.coff, src, m)
        cd = span(self.coff, dst, m)
        for a in (tr.pi, tr.pj, tr.ft):
            a[cd] = a[cs]
        for a in (tr.npair, tr.h, tr.T, self._g_trial, self._dirty, self._status, self._ratio):
            a[dst] = a[src]
        for d in (self._resp_t, self._out_t):
            for a in d.values():
                a[dst] = a[src]
        self._steps[dst] = 0
