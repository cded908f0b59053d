"""Where a run's wall time and memory go: named timers, a breakdown in every summary.

The run's :class:`Timers` (:data:`RUN`, created when this module is first imported) is
owned by every :class:`fe2dem.coupling.Scene` (``scene.timers``), which hands it to its
solvers and its material; the DEM batch (``dem_kernel.RVEBatch``) reports into it too::

    with timers("heat"):           # a section: time.perf_counter at entry and exit
        heat.solve_steady(t)

Sections nest and are *exclusive*: the time of a section opened inside another is not
counted in the outer one (``data`` around a material update holds only what the DEM,
homogenisation and tangent sections inside it leave), so the parts never overlap and
add up, with ``rest`` (everything outside any section), to the wall time since the
timers started. A section opened with ``absorb=True`` keeps the sections inside it in
its own part (the DEM steps of the element tests count as ``tangent``).

The parts (:data:`PARTS`):

``heat``            heat solve (material update of Eq. 7, assembly, solve)
``assembly``        mechanics residual and Jacobian assembly (Eq. 20b, 21a-d)
``linear``          factorisation and solve of the mechanics' linear systems
``dem_ramp``, ``dem_relaxation``
                    the DEM (``relax_batch``): its time split between the ramp steps and
                    the relaxation steps in proportion to their counts (one Numba call
                    runs both; per RVE ``min(steps, n_ramp)`` ramp steps)
``homogenisation``  RVE stress, tangent, conductivity, fabric (Eqs. 12-18)
``tangent``         element tests and relaxed consistent tangents (RVE stiffness matrices)
``data``            moving data between the quadrature Functions and the batch (strain
                    increments and temperatures to the Gauss points, responses back)
``output``          XDMF / HDF5 and the plot data
``rest``            the wall time minus the named parts (Python, set-up, Numba compiles,
                    Newton bookkeeping, MPI waits outside the sections)

Memory (:meth:`Timers.summary`): the peak resident memory split into ``dem_state``
(bytes of the batch arrays, the material's ``memory_bytes``: ``RVEBatch.memory_bytes``;
the largest of the run),
``fe_data`` (the DOLFINx Functions and PETSc vectors, matrices and factors of the
largest scene, :func:`fe_bytes`), ``baseline`` (resident memory before the first scene
was built, less a DEM batch built before it) and ``other`` (the peak less the three:
Python objects, temporaries, Numba scratch). Over MPI ranks the memory is summed and
each time part is the slowest rank's (``per_rank`` lists every rank's parts, each
adding up to its wall time); the ranks report at :meth:`Timers.sync` (collective, at
every ``Scene.close``), the time after a rank's last report is its ``rest``.
"""

from __future__ import annotations

import contextlib
import os
import resource
import time

import numpy as np

from .material import optional_method

#: the timed sections
SECTIONS = ("heat", "assembly", "linear", "dem", "homogenisation", "tangent", "data",
            "output")
#: the parts of the breakdown, in order; they add up to the wall time
PARTS = ("heat", "assembly", "linear", "dem_ramp", "dem_relaxation", "homogenisation",
         "tangent", "data", "output", "rest")
#: counters: DEM steps of the macro RVE updates (the first two), the implicit RVE
#: updates' Newton iterations, factorisations and fallbacks to the explicit one, and the
#: Gauss points marked jumped (``DEMMaterial(jump_tol)``)
COUNTS = ("dem_ramp_steps", "dem_relaxation_steps", "dem_implicit_iterations",
          "dem_implicit_factorisations", "dem_implicit_fallbacks", "rve_jumps")
_N_STEPS = 2
_MEMORY = ("peak_rss", "baseline", "dem_state", "fe_data")


class _Section:
    """The context manager of one section name (one object per name: no allocation per
    use)."""
    __slots__ = ("timers", "name", "absorb")

    def __init__(self, timers, name: str, absorb: bool):
        self.timers, self.name, self.absorb = timers, name, absorb

    def __enter__(self):
        self.timers._enter(self.name, self.absorb)

    def __exit__(self, *exc):
        self.timers._exit()


