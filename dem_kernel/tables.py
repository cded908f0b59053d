"""Grouped arguments of the Numba kernels (named tuples: Numba passes them by value,
unpacks their fields at compile time and caches the kernels like plain arguments).

StateArrays  one copy of the evolving state (``MechState.arrays()``)
GrainTable   per-particle and per-RVE constants of a batch, with its offsets
ContactLaw   contact law and material constants of homogenisation
LoadTable, RelaxParams, Workspace, RelaxOut   the rest of ``relax_batch``'s input

A prange body must not index a tuple's arrays directly (``dst.s[p] = ...``): Numba 0.61
drops such writes. Unpack the fields before the loop, or pass the tuples on to a kernel
called in the body (both are tested in tests/dem/test_kernel_tables.py).
"""
from __future__ import annotations

from collections import namedtuple

#: s (N, 2), th (N,), pi, pj (C,) int32, ft (C,), npair (n_rve,) int64, h (n_rve, 2, 2),
#: T (n_rve,): see :class:`dem_kernel.state.MechState`
StateArrays = namedtuple("StateArrays", "s th pi pj ft npair h T")

#: kind (0 disks, 1 superellipses); poff (n_rve + 1,), coff (n_rve + 1,) particle and
#: pair-slot offsets; rx, ry, ep (N,) shapes at T_ref (ry, ep length 1 for disks);
#: reach_ref (N,) bounding radii; invm, invI (N,) inverse mass and inertia;
#: z_p, solid_area_ref, dt, skin (n_rve,): thickness, grain area at T_ref, time step,
#: Verlet skin
GrainTable = namedtuple("GrainTable", "kind poff coff rx ry ep reach_ref invm invI z_p "
                                      "solid_area_ref dt skin")

#: kn, kt (N/m), mu, eta (K/(W m)), rho_c (J/(m^3 K)) as floats
ContactLaw = namedtuple("ContactLaw", "kn kt mu eta rho_c")

#: per-RVE load of ``relax_batch``: h_start (n_rve, 2, 2) start cells; theta, U
#: (n_rve,), (n_rve, 2, 2) polar decomposition of the increment; a0, a1 (n_rve,) grain
#: length factors at the start and the end of the ramp; n_ramp (n_rve,) int64 ramp steps
LoadTable = namedtuple("LoadTable", "h_start theta U a0 a1 n_ramp")

#: kn, kt, mu, damp, ftol (floats), min_steps, max_steps, scheme (ints: 0 damped
#: leapfrog, 1 FIRE), dt_max_factor (float: largest FIRE step / dt), gas_tol (float: a
#: relaxation whose contact forces per grain fall below gas_tol kn r_mean is stress-free)
RelaxParams = namedtuple("RelaxParams", "kn kt mu damp ftol min_steps max_steps scheme "
                                        "dt_max_factor gas_tol", defaults=(0.0,))

#: scratch of ``relax_batch``, per worker (first axis = worker): f (nw, nmax, 2), tq, disp,
#: reach, nxt (nw, nmax); ti, tj, tft (nw, cmax); head (nw, bins); mats (nw, 10, 2, 2);
#: v (nw, nmax, 2), om (nw, nmax) the velocities of the RVE the worker relaxes (zeroed
#: at its start: trial states keep no velocities); and per trial pair slot: psi (slots,
#: 2), the superellipse warm-start normals (length 1 for disks); pw (nw, DISK_ROWS, >= cmax)
#: the per-pair rows of the disk force loop (``integrate.disk_forces``); gs (nw, 4, nmax)
#: the per-grain terms of the grain sums (``integrate.tree_sum``)
Workspace = namedtuple("Workspace", "f tq disp reach ti tj tft head nxt mats psi v om pw gs")

#: results of ``relax_batch`` per RVE: status, steps (int64), ratio (float)
RelaxOut = namedtuple("RelaxOut", "status steps ratio")
