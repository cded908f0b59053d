"""``BatchCore``: what a 2D and a 3D batch of RVEs share, once.

The door of DESIGN.md — ``apply`` (trial from the committed state, or continued),
``commit``, ``discard``, ``committed_response``, ``outputs`` — with its input checks, the
ramp set-up (polar decomposition of the cell increment, Eq. 16 grain factors), the
relaxation loop that grows the pair lists on an overflow, homogenisation, paging of
file-backed states and the sharing of one trial between identical RVEs (``copy_trial``).

A dimension supplies, as :class:`dem_kernel.batch.RVEBatch` (2D) and
:class:`dem_kernel.batch3d.RVEBatch3D` (3D) do:

``dim``, ``_LoadTable``, ``_Workspace``
    the dimension and the kernels' tuple types;
``_polar(F)``
    the rotation (angle or rotation vector) and the right stretch of ``F``;
``_copy(rves, src, dst)``
    state copies between the two pair-slot layouts (``_fit`` grows them);
``grain_table(st)``, ``_Outputs``, ``_empty_outputs()``
    the kernels' grain table (with the pair-slot layout of state ``st``) and outputs;
``_grain_fields()``, ``_rve_fields()``
    per-particle and per-RVE constants two RVEs must share for ``copy_trial``;
``_record_grains()``, ``_record_rves()``, ``_guest_fields()``
    the grain and per-RVE constants a work record carries, and their inverse
    (:mod:`dem_kernel.records`, :meth:`BatchCore._guest`).

The states (``committed``, ``trial``) give ``arrays()``, ``particle_arrays()`` and
``large_arrays()``; ``_layouts()`` pairs each with its pair-slot offsets.
"""
from __future__ import annotations

import contextlib
import os
import sys
import warnings
from dataclasses import dataclass

import numba
import numpy as np

from .batch_kernels import homogenise_batch, relax_batch
from .integrate import row_length
from .contacts import (STATUS_CELL_TOO_SMALL, STATUS_NOT_CONVERGED, STATUS_OK,
                       STATUS_PAIR_OVERFLOW, STATUS_UNSTABLE)
from .mandel import stress_to_mandel, tangent_to_mandel
from .packing import Packing
from .params import DEMParams
from .state import move_pair_slots
from .store import DiskStore, runs
from .tables import ContactLaw, RelaxOut, RelaxParams

_SCHEMES = {"damped": 0, "fire": 1}       # DEMParams.relaxation -> the kernels' scheme
_OVERFLOW_RESTARTS = 12                   # pair-list growths an apply may need
_CELL_BINS = 64 ** 2                      # cell-list bins of a worker (2D 64^2, 3D 16^3)
_CHUNK = 256                              # RVEs per set-up chunk of a file-backed batch
_PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__))   # warnings point past it
_NO_SEEDS = np.zeros((0, 2))              # homogenise_batch: the full common-normal search
#: the kernels' output-table fields -> the batch's response / output names
_OUTPUT_NAMES = dict(stress="stress", tangent="tangent", cond="conductivity",
                     heatcap="heat_capacity", fabric="fabric", ofabric="orientation_fabric",
                     porosity="porosity", void="void_ratio", coord="coordination")


