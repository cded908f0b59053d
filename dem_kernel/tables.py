"""Grouped arguments of the Numba kernels (named tuples: Numba passes them by value,
unpacks their fields at compile time and caches the kernels like plain arguments).

StateArrays  one copy of the evolving state (``MechState.arrays()``)
GrainTable   per-particle and per-RVE constants of a batch, with its offsets
ContactLaw   contact law and material constants of homogenisation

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
