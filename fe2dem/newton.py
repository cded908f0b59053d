"""Newton's method for one load step of a :class:`fe2dem.mechanics.MechanicsProblem`:
iterations, stopping tests, step cutting and roll-back.

Trial/commit (docs/physics.md §2): every iteration hands the material the whole step
increment ``grad(u_k - u_n)`` from the last converged state; the material is committed
only when the (sub-)increment converged. Convergence (Eq. 22): ``||R_k|| <= eps_f
||R_0||`` or ``||R_k|| <= atol``; ``R_0`` is the residual at the start of the step with
the Dirichlet increment lifted into it (so a displacement-driven step has a non-zero
reference). Besides Eq. 22 an attempt may end on the stall test (a DEM noise floor,
accepted), the noise-floor test (no progress, and halving the increment did not lower
the residual: RVEs that jumped to other equilibria; accepted) or the stagnation test
(failed). The windows of these tests and the ``max_iter`` count start again after an
iterate in which RVEs went over to other branches (the material's ``rearranged``): the
residual of a collapse under way rises before it falls. A step that fails (non-finite values,
``max_iter`` reached, no progress, growth by ``divergence`` times ``R_0``) is retried
with half the increment (loads at the intermediate time, Gauss-point temperatures
interpolated linearly), up to ``max_cuts`` times; then, with
``NewtonOptions.unbound_fallback`` and a material whose continuation of jumped points
is bounded (its ``unbound``), the rest of the step is tried again without the bound and
``max_cuts`` more cuts; then, with ``NewtonOptions.stabilize``, the rest of the step is
tried again with a viscous stress on the strain increment
(:meth:`fe2dem.mechanics.MechanicsProblem.set_stabilization`) and ``max_cuts`` more
cuts, else (or if that fails too) :class:`ConvergenceError` is
raised and the committed sub-increments are undone. With ``NewtonOptions.settle`` a
damped step still out of balance at its end loads goes on there with damped
sub-increments until it is in balance (pseudo-transient continuation, ``_settle``).
The options are a :class:`fe2dem.scene_options.NewtonOptions`.
"""

from __future__ import annotations

import itertools
import weakref
from dataclasses import dataclass, field

import numpy as np
from mpi4py import MPI

from .material import optional_method, stress_to_mandel
from .scene_options import NewtonOptions
from .spaces import set_values


#: the mark of an iterate of a material without ``attempt_mark``: its update depends on
#: the iterate alone
_ITERATE_ALONE = object()


#: a stabilised step whose viscous force stayed below this fraction of the internal
#: force norm lets the next step start without the stabilisation
STABILIZE_OFF = 1e-3


class ConvergenceError(RuntimeError):
    """Newton did not converge even after the allowed step cuts."""


@dataclass
class NewtonResult:
    """Outcome of one (possibly cut) load step."""
    iterations: int = 0                    # linear solves, all sub-increments together
    residuals: list = field(default_factory=list)   # ||R|| of the last sub-increment
    cuts: int = 0                          # how many times the increment was halved
    increments: int = 0                    # committed sub-increments
    stalled: bool = False                  # accepted by the stall test, not by Eq. 22
    noise_floor: float = 0.0               # ||R|| accepted by the noise-floor test (0: none)
    unbounded: bool = False                # part of the step committed unbounded (unbound)
    stabilized: bool = False               # part of the step committed stabilised
    stabilization: float = 0.0             # largest viscous force / internal force norm
    settled: int = 0                       # damped sub-increments at the end loads (settle)
    imbalance: float = 0.0                 # viscous force / internal force norm at the end

    @property
    def relative_residual(self) -> float:
        r = self.residuals
        return r[-1] / r[0] if r and r[0] > 0 else 0.0