class Timers:
    """Exclusive wall-time sections, DEM step counters and memory notes of one run.

    Parameters
    ----------
    clock : callable, optional
        Seconds (default :func:`time.perf_counter`).
    """

    def __init__(self, clock=time.perf_counter):
        self.clock = clock
        self.restart()

    def restart(self) -> None:
        """Start again from zero now (a new run: :class:`fe2dem.runs.RunFolder` restarts
        :data:`RUN`, so that runs in one process, e.g. demos through ``runpy``, do not
        add up)."""
        clock = self.clock
        self.seconds = dict.fromkeys(SECTIONS, 0.0)
        self.counts = dict.fromkeys(COUNTS, 0)
        self.memory = {"baseline": None, "dem_state": 0, "fe_data": 0}
        self.started = clock()
        self._stack: list = []          # open (name, absorb); None: inside an absorbing one
        self._absorbing = False
        self.entries = 0                # sections entered (for the timers' own cost)
        self._since = self.started      # time the innermost open section was resumed
        self._sections = {(n, a): _Section(self, n, a) for n in SECTIONS for a in (0, 1)}
        self._ranks = None              # rows of every rank at the last sync (rank 0)
        self._synced_at = None          # this rank's wall time at that sync
        self._history: list = []        # every rank's rows at every sync (rank 0)

    # -- sections --------------------------------------------------------------------
    def __call__(self, name: str, absorb: bool = False) -> _Section:
        """The section ``name`` (one of :data:`SECTIONS`) as a context manager;
        ``absorb``: sections opened inside it count as this one."""
        return self._sections[name, bool(absorb)]

    def _enter(self, name: str, absorb: bool) -> None:
        self.entries += 1
        if self._absorbing:             # inside an absorbing section: its time
            self._stack.append(None)
            return
        now = self.clock()
        if self._stack:
            self.seconds[self._stack[-1][0]] += now - self._since
        self._stack.append((name, absorb))
        self._since = now
        self._absorbing = absorb

    def _exit(self) -> None:
        top = self._stack.pop()
        if top is None:
            return
        now = self.clock()
        self.seconds[top[0]] += now - self._since
        self._since = now
        self._absorbing = False

    def count(self, name: str, n: int) -> None:
        """Add ``n`` to counter ``name`` (:data:`COUNTS`); not inside an absorbing
        section (the element tests' DEM steps are not the macro RVE updates')."""
        if not self._absorbing:
            self.counts[name] += int(n)

    def wall(self) -> float:
        """Wall time since the timers started [s]."""
        return self.clock() - self.started

    # -- memory ----------------------------------------------------------------------
    def note_baseline(self, less: int = 0) -> None:
        """The resident memory now, less ``less`` bytes, as the baseline (once: the
        first scene)."""
        if self.memory["baseline"] is None:
            self.memory["baseline"] = max(rss_bytes() - int(less), 0)

    def note_memory(self, dem_state: int = 0, fe_data: int = 0) -> None:
        """The DEM state and FE data of a scene (the largest of the run are kept)."""
        self.memory["dem_state"] = max(self.memory["dem_state"], int(dem_state))
        self.memory["fe_data"] = max(self.memory["fe_data"], int(fe_data))

    # -- the breakdown ---------------------------------------------------------------
    def parts(self, now: float | None = None) -> dict:
        """This rank's parts [s] (:data:`PARTS`) at ``now`` (default: now), adding up
        to the wall time since the start; the open sections count up to ``now``."""
        now = self.clock() if now is None else now
        sec = dict(self.seconds)
        open_ = [t for t in self._stack if t is not None]
        if open_:
            sec[open_[-1][0]] += now - self._since
        ramp, relax = (self.counts[k] for k in COUNTS[:_N_STEPS])
        f = ramp / (ramp + relax) if ramp + relax else 0.0
        out = {k: sec[k] for k in ("heat", "assembly", "linear")}
        out.update(dem_ramp=f * sec["dem"], dem_relaxation=(1.0 - f) * sec["dem"])
        out.update({k: sec[k] for k in ("homogenisation", "tangent", "data", "output")})
        out["rest"] = (now - self.started) - sum(out.values())
        return out

    def _row(self) -> np.ndarray:
        """wall, parts, counts and memory of this rank as one vector."""
        mem, now = self.memory, self.clock()
        return np.array([now - self.started, *self.parts(now).values(), *self.counts.values(),
                         peak_rss_bytes(), mem["baseline"] or 0, mem["dem_state"],
                         mem["fe_data"]], dtype=float)

    def sync(self, comm) -> None:
        """Collective: every rank's breakdown so far to rank 0 (the summary's)."""
        row = self._row()
        rows = comm.gather(row, root=0)
        if comm.rank == 0:
            self._ranks, self._synced_at = np.array(rows), row[0]
            self._history.append(self._ranks)

    def summary(self) -> dict:
        """The ``"breakdown"`` of ``summary.json`` (rank 0, not collective): wall time
        [s] and its parts, DEM steps, memory [bytes]; see the module docstring."""
        me = self._row()
        rows = [me]
        if self._ranks is not None and len(self._ranks) > 1:
            rows = np.array(self._ranks, copy=True)
            rows[:, 0] += me[0] - self._synced_at        # the others' time since: rest
            rows[:, len(PARTS)] += me[0] - self._synced_at
            rows[0] = me
        rows = np.asarray(rows)
        n_p, n_c = len(PARTS), len(COUNTS)
        per_rank = [dict(zip(PARTS, r[1:1 + n_p].tolist())) for r in rows]
        mem = dict(zip(_MEMORY, rows[:, 1 + n_p + n_c:].sum(axis=0).astype(int).tolist()))
        mem["other"] = mem["peak_rss"] - mem["baseline"] - mem["dem_state"] - mem["fe_data"]
        out = {"wall_s": float(rows[:, 0].max()),
               "time_s": {k: float(rows[:, 1 + i].max()) for i, k in enumerate(PARTS)},
               "dem_steps": {k.replace("dem_", "").replace("_steps", ""):
                             int(rows[:, 1 + n_p + i].sum())
                             for i, k in enumerate(COUNTS[:_N_STEPS])},
               "dem_implicit": {k.replace("dem_implicit_", ""):
                                int(rows[:, 1 + n_p + i].sum())
                                for i, k in enumerate(COUNTS) if k.startswith("dem_implicit_")},
               # Gauss points marked jumped (DEMMaterial(jump_tol)), all attempts
               "rve_jumps": int(rows[:, 1 + n_p + COUNTS.index("rve_jumps")].sum()),
               "memory_bytes": mem, "ranks": len(rows), "sections_entered": self.entries}
        if len(rows) > 1:
            out["per_rank_time_s"] = per_rank
            out["per_rank_dem_steps"] = rows[:, 1 + n_p:1 + n_p + _N_STEPS].sum(
                axis=1).astype(int).tolist()
        out["scenes"] = self._scenes()
        return out

    def _scenes(self) -> list:
        """Wall time and parts between consecutive syncs (one per ``Scene.close``: a
        scene's own work, the set-up before it since the previous one, e.g. its element
        tests; the first also the imports), each part the slowest rank's."""
        out, prev = [], None
        n_p = len(PARTS)
        for rows in self._history:
            d = rows if prev is None else rows - prev
            prev = rows
            out.append({"wall_s": float(d[:, 0].max()),
                        "time_s": {k: float(d[:, 1 + i].max()) for i, k in enumerate(PARTS)},
                        "dem_steps": int(d[:, 1 + n_p:1 + n_p + _N_STEPS].sum())})
        return out

    def line(self) -> str:
        """This rank's parts as shares of its wall time, for a progress line:
        ``dem 71% (ramp 20) homog 5% ...``."""
        p = self.parts()
        w = max(sum(p.values()), 1e-12)
        pc = {k: 100.0 * v / w for k, v in p.items()}
        dem = pc["dem_ramp"] + pc["dem_relaxation"]
        return (f"dem {dem:.0f}% (ramp {pc['dem_ramp']:.0f}) homog "
                f"{pc['homogenisation']:.0f}% tangent {pc['tangent']:.0f}% data "
                f"{pc['data']:.0f}% asm {pc['assembly']:.0f}% lin {pc['linear']:.0f}% heat "
                f"{pc['heat']:.0f}% out {pc['output']:.0f}% rest {pc['rest']:.0f}%")


