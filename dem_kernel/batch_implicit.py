"""The implicit RVE update of ``RVEBatch`` (``DEMParams(solver="implicit")``, disks):
Newton on each RVE's equilibrium from its committed state (:mod:`dem_kernel.implicit`),
the explicit relaxation for the RVEs it does not converge.

``ImplicitUpdate`` is a mixin of :class:`dem_kernel.batch.RVEBatch`; it uses the batch's
load tables (``_set_load``), states, work space and ``BatchCore._relax``.
"""
from __future__ import annotations

import numba
import numpy as np

from .batch_core import _OVERFLOW_RESTARTS
from .contacts import STATUS_OK, STATUS_PAIR_OVERFLOW
from .implicit import (IMPLICIT_OK, implicit_batch, implicit_control, tangent_law)
from .stiffness import REG


class ImplicitUpdate:
    """Implicit update and its relaxed tangents (methods of ``RVEBatch``).

    Attributes
    ----------
    implicit_tangent : bool
        Also compute the relaxed consistent tangent of every implicitly updated RVE (one
        more factorisation each); :meth:`stiffness_tangent` with ``trial=True`` then
        returns it without a new assembly. Set by ``fe2dem.DEMMaterial(tangent="relaxed")``.
    implicit_info : dict
        Of the last ``apply``, per RVE: ``iterations``, ``factorisations`` (int) and
        ``implicit`` (bool: ended at an implicit equilibrium, with its tangent; False where
        the explicit relaxation stands or nothing ran),
        ``reason`` (0 converged, else why it stopped: ``dem_kernel.implicit.IMPLICIT_*``;
        for an RVE that fell back, why the implicit update did).
        The timers count every implicit run (a fallback's polish too): iterations,
        factorisations, and as fallbacks the runs that did not converge.
    """

    implicit_tangent = False

    def _alloc_implicit(self):
        n = self.n_rve
        self.implicit_info = dict(iterations=np.zeros(n, np.int64),
                                  factorisations=np.zeros(n, np.int64),
                                  implicit=np.zeros(n, bool),
                                  reason=np.zeros(n, np.int64))
        self._imp_D = np.zeros((n, 4, 3))

    def _check_solver(self):
        if self.params.solver != "explicit" and self.kind_name != "disk":
            raise ValueError(f"DEMParams.solver={self.params.solver!r} needs disk RVEs, got "
                             f"{self.kind_name!r} grains (use solver='explicit')")

    def _relax(self, rves, g, T, act, cont):
        """``solver="implicit"``: the implicit update of RVEs ``rves`` from their
        committed states (a continued trial, ``start="trial"``, starts again from the
        commit: the update is a function of the increment); the RVEs it leaves
        unconverged relax explicitly and are then polished. ``solver="polish"``: the
        explicit relaxation, then the implicit update of its result under no further
        load (the equilibrium to ``implicit_tol`` nearest to the relaxed state)."""
        solver = self.params.solver
        if solver == "explicit":
            return super()._relax(rves, g, T, act, cont)
        info = self.implicit_info
        info["implicit"][:] = False
        if solver == "polish":
            self._polish(rves, g, T, act, cont)
            return
        if cont.any():
            cont[:] = False
            self._set_load(rves, g, T, cont)
        self._implicit(rves, self._LoadTable(self._h_start, self._rot, self._U, self._a0,
                                             self._a1, self._nramp), from_commit=True)
        failed = rves[self._status[rves] != IMPLICIT_OK]
        self._steps[rves[self._status[rves] == IMPLICIT_OK]] = 0
        self._status[rves] = STATUS_OK
        if failed.size:                   # relaxed explicitly, then polished
            sub = np.zeros(self.n_rve, bool)
            sub[failed] = True
            why = self.implicit_info["reason"][failed]
            self._polish(failed, g, T, sub, np.zeros(self.n_rve, bool))
            self.implicit_info["reason"][failed] = why     # why the update fell back

    def _polish(self, rves, g, T, act, cont):
        """The explicit relaxation of RVEs ``rves``, then the implicit update with no
        further load of those it converged (a polish that fails keeps the relaxation)."""
        super()._relax(rves, g, T, act, cont)
        done = rves[self._status[rves] == STATUS_OK]
        self._implicit(done, self._at_rest(done, T), from_commit=False)
        self._status[done] = STATUS_OK

    def _at_rest(self, rves, T):
        """Load table of no further load on the trial states of ``rves`` at ``T``."""
        n, d = self.n_rve, self.dim
        a = np.ones(n)
        a[rves] = self._a(T[rves])
        return self._LoadTable(self.trial.h.copy(), np.zeros(n), np.tile(np.eye(d), (n, 1, 1)),
                               a, a, np.ones(n, np.int64))

    def _implicit(self, rves, load, from_commit):
        """Run the implicit kernel on ``rves`` under ``load`` (trial states copied from
        the committed ones first when ``from_commit``; pair lists grown and the kernel
        run again on an overflow)."""
        ctl = implicit_control(self.params, self.implicit_tangent)
        law = tangent_law(self.params, REG)
        info = self.implicit_info
        for _ in range(_OVERFLOW_RESTARTS):
            if from_commit:
                self._copy(rves, self.committed, self.trial)
            if numba.get_num_threads() != self._nw:
                self._alloc_work()
            self._status[rves] = 0
            implicit_batch(rves, self._nw, self.grain_table(), self.trial.arrays(), load,
                           law, ctl, self._Workspace(**self._w),
                           (self._status, info["iterations"], self._ratio,
                            info["factorisations"], self._imp_D))
            if not np.any(self._status[rves] == STATUS_PAIR_OVERFLOW):
                break
            self._grow_pairs()
        ok = self._status[rves] == IMPLICIT_OK
        info["reason"][rves] = self._status[rves]
        info["implicit"][rves[ok]] = True
        self.timers.count("dem_implicit_iterations", int(info["iterations"][rves].sum()))
        self.timers.count("dem_implicit_factorisations",
                          int(info["factorisations"][rves].sum()))
        self.timers.count("dem_implicit_fallbacks", int(rves.size - ok.sum()))

    def _implicit_tangents(self, act):
        """RVEs of ``act`` whose trial relaxed tangent the last implicit update computed,
        and those tangents (k, 4, 3)."""
        if not self.implicit_tangent:
            return np.zeros(self.n_rve, bool), None
        have = act & self._dirty & self.implicit_info["implicit"]
        return have, self._imp_D[have]