class NewtonSolver:
    """Newton iterations and step cutting on ``problem`` (a MechanicsProblem), with
    ``options`` (:class:`~fe2dem.scene_options.NewtonOptions`)."""

    def __init__(self, problem, options: NewtonOptions):
        # a weak reference: the problem owns its solver, and a finished scene (with its
        # RVE batch) is freed at once instead of waiting for the cycle collector
        self.problem, self.options = weakref.proxy(problem), options
        #: ||R|| at which the committed state was accepted (0: the initial state)
        self.accepted_residual = 0.0
        #: lowest ||R|| of the last attempt (its best iterate)
        self.attempt_best = np.inf
        #: ||R|| at which the last attempt was accepted by the noise-floor test (0: not)
        self.attempt_noise = 0.0
        #: the next step starts with the damper (NewtonOptions.stabilize): the last one
        #: needed it and still committed with a damper force above STABILIZE_OFF
        self.stabilizing = False

    # -- one load step -----------------------------------------------------------------
    def solve_step(self, t_old: float, t_new: float, T_old: np.ndarray,
                   T_new: np.ndarray) -> NewtonResult:
        """Advance from the committed state at ``t_old`` (Gauss temperatures ``T_old``) to
        ``t_new`` (``T_new``), cutting the increment on divergence; commits.

        All or nothing: if the step fails (:class:`ConvergenceError`, or any other
        exception) after some of its sub-increments were committed, those commits are
        undone — displacement, committed stress, clock and the material's state (through
        its ``snapshot``/``restore``, or ``state``/``set_state``) are exactly those of
        the start of the step. A material with neither cannot be rolled back: the
        problem is then marked ``broken`` (and refuses further steps) instead of going
        on from a state that mixes two times.

        A zero increment (the same temperatures and loads as the committed state, which
        is in equilibrium) is accepted at once, without a material update: a DEM RVE
        re-relaxed under an unchanged load only returns its noise.
        """
        p = self.problem
        if p.broken:
            raise RuntimeError(f"this problem cannot go on: {p.broken}")
        T_old = np.broadcast_to(np.asarray(T_old, dtype=float), (p.spaces.n_points,))
        T_new = np.broadcast_to(np.asarray(T_new, dtype=float), (p.spaces.n_points,))
        result = NewtonResult()
        if self._zero_increment(t_new, T_old, T_new):
            return self._hold(t_new, result)
        saved, t_done = None, t_old
        cuts_left = self.options.max_cuts
        imbalance = 0.0            # viscous force / internal force norm of the last commit
        if self.stabilizing and self.options.stabilize is not None:
            p.set_stabilization(self.options.stabilize)
            result.stabilized = True
        try:
            s, ds, cut_from = 0.0, 1.0, None
            while s < 1.0:
                s_new = min(1.0, s + ds)
                t = t_old + s_new * (t_new - t_old)
                T = T_old + s_new * (T_new - T_old)
                if self.attempt(t, T, result, cut_from):
                    # a floor measured in this step holds for its next sub-increments
                    cut_from = self.attempt_noise or None
                    if s_new < 1.0 and saved is None:    # the first partial commit
                        saved = self._save_committed()
                    imbalance = self._commit(result)
                    s, t_done = s_new, t
                    continue
                result.cuts += 1
                cut_from = self.attempt_best
                p.u.x.array[:] = p.u_n.x.array
                cuts_left -= 1
                if cuts_left < 0 and self._unbind(result):
                    # the rest of the step again, jumped points continued without the
                    # material's bound, with a new cut budget
                    cuts_left, ds, cut_from = self.options.max_cuts, 1.0 - s, None
                    continue
                if cuts_left < 0:
                    if self.options.stabilize is None or result.stabilized:
                        raise self._give_up(t_old, t_new, ds, result)
                    # the rest of the step again, with the damper and a new cut budget
                    p.set_stabilization(self.options.stabilize)
                    result.stabilized, cuts_left = True, self.options.max_cuts
                    ds, cut_from = 1.0 - s, None
                    continue
                ds *= 0.5
            if result.stabilized and self.options.settle and imbalance > STABILIZE_OFF:
                if saved is None:
                    saved = self._save_committed()
                imbalance = self._settle(t_new, T_new, result, imbalance)
        except BaseException:
            self._undo(saved, t_old, t_done)
            raise
        finally:
            p.set_stabilization(0.0)
            if result.unbounded:
                optional_method(p.material, "unbound")(False)
        result.imbalance = imbalance
        self.stabilizing = result.stabilized and (
            imbalance if self.options.settle else result.stabilization) > STABILIZE_OFF
        return result

    def _unbind(self, result: NewtonResult) -> bool:
        """The unbounded fallback (``NewtonOptions.unbound_fallback``): lift the
        material's bound on its continuation for the rest of the step, once and before
        the damper; False if it is off, used, or changes nothing (collective)."""
        p = self.problem
        unbound = optional_method(p.material, "unbound")
        if (not self.options.unbound_fallback or result.unbounded or result.stabilized
                or unbound is None):
            return False
        changed = p.spaces.mesh.comm.allreduce(bool(unbound(True)), op=MPI.LOR)
        if not changed:
            unbound(False)          # nothing to lift: back as it was
        result.unbounded = changed  # restored at the step's end (solve_step)
        return changed

    def _commit(self, result: NewtonResult) -> float:
        """Commit the converged (sub-)increment; returns the share of the internal force
        norm the damper's force leaves it out of balance by (0: undamped)."""
        p = self.problem
        damped = p.stabilization > 0.0
        imbalance = (p.stabilization_force_norm() / max(p.internal_force_norm(), 1e-300)
                     if damped else 0.0)
        result.stabilization = max(result.stabilization, imbalance)
        p.commit()
        p.equilibrated = not damped     # the damper's force is out of balance
        self.accepted_residual = float(result.residuals[-1])
        result.increments += 1
        return imbalance

    def _settle(self, t: float, T: np.ndarray, result: NewtonResult,
                imbalance: float) -> float:
        """Pseudo-transient continuation at the step's end loads (``NewtonOptions.
        settle``) from a damped commit out of balance by ``imbalance`` (its damper's
        force over the internal force norm): damped sub-increments that hold the
        loads, each committed, until one's imbalance falls below STABILIZE_OFF; the
        factor follows the ratio of the last two imbalances (switched evolution
        relaxation, Mulder & van Leer 1985). Returns the last imbalance."""
        p, o = self.problem, self.options
        s = s_max = o.stabilize
        while result.settled < o.settle and imbalance > STABILIZE_OFF:
            p.set_stabilization(s)
            committed = result.residuals            # those of the last commit
            if not self.attempt(t, T, result, None):
                p.u.x.array[:] = p.u_n.x.array
                result.residuals = committed
                if s >= s_max:            # the damper at its full factor failed
                    break
                s = min(s_max, 4.0 * s)
                continue
            ratio = self._commit(result)
            result.settled += 1
            s = float(np.clip(s * ratio / imbalance, 1e-3 * s_max, s_max))
            imbalance = ratio
        return imbalance

    def _give_up(self, t_old, t_new, ds, result) -> ConvergenceError:
        o = self.options
        res = ", ".join(f"{r:.3e}" for r in result.residuals)
        return ConvergenceError(
            f"Newton did not converge from t = {t_old:g} to t = {t_new:g}: "
            f"{result.cuts - 1} step cuts down to a fraction {ds:g} of the "
            f"increment (eps_f = {o.eps_f:g}, max_iter = {o.max_iter}); "
            f"last failure: {self.problem.last_failure}; last residuals: [{res}]")

    # -- one attempt -------------------------------------------------------------------
    def attempt(self, t: float, T: np.ndarray, result: NewtonResult,
                cut_from: float | None = None) -> bool:
        """Newton for the loads at ``t`` and Gauss-point temperatures ``T`` from the
        committed state; True if converged (material not yet committed). ``cut_from``:
        the best residual of the attempt at twice this increment that failed just
        before (the noise-floor test of ``NewtonOptions.noise_cut``); its own best is
        left in :attr:`attempt_best`."""
        p, o = self.problem, self.options
        p.set_loads(t)
        p.u.x.array[:] = p.u_n.x.array
        discard = optional_method(p.material, "discard")
        if discard is not None:          # a new attempt starts from the committed state
            discard()
        residuals = []
        result.residuals = residuals
        p.last_failure = None
        floors = None                        # (atol, stall floor, internal force norm)
        accel = _Acceleration(o)             # Aitken / Anderson state of the attempt
        best = (np.inf, None, None, None)    # lowest residual, its iterate, mark, trial
        self.attempt_best, self.attempt_noise = np.inf, 0.0
        predictor = o.predictor and optional_method(p.material, "predict") is not None
        marker = optional_method(p.material, "attempt_mark")
        snapshot = optional_method(p.material, "trial_snapshot")
        rearranged = optional_method(p.material, "rearranged")
        comm = p.spaces.mesh.comm
        since = 0           # the windows of the tests run from this iterate (an avalanche)
        first = 0           # the iterate of the first correction (1: a checked prediction)
        for it in itertools.count():
            predicted = predictor and it == 0
            mark = _ITERATE_ALONE if (predicted or marker is None) else marker()
            try:
                p.material_update(T, predict=predicted)
            except ArithmeticError:
                return False
            b = p.assemble_residual()
            nrm = b.norm()
            residuals.append(nrm)
            if not np.isfinite(nrm):
                p.last_failure = "non-finite residual"
                return False
            if rearranged is not None and self._collapsing(rearranged(), comm):
                since = it      # points went over to other branches: a collapse under way
            if it == 0:
                floors = self._floors(nrm)
            if predicted and nrm <= floors[0]:
                # a prediction inside the absolute floor is checked by a true update at
                # the same iterate (Dirichlet values set) before a correction moves it
                p.set_dirichlet_values()
                first = 1
                continue
            if predicted:
                pass            # a prediction is never accepted: always correct it once
            elif nrm <= floors[0] or (it > 0 and nrm <= o.eps_f * residuals[0]):
                return True
            elif nrm < best[0]:
                # an update no later one can repeat (mark None): keep its trial itself
                trial = self._trial_copy(snapshot) if mark is None else None
                best = (nrm, p.u.x.array.copy(), mark, trial)
                self.attempt_best = nrm
            stop = self._stop(T, residuals, best, floors, result, cut_from, since)
            if stop is not None:
                return stop
            capped = it - since == o.max_iter
            if capped or nrm > o.divergence * max(residuals[0], floors[0]):
                p.last_failure = "iteration cap" if capped else "residual growth"
                return False
            if not p.solve_linear(b):
                return False
            result.iterations += 1
            if p.ksp.getConvergedReason() < 0:
                p.last_failure = f"linear solve failed ({p.ksp.getConvergedReason()})"
                return False
            self._correct(accel, first=it == first, rising=it > first and nrm > residuals[-2])

    def _collapsing(self, moved: int, comm) -> bool:
        """Did more than ``collapse_share`` of all Gauss points (and at least one) go
        over to other branches in the last update (``moved`` on this process;
        collective)?"""
        moved, total = comm.allreduce(np.array([moved, self.problem.spaces.n_points]))
        return moved > 0 and moved > self.options.collapse_share * total

    def _floors(self, r0: float):
        """(atol, stall floor, internal force norm) of an attempt whose first residual
        is ``r0`` (see NewtonOptions: ``atol_rel``, ``stall_atol_rel``,
        ``stall_committed``, ``noise_cap_rel``)."""
        o = self.options
        fint = max(self.problem.internal_force_norm(), r0)
        atol = o.atol_rel * fint if o.atol is None else o.atol
        stall_floor = (o.stall_atol_rel or 0.0) * fint
        if o.stall_committed:
            stall_floor = max(stall_floor, self.accepted_residual)
        return atol, stall_floor, fint

    def _stop(self, T, residuals, best, floors, result, cut_from, since=0):
        """After an iterate: True to accept the attempt (the stall test, or the noise
        floor at the best iterate), False to fail it (stagnation), None to go on.
        ``since``: the last iterate in which RVEs went over to other branches (the
        material's ``rearranged``); the stall and stagnation windows start after it."""
        p, o = self.problem, self.options
        if self._stalled(residuals, floors[1], since):
            return self._accept_best(T, residuals, best,
                                     self._stall_scale(residuals, floors[1]), result)
        if not self._stagnated(residuals, since):
            return None
        if self._at_noise_floor(best[0], cut_from, floors[2]):
            if self._accept_best(T, residuals, best, best[0], result):
                self.attempt_noise = residuals[-1]
                result.noise_floor = max(result.noise_floor, residuals[-1])
                return True
            return False
        p.last_failure = f"no progress in {o.stagnation} iterations"
        if self._floor_measured(best[0], cut_from):
            # halving the increment did not lower it, but it is above the cap: say so,
            # with the cap that would accept it
            share = best[0] / floors[2]
            p.last_failure += (f" (a noise floor of {best[0]:.3g} = {share:.2g} of the "
                               f"internal force norm, above the noise cap {o.noise_cap_rel:g} "
                               f"(noise_cap_rel, --noise-cap); a cap above {share:.2g} "
                               f"accepts it)")
        return False

    def _at_noise_floor(self, best: float, cut_from, fint: float) -> bool:
        """The noise-floor test (``NewtonOptions.noise_cut``): the best residual is within
        a factor ``1/noise_cut`` of ``cut_from`` (that of the failed attempt at twice the
        increment: halving the increment did not lower it, so it does not come from the
        increment but from RVEs that jumped to another equilibrium; or the floor
        measured so in an earlier sub-increment of the step), and below
        ``noise_cap_rel`` times the internal force norm."""
        return self._floor_measured(best, cut_from) and best <= self.options.noise_cap_rel * fint

    def _floor_measured(self, best: float, cut_from) -> bool:
        """The first half of :meth:`_at_noise_floor`: ``best`` within a factor
        ``1/noise_cut`` of ``cut_from`` (the cap aside)."""
        o = self.options
        return (o.noise_cut is not None and cut_from is not None and np.isfinite(best)
                and o.noise_cut * cut_from <= best <= cut_from / o.noise_cut)

    def _accept_best(self, T, residuals, best, scale: float, result) -> bool:
        """End a stalled attempt at its best iterate (gone back to if the last is worse,
        and accepted only if its residual, measured again, is no worse than ``scale``
        or the stored best); marks the result stalled.

        If the material cannot repeat the best iterate's update (its mark is None:
        ``DEMMaterial(warm_start=True)``, whose updates continue the last trial) and
        the last iterate passes ``scale`` too, and it kept no copy of the best iterate's
        trial (the door's ``trial_snapshot``), the attempt ends at the last iterate: its
        residual was measured on the state that is committed, and going back would
        cost an update whose residual is not the best one's (the 40 x 160 hollow disk
        at T0 = 50 °C: best 347, last 495 within the scale 545, 689 when continued from
        the last trial at the best iterate, and the step failed)."""
        last = residuals[-1]
        lost = best[2] is None and best[3] is None and last <= scale
        if last > best[0] and not lost and self._back_to_best(T, best, residuals) > max(
                best[0] * (1.0 + 1e-9), scale):
            self.problem.last_failure = "the best iterate did not reproduce its residual"
            return False
        result.stalled = True
        return True

    def _back_to_best(self, T, best, residuals) -> float:
        """Return to the best iterate of the attempt (one more material update) and
        append its residual, measured again (returned). The caller accepts it only if it
        reproduced the stored one or still passes the stall test.

        A material whose update depends on more than the iterate (``DEMMaterial`` with
        ``skip_tol``: a point that ran once in an attempt keeps running; with
        ``warm_start``: an update continues the last trial) is handed back the state it
        had before that iterate's update (its ``attempt_mark`` / ``rewind``), so the
        update is the same, bit for bit; the committed state is then the one whose
        residual the stall test accepted. An iterate whose mark was None (a continued
        trial: no later update can repeat it) is gone back to through the copy of its
        trial taken when it was the best (``trial_snapshot`` / ``restore_trial``: no
        update, the residual is the recorded one bit for bit); without a copy the update
        continues the last trial, and its residual is the one measured here."""
        p = self.problem
        nrm, u, mark, trial = best
        p.u.x.array[:] = u
        if self._restore_trial(trial):
            again = p.assemble_residual().norm()
            residuals.append(again)
            return again
        rewind = optional_method(p.material, "rewind")
        if mark is not None and mark is not _ITERATE_ALONE and rewind is not None:
            rewind(mark)
        p.material_update(T)
        again = p.assemble_residual().norm()
        residuals.append(again)
        return again

    def _trial_copy(self, snapshot):
        """The material's trial (``trial_snapshot``) and the stress and tangent data
        it gave, or None (a material without the method, or nothing to copy)."""
        p = self.problem
        snap = snapshot() if snapshot is not None else None
        if snap is None:
            return None
        return snap, p.sigma.x.array.copy(), p.D.x.array.copy(), p.last_response

    def _restore_trial(self, trial) -> bool:
        """Back to a :meth:`_trial_copy` (the caller set the iterate's displacement);
        False, on every process, if there is none or the material could not put it
        back on one of them (collective)."""
        p = self.problem
        ok = trial is not None and bool(p.material.restore_trial(trial[0]))
        if not p.spaces.mesh.comm.allreduce(ok, op=MPI.LAND):
            return False
        snap, sigma, D, response = trial
        p.sigma.x.array[:] = sigma
        p.D.x.array[:] = D
        p.last_response = response
        return True

    def _correct(self, accel, first: bool, rising: bool):
        """u -= the last linear solve's correction (rigid body modes removed, then
        accelerated by ``accel``: Aitken's factor or Anderson's mixing, see
        :class:`_Acceleration`). ``first``: the correction carries the Dirichlet
        increments (or follows a predicted iterate); ``rising``: the last iterate's
        residual was above the one before it."""
        p = self.problem
        du = p.correction.x.petsc_vec
        for z in p.rigid_body_modes:
            du.axpy(-du.dot(z), z)
        accel(du, p.u.x.petsc_vec, first, rising)
        p.correction.x.scatter_forward()
        p.u.x.array[:] -= p.correction.x.array

    # -- stopping tests ----------------------------------------------------------------
    def _stalled(self, residuals, floor: float = 0.0, since: int = 0) -> bool:
        """The stall test of ``stall_tol`` and ``stall_atol_rel`` (``floor``: the
        latter times the internal force norm; see NewtonOptions), its window over the
        iterates after ``since``."""
        scale = self._stall_scale(residuals, floor)
        return (scale > 0.0
                and self._no_progress(residuals[since:], self.options.stall_window)
                and min(residuals[1:]) <= scale)

    def _stall_scale(self, residuals, floor: float) -> float:
        """The residual below which a stalled attempt is accepted (``stall_tol`` times
        R0, or ``floor``)."""
        o = self.options
        return max(o.stall_tol * residuals[0] if o.stall_tol else 0.0, floor)

    def _stagnated(self, residuals, since: int = 0) -> bool:
        """The stagnation test (see NewtonOptions), its window over the iterates after
        ``since``."""
        w = self.options.stagnation
        return w is not None and self._no_progress(residuals[since:], w)

    @staticmethod
    def _no_progress(residuals, w: int) -> bool:
        """The last ``w`` residuals all above 90 % of the best before them (the first
        residual, a prediction or the committed state, is not counted)."""
        return len(residuals) >= w + 2 and min(residuals[-w:]) > 0.9 * min(residuals[1:-w])

    # -- zero increments and roll-back -------------------------------------------------
    def _zero_increment(self, t_new: float, T_old: np.ndarray, T_new: np.ndarray) -> bool:
        """True (on every process) if the step changes neither temperatures nor loads
        and the committed state is an equilibrium (a converged step, or an initial
        state balanced by ``balance_initial_stress``)."""
        p = self.problem
        same = p.equilibrated and bool(np.array_equal(T_old, T_new))
        if same:
            p.set_loads(t_new)
            same = bool(np.array_equal(p.loads_committed, p.load_values()))
        return bool(p.spaces.mesh.comm.allreduce(same, op=MPI.LAND))

    def _hold(self, t_new: float, result: NewtonResult) -> NewtonResult:
        """Accept the committed state at ``t_new`` (a zero increment)."""
        p = self.problem
        p.set_loads(t_new)
        p.u.x.array[:] = p.u_n.x.array
        set_values(p.spaces, p.sigma, stress_to_mandel(p.committed_stress))
        result.residuals = [p.assemble_residual().norm()]
        result.increments = 1
        return result

    def _save_committed(self):
        """What :meth:`_undo` needs to return to the committed state."""
        p = self.problem
        m = p.material
        snapshot, restore = optional_method(m, "snapshot"), optional_method(m, "restore")
        state, set_state = optional_method(m, "state"), optional_method(m, "set_state")
        if snapshot and restore:
            mat = (restore, snapshot())
        elif state and set_state:
            mat = (set_state, {k: np.array(v, copy=True) for k, v in state().items()})
        else:
            mat = None              # (how to go back, to what)
        return (p.u_n.x.array.copy(), p.committed_stress.copy(),
                p.last_response, p.equilibrated, p.loads_committed, self.accepted_residual,
                mat)

    def _undo(self, saved, t_old: float, t_done: float) -> None:
        """Back to the state of the start of the step at ``t_old`` (``saved``: None if
        nothing was committed since; ``t_done``: the time of the last commit)."""
        p = self.problem
        discard = optional_method(p.material, "discard")
        if saved is not None:
            u_n, stress, response, equilibrated, loads, accepted, mat = saved
            if mat is None:
                p.broken = (f"a failed step left the material "
                            f"{type(p.material).__name__} at t = {t_done:g} while the "
                            f"scene went back to t = {t_old:g}; give it snapshot()/restore() "
                            "or state()/set_state() to make failed steps undoable")
                return
            mat[0](mat[1])
            p.u_n.x.array[:] = u_n
            p.committed_stress = stress
            p.last_response, p.equilibrated = response, equilibrated
            p.loads_committed = loads
            self.accepted_residual = accepted
        elif discard is not None:
            discard()
        p.u.x.array[:] = p.u_n.x.array
        set_values(p.spaces, p.sigma, stress_to_mandel(p.committed_stress))
        p.set_loads(t_old)