class NoTimers(Timers):
    """Timers that time nothing (sections are no-ops, steps are not counted): the
    breakdown then has the whole wall time in ``rest``. For measuring the timers'
    own overhead (``FE2DEM_TIMERS=off``, benchmarks/timer_overhead.py)."""

    _none = contextlib.nullcontext()

    def __call__(self, name: str, absorb: bool = False):
        return self._none

    def count(self, name: str, n: int) -> None:
        pass


#: the run's timers: every Scene's by default, and the DEM batches' (dem_kernel),
#: restarted by every RunFolder; ``FE2DEM_TIMERS=off`` in the environment: :class:`NoTimers`
RUN = NoTimers() if os.environ.get("FE2DEM_TIMERS", "").lower() in ("off", "0") else Timers()


def rss_bytes() -> int:
    """Resident memory of this process now [bytes] (0 where /proc is missing)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * resource.getpagesize()
    except OSError:
        return 0


def peak_rss_bytes() -> int:
    """Peak resident memory of this process [bytes]."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def material_bytes(material) -> int:
    """Bytes of the material's state arrays, its optional ``memory_bytes`` (the DEM
    batch's arrays for :class:`fe2dem.dem_material.DEMMaterial`); 0 without it or for
    a factory not yet called."""
    if not hasattr(material, "update"):
        return 0
    size = optional_method(material, "memory_bytes")
    return int(size()) if size is not None else 0


