"""Grouped arguments of the 3D Numba kernels (named tuples, as :mod:`dem_kernel.tables`).

The 2D tuples ``RelaxParams`` and ``RelaxOut`` are shared; the ones below
differ from their 2D counterparts in the shapes of their arrays. The same Numba 0.61
rule holds: unpack a tuple's arrays before a ``prange`` loop that writes them.
"""
from __future__ import annotations

from collections import namedtuple

#: s (N, 3) fractional coordinates; pi, pj (C,) uint16 (RVEs of at most 65535 spheres); ft (C, 3) tangential forces, N;
#: npair (n_rve,) int64; h (n_rve, 3, 3) cells, m; T (n_rve,) temperatures
StateArrays3 = namedtuple("StateArrays3", "s pi pj ft npair h T")

#: poff, coff (n_rve + 1,) particle and pair-slot offsets; rad (N,) radii at T_ref;
#: invm, invI (N,) inverse mass and moment of inertia; solid_ref (n_rve,) solid volume
#: at T_ref; dt, skin (n_rve,) time step and Verlet skin
GrainTable3 = namedtuple("GrainTable3", "poff coff rad invm invI solid_ref dt skin")

#: per-RVE load: h_start (n_rve, 3, 3) start cells; w (n_rve, 3) rotation vector and
#: U (n_rve, 3, 3) right stretch of the increment F = R(w) U; a0, a1 (n_rve,) grain
#: length factors at the start and the end of the ramp; n_ramp (n_rve,) int64
LoadTable3 = namedtuple("LoadTable3", "h_start w U a0 a1 n_ramp")

#: per-worker scratch (first axis = worker): f, tq (nw, nmax, 3); disp, reach (nw, nmax);
#: ti, tj (nw, cmax) uint16; head (nw, bins), nxt (nw, nmax) int32;
#: mats (nw, 14, 3, 3); v, om (nw, nmax, 3) velocities and spins of the RVE being
#: relaxed (an ``apply`` starts at rest, so they need no per-RVE storage); pw (nw,
#: >= SPHERE_ROWS, tile) the per-pair rows of the force loop
#: (``integrate3d.compute_forces3``), which also hold the per-grain terms of the grain
#: sums and the rebuild's springs (``integrate3d.shared_rows``)
Workspace3 = namedtuple("Workspace3", "f tq disp reach ti tj head nxt mats v om pw")

#: homogenised outputs of :func:`dem_kernel.batch_kernels.homogenise_batch`, first axis
#: n_rve: stress (3, 3), tangent (3, 3, 3, 3), cond (3, 3), heatcap, fabric (3, 3),
#: porosity, void (void ratio), coord (coordination 2 N_c / N_p)
Outputs3 = namedtuple("Outputs3", "stress tangent cond heatcap fabric porosity void coord")