@dataclass
class Response:
    """Homogenised response of a batch (arrays are copies, shape leading dim n_rve;
    d = 2 or 3).

    Attributes
    ----------
    stress : (n, d, d)          Love stress (Eq. 17), Pa, tension positive, not symmetrised
    tangent : (n, d, d, d, d)   D_ijkl (Eq. 18), Pa: d sigma_ij = D_ijkl d u_k,l
    conductivity : (n, d, d)    k_ij (Eq. 13 rebuilt), W/(m K)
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
        """(n, 3) or (n, 6) symmetrised stress in Mandel form."""
        return stress_to_mandel(self.stress)

    @property
    def tangent_mandel(self) -> np.ndarray:
        """(n, 3, 3) or (n, 6, 6) minor- and major-symmetrised tangent in Mandel form."""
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


def _span(off, rves, length):
    """Flat indices off[r] + 0 .. length[r] - 1 of the listed RVEs, concatenated."""
    end = np.cumsum(length)
    return np.repeat(off[rves] - end + length, length) + np.arange(int(end[-1]))


class BatchCore:
    """The dimension-generic part of a batch of periodic RVEs (module docstring)."""

    #: where the batch's work is timed (fe2dem.timing.Timers or :class:`RunTimers`)
    timers = RunTimers()

    @classmethod
    def from_packing(cls, packing: Packing, n_rve: int, params: DEMParams | None = None,
                     lock_rotation: bool = False, storage=None):
        """Batch of ``n_rve`` identical copies of ``packing``."""
        if int(n_rve) != n_rve or n_rve < 1:
            raise ValueError(f"n_rve must be a positive integer, got {n_rve!r}")
        return cls([packing] * int(n_rve), params, lock_rotation=lock_rotation,
                   storage=storage)

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(n_rve={self.n_rve}, kind={self.kind_name!r}, "
                f"particles={self.n_particles}, memory={self.memory_bytes() / 1e6:.1f} MB)")

    # ----------------------------------------------------------------- set-up
    def _start(self, packings, params, storage) -> np.ndarray:
        """Validated parameters, RVE count, particle offsets and storage of a new batch
        (of at least one packing: the subclass checks); returns the grain count of each
        RVE. The subclass calls :meth:`_warn_friction` once its own checks passed (a
        batch refused for another reason says only why)."""
        params = DEMParams() if params is None else params
        params.validate()
        self.params = params
        self.n_rve = len(packings)
        sizes = np.array([p.n for p in packings], dtype=np.int64)
        self.poff = np.zeros(self.n_rve + 1, dtype=np.int64)
        self.poff[1:] = np.cumsum(sizes)
        self.n_particles = int(self.poff[-1])
        self.store = DiskStore(storage) if storage is not None else None
        return sizes

    def _warn_friction(self, packings) -> None:
        """Warn when a packing was prepared with more friction than ``params.mu``: the
        tangential forces it carries above the new Coulomb limit slide, and a packing
        jammed with friction (the shipped ellipse packings, ``mu_prep`` 0.5) can unjam,
        its stress falling towards zero in the first relaxation."""
        mu = self.params.mu
        worst = max((p.meta["mu_prep"] for p in packings if p.meta.get("mu_prep") is not None),
                    default=None)
        if worst is not None and mu < worst:
            warnings.warn(f"dem_kernel: packing prepared with friction mu_prep={worst:g} is "
                          f"relaxed with mu={mu:g}: contacts beyond the new Coulomb limit "
                          "slide and the RVE may unjam (its stress falling towards zero); "
                          f"use DEMParams(mu >= {worst:g}) or a packing prepared with less "
                          "friction", RuntimeWarning, skip_file_prefixes=(_PACKAGE_DIR,))

    def _set_time_steps(self, mmin) -> None:
        """Critical step sqrt(m_min / k_max) per RVE (``mmin`` its lightest grain) and
        the time step: ``DEMParams.dt`` where given, else ``dt_safety`` x critical."""
        p = self.params
        self.dt_crit = np.sqrt(mmin / max(p.kn, p.kt))
        if p.dt is not None:
            if np.any(p.dt > self.dt_crit):
                raise ValueError(f"DEM time step dt={p.dt:.3e} s exceeds the critical step "
                                 f"sqrt(m_min/k_max)={self.dt_crit.min():.3e} s")
            self.dt = np.full(self.n_rve, float(p.dt))
        else:
            if p.dt_safety > 1.0:
                raise ValueError("dt_safety > 1 gives a time step above the critical one")
            self.dt = p.dt_safety * self.dt_crit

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

    def _start_responses(self, state) -> None:
        """Committed and trial responses and outputs (homogenised from ``state``) and
        the trial flags of a new batch."""
        self._resp_c, self._out_c = self._empty_response(), self._empty_outputs()
        self._dirty = np.zeros(self.n_rve, dtype=bool)
        self._each_chunk(lambda rv: self._homogenise(rv, state, self._resp_c, self._out_c))
        self._resp_t = {k: v.copy() for k, v in self._resp_c.items()}
        self._out_t = {k: v.copy() for k, v in self._out_c.items()}

    def _label_histories(self, packings) -> None:
        """History labels: RVEs built from the same Packing object start in identical
        states (same grains, pair lists, cell, time step); a commit gives each RVE it
        touches a label of its own (see ``history_label``)."""
        first: dict = {}
        self.history_label = np.array([first.setdefault(id(p), r)
                                       for r, p in enumerate(packings)], dtype=np.int64)
        self._next_label = self.n_rve

    @classmethod
    def _guest(cls, template, n, caps, caps_c, grains, rve_constants):
        """An RVE batch built from work records rather than packings (the alternate
        constructor of :func:`dem_kernel.records.guest_batch`): ``len(n)`` RVEs of
        ``n`` grains, trial and committed pair slots ``caps`` and ``caps_c``, the
        parameters and timers of ``template`` (a batch of the same class), grains and
        per-RVE constants from the records' columns (``_guest_fields``, the inverse of
        ``_record_grains`` / ``_record_rves``), empty states and responses."""
        b = cls.__new__(cls)
        b.params, b.timers, b.store = template.params, template.timers, None
        b.n_rve = len(n)
        b.poff, b.coff, b.coff_c = (np.concatenate([[0], np.cumsum(c)]).astype(np.int64)
                                    for c in (n, caps, caps_c))
        b.n_particles = int(b.poff[-1])
        b._guest_fields(template, grains, rve_constants)
        b._alloc_load()
        b._alloc_work()
        b._resp_c, b._resp_t = b._empty_response(), b._empty_response()
        b._out_c, b._out_t = b._empty_outputs(), b._empty_outputs()
        b._dirty = np.zeros(b.n_rve, bool)
        b.history_label = np.arange(b.n_rve, dtype=np.int64)
        b._next_label = b.n_rve
        return b

    def _alloc_work(self, nworkers=None):
        """Per-worker scratch of the relaxation (``_Workspace`` fields; first axis =
        worker): forces, torques, displacements, reaches, pair-list scratch, cell-list
        bins, the kernel's small matrices (``_N_MATS`` of them), the velocities of
        the RVE a worker relaxes, the per-pair rows of its force loop
        (``_PAIR_ROWS`` of them) and the per-grain rows of its grain sums."""
        nw = numba.get_num_threads() if nworkers is None else nworkers
        nmax = int(np.diff(self.poff).max())
        cmax = int(np.diff(self.coff).max())
        d = self.dim
        spin = () if d == 2 else (3,)          # 2D: rotations and histories are scalars
        self._nw = nw
        self._w = dict(
            f=np.zeros((nw, nmax, d)), tq=np.zeros((nw, nmax) + spin),
            disp=np.zeros((nw, nmax)), reach=np.zeros((nw, nmax)),
            ti=np.zeros((nw, cmax), self._WORK_INDEX), tj=np.zeros((nw, cmax), self._WORK_INDEX),
            head=np.zeros((nw, _CELL_BINS), np.int32),
            nxt=np.zeros((nw, nmax), np.int32), mats=np.zeros((nw, self._N_MATS, d, d)),
            v=np.zeros((nw, nmax, d)), om=np.zeros((nw, nmax) + spin))
        self._w.update(self._row_work(nw, nmax, cmax))
        self._w.update(self._more_work(nw, cmax))

    def _row_work(self, nw, nmax, cmax) -> dict:
        """The rows a worker uses one after the other in a step: the rebuild's springs
        ``tft``, the force loop's per-pair rows ``pw`` and the grain sums' rows ``gs``
        (2D: apart; 3D folds them into one array)."""
        spin = () if self.dim == 2 else (3,)
        return dict(tft=np.zeros((nw, cmax) + spin),
                    pw=np.zeros((nw, self._PAIR_ROWS, self._pair_row_length(cmax))),
                    gs=np.zeros((nw, 4, nmax)))

    def _pair_row_length(self, cmax) -> int:
        """Length of the per-pair rows of the force loop (``pw``)."""
        return row_length(cmax)

    #: names of ``_more_work`` arrays kept per trial pair slot (paged out with the trial)
    _SLOT_WORK: tuple = ()

    def _more_work(self, nw, cmax) -> dict:
        """Scratch of a dimension's own (2D superellipses: the warm-start cache)."""
        return {}

    def _alloc_load(self):
        """Per-RVE load and result buffers of ``apply`` (allocated once)."""
        n, d = self.n_rve, self.dim
        self._rot = np.zeros(n) if d == 2 else np.zeros((n, 3))  # rotation of the increment
        self._U = np.zeros((n, d, d))
        self._a0 = np.ones(n)
        self._a1 = np.ones(n)
        self._nramp = np.ones(n, np.int64)
        self._status = np.zeros(n, np.int64)
        self._steps = np.zeros(n, np.int64)
        self._ratio = np.zeros(n)
        self._a_arr = np.ones(n)
        self._h_start = np.zeros((n, d, d))
        self._g_trial = np.zeros((n, d, d))     # grad_du of the current trial states

    def _empty_response(self):
        n, d = self.n_rve, self.dim
        return dict(stress=np.zeros((n, d, d)), tangent=np.zeros((n, d, d, d, d)),
                    conductivity=np.zeros((n, d, d)), heat_capacity=np.zeros(n))

    def _a(self, T):
        """Grain length factor of Eq. 16: 1 + beta (T - T_ref)."""
        return 1.0 + self.params.beta * (np.asarray(T, dtype=float) - self.params.T_ref)

    def _law(self) -> ContactLaw:
        p = self.params
        return ContactLaw(float(p.kn), float(p.kt), float(p.mu), float(p.eta),
                          float(p.rho_s * p.c_s))

    def _relax_params(self) -> RelaxParams:
        p = self.params
        return RelaxParams(float(p.kn), float(p.kt), float(p.mu), float(p.damping),
                           float(p.ftol), int(p.min_steps), int(p.max_steps),
                           _SCHEMES[p.relaxation], float(p.fire_dt_max), float(p.gas_tol))

    def _layouts(self):
        """((state, its pair-slot offsets), ...) of the committed and the trial state
        (offsets None during the set-up, before the pair lists exist)."""
        return ((self.committed, getattr(self, "coff_c", None)),
                (self.trial, getattr(self, "coff", None)))

    def _offsets(self, st=None):
        """Pair-slot offsets of state ``st`` (committed: ``coff_c``; trial, the default:
        ``coff``)."""
        return self.coff_c if st is self.committed else self.coff

    @staticmethod
    def _regrow(st, off, new_caps):
        """Move the pair slots of state ``st`` (layout ``off``) into a layout of
        capacities ``new_caps``; returns the new offsets."""
        new_off = np.zeros_like(off)
        new_off[1:] = np.cumsum(new_caps)
        old = (st.pi, st.pj, st.ft)
        st.alloc_pairs(int(new_off[-1]))
        move_pair_slots(off, new_off, st.npair, old, (st.pi, st.pj, st.ft))
        return new_off

    def _fit(self, st, off, rves, need):
        """Offsets of state ``st`` (layout ``off``) with room for ``need`` (n_rve,) pairs
        in RVEs ``rves``: grown (1.1 x + 16) where they would not fit."""
        caps = np.diff(off)
        short = np.zeros(self.n_rve, bool)
        short[rves] = need[rves] > caps[rves]
        if not short.any():
            return off
        caps[short] = (1.1 * need[short]).astype(np.int64) + 16
        new_off = self._regrow(st, off, caps)
        if st is self.trial:
            self._alloc_work()
        return new_off

    def _grow_pairs(self, factor=1.5):
        """More trial pair slots (after an overflow)."""
        caps = (np.diff(self.coff) * factor).astype(np.int64) + 16
        self.coff = self._regrow(self.trial, self.coff, caps)
        self._alloc_work()

    def _outputs_table(self, resp, out):
        """The response and output arrays as the kernels' ``_Outputs`` table."""
        both = {**resp, **out}
        return self._Outputs(*(both[_OUTPUT_NAMES[f]] for f in self._Outputs._fields))

    def _homogenise(self, rves, st, resp, out, seeded=False):
        """Eqs. 13, 17, 18 and the micro-structure outputs of RVEs ``rves`` of state
        ``st`` into the response and output dictionaries. ``seeded``: ``st`` is the trial
        the relaxation of this ``apply`` has just left, and its contact normals are
        searched from where the relaxation left them (``_relax_seeds``)."""
        with self.timers("homogenisation"):
            self._a_arr[:] = self._a(st.T)
            seeds = self._relax_seeds() if seeded else _NO_SEEDS
            homogenise_batch(rves, self.grain_table(st), st.arrays(), self._a_arr,
                             self._law(), seeds, self._outputs_table(resp, out))

    def _relax_seeds(self):
        """The warm-start normals the last relaxation left per trial pair slot, (0, 2)
        where the grains need none (disks, spheres)."""
        return _NO_SEEDS

    # -------------------------------------------------------------------- API
    def _check_inputs(self, grad_du, temperature, active):
        n, d = self.n_rve, self.dim
        g = np.asarray(grad_du, dtype=float)
        if g.shape != (n, d, d):
            raise ValueError(f"grad_du must have shape ({n}, {d}, {d}), got {g.shape}")
        T = np.asarray(temperature, dtype=float)
        if T.shape == () and n == 1:
            T = T.reshape(1)
        if T.shape != (n,):
            raise ValueError(f"temperature must have shape ({n},), got {T.shape}")
        if not np.all(np.isfinite(g)):
            raise ValueError("grad_du contains NaN or inf")
        if not np.all(np.isfinite(T)):
            raise ValueError("temperature contains NaN or inf")
        if np.any(np.linalg.det(np.eye(d) + g) <= 0):
            raise ValueError("I + grad_du must have a positive determinant")
        if np.any(self._a(T) <= 0):
            raise ValueError("temperature gives non-positive grain sizes (1 + beta (T - T_ref) <= 0)")
        act = np.ones(n, dtype=bool) if active is None else np.asarray(active)
        if act.shape != (n,):
            raise ValueError(f"active must have shape ({n},), got {act.shape}")
        return g, T, act.astype(bool)

    def _set_load(self, rves, g, T, cont):
        """Ramp data of ``apply`` for RVEs ``rves``: polar decomposition of the cell
        increment, grain length factors, ramp lengths and start cells. RVEs flagged in
        ``cont`` start from their trial state (``apply(start="trial")``)."""
        p = self.params
        eye = np.eye(self.dim)
        c_r = cont[rves]
        F = eye + g[rves]
        # continued RVEs: the increment from their trial cell, F_new F_last^-1
        Fl = eye + self._g_trial[rves]
        F = np.where(c_r[:, None, None], F @ np.linalg.inv(Fl), F)
        rot, U = self._polar(F)
        a0 = self._a(np.where(c_r, self.trial.T[rves], self.committed.T[rves]))
        a1 = self._a(T[rves])
        strain = np.abs(U - eye).max(axis=(1, 2))
        thermal = np.abs(a1 / a0 - 1.0)
        nramp = np.maximum(1, np.ceil(np.maximum(strain, thermal) / p.strain_per_step
                                      * self._ramp_round))
        self._rot[rves] = rot
        self._U[rves] = U
        self._a0[rves] = a0
        self._a1[rves] = a1
        self._nramp[rves] = np.minimum(nramp, p.max_steps).astype(np.int64)
        self._h_start[rves] = np.where(c_r[:, None, None], self.trial.h[rves],
                                       self.committed.h[rves])

    #: factor on the ramp length before rounding up (3D: 1 - 1e-9, so that a load whose
    #: rotated copy differs by round-off gets the same ramp)
    _ramp_round = 1.0

    def _relax(self, rves, g, T, act, cont):
        """Relax RVEs ``rves`` under the load set by ``_set_load`` (trial states from the
        committed ones, or continued where ``cont``), growing the pair lists and
        restarting on an overflow."""
        ctl = self._relax_params()
        for _ in range(_OVERFLOW_RESTARTS):
            self._copy(np.flatnonzero(act & ~cont).astype(np.int64), self.committed,
                       self.trial)
            if numba.get_num_threads() != self._nw:
                self._alloc_work()
            self._status[rves] = 0
            relax_batch(rves, self._nw, self.grain_table(), self.trial.arrays(),
                        self._LoadTable(self._h_start, self._rot, self._U, self._a0,
                                        self._a1, self._nramp),
                        ctl, self._Workspace(**self._w),
                        RelaxOut(self._status, self._steps, self._ratio))
            if not np.any(self._status[rves] == STATUS_PAIR_OVERFLOW):
                return
            self._grow_pairs()
            if np.any(cont):     # the continued trial states are spoilt: restart
                cont[:] = False
                self._set_load(rves, g, T, cont)
        raise RuntimeError("pair list keeps overflowing")

    def apply(self, grad_du, temperature, active=None, start="committed") -> Response:
        """Trial response to a displacement-gradient increment and a temperature.

        Parameters
        ----------
        grad_du : (n, d, d)
            Displacement-gradient increment since the last commit (strain + rigid spin);
            the cell goes from ``h_c`` to ``(I + grad_du) h_c``.
        temperature : (n,)
            Absolute temperature of each RVE (grain sizes follow Eq. 16).
        active : (n,) bool, optional
            RVEs to recompute; the others keep (and return) their committed response.
        start : {"committed", "trial"} or (n,) bool
            "committed" (default): every RVE starts again from its committed state, so
            the trial depends on ``grad_du`` alone. "trial": an RVE computed by the last
            ``apply`` continues from that trial state and is loaded only by the
            difference ``(I + grad_du)(I + grad_du_last)^-1`` (and the temperature
            change); the others start from their committed state. Newton iterations
            then cost a short relaxation of a small perturbation instead of a whole
            ramp, at the price of a trial that depends (through friction) on the path
            of the iterates. See ``docs/performance.md``. A boolean array: "trial" for the
            RVEs it flags, "committed" for the others.

        Returns
        -------
        Response
        """
        cont = self.continued(start)
        self._dirty[:] = False          # a failed call leaves nothing to commit
        g, T, act = self._check_inputs(grad_du, temperature, active)
        rves = np.flatnonzero(act).astype(np.int64)
        info = self._idle_info()
        if rves.size:
            cont &= act
            self._set_load(rves, g, T, cont)
            with self.timers("dem"):
                self._relax(rves, g, T, act, cont)
            self._count_steps(rves)
            st = self._status[rves]
            self._check_status(st)
            self.trial.T[rves] = T[rves]
            self._homogenise(rves, self.trial, self._resp_t, self._out_t, seeded=True)
            info["steps"][rves] = self._steps[rves]
            info["converged"][rves] = st == STATUS_OK
            info["unbalanced"][rves] = self._ratio[rves]
            info["status"][rves] = st
        for src, dst in ((self._resp_c, self._resp_t), (self._out_c, self._out_t)):
            for k in dst:
                dst[k][~act] = src[k][~act]
        self._g_trial[act] = g[act]
        self._dirty[:] = act
        return Response(**{k: v.copy() for k, v in self._resp_t.items()}, **info)

    def continued(self, start) -> np.ndarray:
        """(n,) bool: the RVEs an ``apply(start=start)`` continues from their trial
        state (those of the last ``apply`` that ``start`` asks to continue)."""
        if isinstance(start, str):
            if start not in ("committed", "trial"):
                raise ValueError(f"start must be 'committed', 'trial' or an array of "
                                 f"{self.n_rve} booleans, got {start!r}")
            return self._dirty.copy() if start == "trial" else np.zeros(self.n_rve, bool)
        mask = np.asarray(start)
        if mask.dtype != bool or mask.shape != (self.n_rve,):
            raise ValueError(f"start must be 'committed', 'trial' or an array of "
                             f"{self.n_rve} booleans, got shape {mask.shape} {mask.dtype}")
        return self._dirty & mask

    def _idle_info(self) -> dict:
        """The per-RVE run information of RVEs that take no DEM step."""
        n = self.n_rve
        return dict(steps=np.zeros(n, np.int64), converged=np.ones(n, bool),
                    unbalanced=np.zeros(n), status=np.zeros(n, np.int64))

    def _check_status(self, st) -> None:
        """Raise on a cell that became too small, warn on capped or unstable RVEs."""
        if np.any(st == STATUS_CELL_TOO_SMALL):
            raise ValueError("deformed RVE cell became too small or too sheared for its "
                             "grains (cell width < 2 x cut-off)")
        n_bad = int(np.sum(st == STATUS_UNSTABLE))
        n_cap = int(np.sum(st == STATUS_NOT_CONVERGED))
        if n_bad or n_cap:
            p = self.params
            warnings.warn(f"dem_kernel: {n_cap} RVE(s) hit max_steps={p.max_steps} "
                          f"before ftol={p.ftol:g}, {n_bad} unstable (see "
                          "Response.status)", RuntimeWarning, stacklevel=3)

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
            for src, dst in ((self._resp_t, self._resp_c), (self._out_t, self._out_c)):
                for k in dst:
                    dst[k][rves] = src[k][rves]
        self._dirty[:] = False

    def trial_snapshot(self) -> dict:
        """In-memory copy of the trial of every RVE (state, response, outputs and which
        RVEs hold one); :meth:`restore_trial` makes it the trial again, bit for bit, so
        that the next ``commit`` commits it. The macro Newton's way back to a best
        iterate whose update no later one can repeat (continued trials)."""
        st = self.trial
        return dict(state={k: np.array(v, copy=True) for k, v in vars(st).items()
                           if isinstance(v, np.ndarray)},
                    coff=self.coff.copy(), dirty=self._dirty.copy(),
                    resp={k: v.copy() for k, v in self._resp_t.items()},
                    out={k: v.copy() for k, v in self._out_t.items()})

    def restore_trial(self, snap: dict) -> bool:
        """Back to a :meth:`trial_snapshot`; False (nothing changed) if the trial pair
        lists grew since (another layout)."""
        if not np.array_equal(snap["coff"], self.coff):
            return False
        for k, v in snap["state"].items():
            getattr(self.trial, k)[...] = v
        for key, src in (("_resp_t", snap["resp"]), ("_out_t", snap["out"])):
            for k, v in getattr(self, key).items():
                v[...] = src[k]
        self._dirty[:] = snap["dirty"]
        return True

    def committed_response(self) -> Response:
        """Response of the committed state (no DEM steps are run)."""
        return Response(**{k: v.copy() for k, v in self._resp_c.items()},
                        **self._idle_info())

    def outputs(self, trial: bool = False) -> dict:
        """Micro-structure descriptors of the committed (default) or the trial state:
        'void_ratio' (n,), 'coordination' (n,) (2 N_c / N_p), 'fabric' (n, d, d)
        (contact normals, trace 1); 2D: 'orientation_fabric' (n, 2, 2) (particle major
        axes); 3D: 'porosity' (n,)."""
        src = self._out_t if trial else self._out_c
        return {k: v.copy() for k, v in src.items()}

    def memory_bytes(self) -> int:
        """Bytes held by the batch's arrays, each counted once: both states, grains,
        per-RVE data, load buffers, scratch, responses and outputs."""
        arrays: dict[int, int] = {}

        def add(obj):
            if isinstance(obj, np.ndarray):
                arrays[id(obj)] = obj.nbytes
            elif isinstance(obj, dict):
                for v in obj.values():
                    add(v)
            elif obj is self.committed or obj is self.trial:
                add(vars(obj))
        add(vars(self))
        return int(sum(arrays.values()))

    def page_out(self, rves=None) -> int:
        """Release the memory of the states of RVEs ``rves`` (default: all) of a batch
        with ``storage``: their pages go to the backing files and are read back on the
        next access (a no-op without storage). Returns the bytes released."""
        if self.store is None:
            return 0
        rves = np.arange(self.n_rve) if rves is None else np.asarray(rves, np.int64)
        p_runs = runs(rves, self.poff)
        done = 0
        for st, coff in self._layouts():
            c_runs = runs(rves, coff) if coff is not None else None     # None: set-up
            for arr, per_particle in st.large_arrays():
                if arr.size:
                    done += self.store.page_out(arr, *(p_runs if per_particle else c_runs))
        work = getattr(self, "_w", None)
        if work is not None:                     # scratch kept per trial pair slot
            for name in self._SLOT_WORK:
                if work[name].shape[0] == int(self.coff[-1]):
                    done += self.store.page_out(work[name], *runs(rves, self.coff))
        return done

    def copy_trial(self, src, dst) -> None:
        """Give RVEs ``dst`` the trial of RVEs ``src``, as if they had computed it.

        Copies the trial state (positions, orientations, pair lists and tangential
        histories, cell, temperature), the trial response and outputs, the load of the
        last ``apply`` and whether there is something to commit: a later ``commit``
        accepts the copies, ``apply(start="trial")`` continues from them. This shares
        one computation between RVEs known to be identical (same grains, same committed
        state, same load); the copies report 0 DEM steps.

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
        n = self.n_rve
        if src.shape != dst.shape:
            raise ValueError(f"src and dst must have the same length, got {src.size} "
                             f"and {dst.size}")
        if np.any((src < 0) | (src >= n) | (dst < 0) | (dst >= n)):
            raise ValueError(f"RVE indices must lie in [0, {n})")
        if np.unique(dst).size != dst.size:
            raise ValueError("dst lists an RVE more than once")
        if src.size == 0:
            return
        npart, caps = np.diff(self.poff), np.diff(self.coff)
        bad = (npart[src] != npart[dst]) | (caps[src] != caps[dst])
        if np.any(bad):
            k = int(np.flatnonzero(bad)[0])
            raise ValueError(f"cannot copy RVE {src[k]} to RVE {dst[k]}: different particle "
                             "count or pair capacity")
        ps, pd = _span(self.poff, src, npart[src]), _span(self.poff, dst, npart[src])
        if (any(np.any(a[ps] != a[pd]) for a in self._grain_fields())
                or any(np.any(a[src] != a[dst]) for a in self._rve_fields())):
            raise ValueError("cannot copy the trial between RVEs of different grains")
        tr = self.trial
        for a in tr.particle_arrays():
            a[pd] = a[ps]
        m = tr.npair[src]
        cs, cd = _span(self.coff, src, m), _span(self.coff, dst, m)
        for a in (tr.pi, tr.pj, tr.ft):
            a[cd] = a[cs]
        for a in (tr.npair, tr.h, tr.T, self._g_trial, self._dirty, self._status, self._ratio,
                  *self._resp_t.values(), *self._out_t.values()):
            a[dst] = a[src]
        self._steps[dst] = 0