def fe_bytes(scene) -> int:
    """Estimated bytes of a scene's FE data on this rank: the arrays of its DOLFINx
    Functions (fields and quadrature Functions), its PETSc vectors, its matrices (AIJ:
    8 + 4 bytes per allocated entry, 4 per row) and their LU factors (MUMPS INFO(16),
    MB allocated for the factorisation, where PETSc gives it), and the mesh geometry."""
    from petsc4py import PETSc
    total = scene.spaces.mesh.geometry.x.nbytes
    seen = set()
    for problem in (scene.mechanics, scene.heat):
        for v in list(vars(problem).values()):
            for obj in (v if isinstance(v, (list, tuple)) else (v,)):
                if id(obj) in seen:
                    continue
                seen.add(id(obj))
                total += _object_bytes(obj, PETSc)
    return int(total)


def _object_bytes(obj, PETSc) -> int:
    """Bytes of one Function, Vec, Mat or KSP (its factor), else 0."""
    if isinstance(obj, PETSc.Mat):
        info = obj.getInfo()
        return int(info.get("nz_allocated", 0) * 12 + 4 * obj.getLocalSize()[0])
    if isinstance(obj, PETSc.Vec):
        return 8 * obj.getLocalSize()
    if isinstance(obj, PETSc.KSP):
        try:
            pc = obj.getPC()
            if pc.getType() == "lu" and pc.getFactorSolverType() == "mumps":
                return int(pc.getFactorMatrix().getMumpsInfo(16)) * 1_000_000
        except PETSc.Error:
            pass
        return 0
    x = getattr(obj, "x", None)
    array = getattr(x, "array", None)
    return int(array.nbytes) if isinstance(array, np.ndarray) else 0
