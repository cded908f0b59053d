"""Progress lines with an estimate of the time left, for runs of many steps.

    progress = Progress(total_steps=800, comm=comm)
    ...
    progress.done(100)                     # steps already finished (a resumed run)
    for k in range(n):
        info = scene.step()
        progress.step("CSR beta=1e-05", k + 1, n, info)

Rank 0 prints one line at most every ``every_s`` seconds (and at the end of each case)::

    [CSR beta=1e-05] step 40/200 t = 240 h, Newton 3 its; 0.91 s/step;
        case left ~ 2 min 25 s, run left ~ 9 min 40 s; dem 71% (ramp 20) homog 5%
        tangent 0% data 3% asm 6% lin 4% heat 2% out 1% rest 8%

The estimate is the mean wall time of the steps computed so far in this process times
the steps left (a resumed run does not count the steps it did not compute). The shares
at the end are rank 0's wall time so far, split by the run's timers
(:mod:`fe2dem.timing`: DEM with its ramp, homogenisation, tangent, data movement,
mechanics assembly, linear solves, heat, output, the rest).
"""

from __future__ import annotations

import time

from . import timing


def duration(seconds: float) -> str:
    """``3 h 05 min``, ``2 min 25 s``, ``12 s``."""
    s = int(round(max(seconds, 0.0)))
    if s >= 3600:
        return f"{s // 3600} h {s % 3600 // 60:02d} min"
    if s >= 60:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s} s"


def _damped(newton) -> str:
    """The progress line's note on a step committed with the viscous damper: how many
    sub-increments settled it, and the share of the internal force it left out of
    balance ("" for an undamped step)."""
    if not newton.stabilized:
        return ""
    settled = f", settled in {newton.settled}" if newton.settled else ""
    return f" (stabilized{settled}, imbalance {newton.imbalance:.1e})"


class Progress:
    """Steps done out of ``total_steps`` of a whole run, with time-left estimates.

    Parameters
    ----------
    total_steps : int
        Steps of the whole run (all cases).
    comm : mpi4py communicator, optional
        Only rank 0 prints.
    every_s : float
        Least time between two lines (a case's last step always prints).
    printer : callable, optional
        Where lines go (default ``print(..., flush=True)``).
    timers : fe2dem.timing.Timers, optional
        The split of the wall time at the end of a line (default the run's; False:
        none).
    """

    def __init__(self, total_steps: int, comm=None, every_s: float = 10.0, printer=None,
                 timers=None):
        self.timers = timing.RUN if timers is None else timers
        self.total = int(total_steps)
        self.rank = 0 if comm is None else comm.rank
        self.every_s = float(every_s)
        self.printer = printer or (lambda line: print(line, flush=True))
        self.finished = 0          # steps done in the run (computed or resumed)
        self.computed = 0          # steps computed by this process
        self.wall = 0.0            # their wall time
        self._last_print = -float("inf")
        self._t_step = time.perf_counter()

    def done(self, n_steps: int) -> None:
        """Count ``n_steps`` finished without computing them here (resumed)."""
        self.finished += int(n_steps)
        self._t_step = time.perf_counter()

    def rate(self) -> float:
        """Mean wall time per computed step [s] (0 before the first)."""
        return self.wall / self.computed if self.computed else 0.0

    def step(self, label: str, k: int, n: int, info=None) -> str | None:
        """Step ``k`` of ``n`` of case ``label`` is done; returns the line printed (or
        None)."""
        now = time.perf_counter()
        self.wall += now - self._t_step
        self._t_step = now
        self.computed += 1
        self.finished += 1
        if self.rank != 0 or (k < n and now - self._last_print < self.every_s):
            return None
        self._last_print = now
        r = self.rate()
        what = ""
        if info is not None:
            what = (f" t = {info.t / 3600.0:.4g} h, Newton {info.newton.iterations} its"
                    f"{' (stalled)' if info.newton.stalled else ''}"
                    f"{' (unbounded)' if info.newton.unbounded else ''}"
                    f"{_damped(info.newton)}")
        line = (f"[{label}] step {k}/{n}{what}; {r:.3g} s/step; case left ~ "
                f"{duration(r * (n - k))}, run left ~ "
                f"{duration(r * (self.total - self.finished))}")
        if self.timers:
            line += f"; {self.timers.line()}"
        self.printer(line)
        return line