class _Acceleration:
    """Acceleration of the Newton corrections of one attempt (``NewtonOptions.
    acceleration``), called with the correction ``du`` (u_new = u - du, changed in
    place) and the current iterate ``u`` (PETSc vectors).

    * None: plain Newton.
    * "aitken": Aitken's dynamic relaxation factor (Irons & Tuck),
      ``omega_k = -omega_{k-1} du_{k-1}.(du_k - du_{k-1}) / |du_k - du_{k-1}|^2``,
      clipped to [0.05, 20]. With a tangent that is too stiff (the affine Eq. 18
      stiffness of a disordered packing) Newton converges linearly; this scales each
      correction so that the dominant error mode is removed, at the cost of two dot
      products.
    * "anderson": Anderson mixing of depth ``anderson_depth`` (Walker & Ni 2011, type
      II) on the fixed-point map ``g(u) = u - J^-1 R(u)`` of Newton itself:
      ``f_k = -du_k``, ``gamma = argmin |f_k - dF gamma|`` over the differences of the
      last corrections, ``u_{k+1} = u_k + f_k - (dU + dF) gamma``. A frictional RVE's
      response has a kink at every contact that starts or stops sliding, so its own
      tangent (even the relaxed consistent one) leaves a linear rate; the secant
      information of the last iterates removes the leading error modes for two dot
      products per pair. The history is cleared when a residual rises.

    The first correction of an attempt (it carries the Dirichlet increments, or
    follows the material's prediction) is taken whole and starts no history.
    """

    def __init__(self, options: NewtonOptions):
        self.kind = options.acceleration
        self.depth = options.anderson_depth
        self.omega, self.previous = 1.0, None           # Aitken
        self.history = []                                # Anderson: (u_k, f_k)

    def __call__(self, du, u, first: bool, rising: bool) -> None:
        if self.kind == "aitken":
            self._aitken(du)
        elif self.kind == "anderson":
            self._anderson(du, u, first, rising)

    def _aitken(self, du) -> None:
        current = du.copy()
        if self.previous is not None:
            diff = current.copy()
            diff.axpy(-1.0, self.previous)
            den = diff.dot(diff)
            if den > 0:
                self.omega = float(np.clip(-self.omega * self.previous.dot(diff) / den,
                                           0.05, 20.0))
            self.previous.destroy()
            diff.destroy()
        self.previous = current
        du.scale(self.omega)

    def _anderson(self, du, u, first: bool, rising: bool) -> None:
        if first or rising:
            self.history = []
        if first:
            return
        f = -du.array_r.copy()
        self.history.append((u.array_r.copy(), f))
        self.history = self.history[-(self.depth + 1):]
        if len(self.history) < 2:
            return
        dU = np.array([b[0] - a[0] for a, b in zip(self.history, self.history[1:])])
        dF = np.array([b[1] - a[1] for a, b in zip(self.history, self.history[1:])])
        comm = du.getComm().tompi4py()
        gram = comm.allreduce(dF @ dF.T)
        rhs = comm.allreduce(dF @ f)
        scale = np.trace(gram)
        if not scale > 0.0:
            return
        gamma = np.linalg.lstsq(gram + 1e-12 * scale * np.eye(len(rhs)), rhs, rcond=None)[0]
        du.array[:] = -(f - gamma @ (dU + dF))
