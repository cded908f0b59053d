# # Inherent anisotropy under thermal cycling: columns of elongated grains
#
# The second column study of Zhao, Zhao & Lai (2020), §4.2: the column of §4.1 in the
# CSR setting (20 kPa on top, rollers elsewhere, square-wave heating 0/100 °C of the
# right side) with RVEs of 400 ellipses (aspect ratio 1.5, major semi-axes uniform in
# [2.5, 5] mm, friction 0.5, consolidated at 20 kPa with rotations locked up to 10 kPa).
# Three RVE types: A (major axes horizontal), B (vertical) and C (random). The paper
# compares the normal stress on the right boundary (NSR) and the corner displacement
# (Fig. 19), the void ratio fields (Fig. 20) and the particle orientations (Figs. 18, 21).
#
# This demo illustrates how to
#
# - use anisotropic RVEs: an orthotropic Newton tangent from element tests along x and y,
# - read micro-structure outputs of the RVEs at the Gauss points (``void_ratio``),
# - take one Gauss point's RVE out of the batch (``batch.to_packing(r)``) and plot the
#   orientation distribution of its grains (a rose histogram) before and after cycling.
#
# Run it with ``python demos/anisotropy.py`` (fast default: 2 x 2 cells, 1 cycle of
# 2 x 3 steps of 10 h, beta = 1e-5) or ``--paper`` (8 x 8 cells, 20 cycles of 2 x 10
# steps of 3 h, beta = 5e-5 and 1e-4). It runs the same under ``mpirun -n N``. The fast
# default uses the smaller beta. At beta = 5e-5 the first step of RVE B (vertical
# ellipses) failed after six Newton cuts (avalanching RVEs) until ``--jump-tol 0.02``
# (default: an RVE whose stress jumps between two Newton iterates continues from that
# trial; docs/cases.md §3); it now takes 10 iterations per step.

# +
from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np
from mpi4py import MPI

from fe2dem import Pressure, Roller, Scene, Temperature, cli, demo, options, square_wave
from fe2dem.demo import comm, gather, rank0, say
from fe2dem.scene_options import TimeStepping
from fe2dem.progress import Progress
from fe2dem.resume import run_steps
from fe2dem.runs import RunFolder
from meshes import column
# -

# ## Problem definition
#
# Every value is checked before any work: a bad one ends in one line naming it and its
# valid range (``fe2dem.cli``).

# +
RVES = {"A": "ellipses_horizontal_400_20kPa.h5", "B": "ellipses_vertical_400_20kPa.h5",
        "C": "ellipses_random_400_20kPa.h5"}
parser = cli.DemoParser(
    description="Anisotropy study of Zhao, Zhao & Lai (2020) §4.2: CSR column with "
                "ellipse RVEs A (horizontal), B (vertical), C (random).")
parser.add_argument("--paper", action="store_true",
                    help="8 x 8 cells, 20 cycles of 2 x 10 steps of 3 h, beta = 5e-5 and 1e-4")
parser.add_argument("--rves", nargs="+", choices=tuple(RVES), default=list(RVES),
                    help="RVE types (default: A B C)")
parser.add_argument("--beta", type=cli.nonnegative_float, nargs="+", default=None,
                    help="thermal expansion [1/K], >= 0 with a thermal strain |beta T-high| "
                         "<= 0.05 (default 1e-5; --paper: 5e-5 1e-4)")
demo.add_cycling(parser, cycles=(1, 20), n=(2, 8), steps=(3, 10), dt_hours=(10, 3))
options.add_newton(parser, stall_atol_rel=1e-2, stall_committed=True, noise_cut=0.5,
                   paper_noise_cap=options.PAPER_NOISE_CAP)
options.add_dem(parser, warm_start=False)
options.add_jump_tol(parser, 0.02)
options.add_resume(parser, "a phase")
parser.add_argument("--out", default="output/anisotropy", help="output folder")
options.add_plots(parser)
args = options.parse(parser)         # user errors in one line (--debug: tracebacks)

import dem_kernel
from dem_kernel.element_test import element_test
from fe2dem.dem_material import DEMMaterial

sigma0, mu = 20e3, 0.5
cycles = args.cycles or (20 if args.paper else 1)
betas = args.beta or ([5e-5, 1e-4] if args.paper else [1e-5])
n_side = args.n or (8 if args.paper else 2)
n_phase = args.steps_per_phase or (10 if args.paper else 3)
dt = 3600.0 * (args.dt_hours or (3.0 if args.paper else 10.0))
checkpoint_every = n_phase if args.checkpoint_every is None else args.checkpoint_every
cli.check_thermal_strain(parser, "--beta", betas, args.T_high, f"T-high = {args.T_high:g} °C")
packings = {key: demo.packing(RVES[key])[1] for key in args.rves}
folder = RunFolder(args.out, args, comm, demo="anisotropy",  # checked, locked
                   keep_results=args.resume)
out = folder.path
wall_start = time.perf_counter()
# -

# ## The RVEs
#
# For each type: eta calibrated to 2.4 W/(m K) and element tests along x and y. The
# Newton tangent is the orthotropic matrix they give,
# ``[[dσxx/dεxx, dσxx/dεyy, 0], [dσyy/dεxx, dσyy/dεyy, 0], [0, 0, 2G]]`` (Mandel),
# symmetrised: horizontal ellipses are about twice as stiff along x as along y.

# +
etas, tangents, tests = {}, {}, {}
for key in args.rves:
    pk = packings[key]
    base = dem_kernel.DEMParams(mu=mu, c_s=800.0)
    etas[key] = dem_kernel.calibrate_eta(pk, args.conductivity, base)
    t = element_test(pk, dem_kernel.DEMParams(mu=mu), strain=1e-4)
    D = np.array([[t.KpG_x, t.KmG_y, 0.0], [t.KmG_x, t.KpG_y, 0.0], [0.0, 0.0, 2 * t.G]])
    tangents[key] = 0.5 * (D + D.T)
    tests[key] = t
    say(f"RVE {key} ({RVES[key]}): {pk.n} ellipses, void ratio {pk.void_ratio():.3f}, "
        f"eta = {etas[key]:.4g} K/(W m); element tests: dσxx/dεxx = {t.KpG_x:.3g} Pa, "
        f"dσyy/dεyy = {t.KpG_y:.3g} Pa, G = {t.G:.3g} Pa")
# -

# ## Mesh, boundary conditions, the observed Gauss point

# +
mesh, _, facet_tags = column.build(n_side, comm=comm)
wave = square_wave(n_phase * dt, n_phase * dt, args.T_high)
thermal = [Temperature(column.RIGHT, wave)] + [
    Temperature(t, 0.0) for t in (column.LEFT, column.BOTTOM, column.TOP)]
mechanical = [Roller(column.LEFT, 0), Roller(column.RIGHT, 0), Roller(column.BOTTOM, 1),
              Pressure(column.TOP, sigma0)]
corner = np.array([[1.0, 1.0]])
MEASURED = {"NSR": column.RIGHT}                # the normal stress on the heated side


def observed_point(scene, target=(1.0, 0.5)):
    """(rank, local index) of the Gauss point nearest ``target`` (the heated side)."""
    X = scene.gauss_points()
    d = np.hypot(X[:, 0] - target[0], X[:, 1] - target[1])
    i = int(np.argmin(d)) if len(d) else -1
    best = comm.allreduce((float(d[i]) if len(d) else np.inf, comm.rank), op=MPI.MIN)
    return best[1], i


def orientations(scene, where):
    """Major-axis angles in [0, pi) of the grains of the observed RVE (on rank 0)."""
    rank, i = where
    th = None
    if comm.rank == rank:
        th = np.mod(scene.material.batch.to_packing(i).orientation, np.pi)
    return comm.bcast(th, root=rank)
# -

# ## Cycling one RVE type

# +
def run(key: str, beta: float) -> dict:
    name, n_steps, t0 = f"{key}_beta{beta:g}", 2 * n_phase * cycles, time.perf_counter()
    checkpoints, done = demo.open_case(out, name, args, checkpoint_every, progress, n_steps,
                                       rve=key, beta=beta)
    if done is not None:                        # --resume: finished in an earlier run
        return done
    params = dem_kernel.DEMParams(mu=mu, c_s=800.0, beta=beta, eta=etas[key],
                                  relaxation=args.relaxation)
    scene = Scene(mesh, facet_tags,
                  lambda s: DEMMaterial(dem_kernel.RVEBatch.from_packing(
                      packings[key], s.n_points, params, storage=args.storage),
                      skip_tol=args.skip_tol, skip_tangent=tangents[key],
                      warm_start=args.warm_start, jump_tol=args.jump_tol,
                      jump_reach=args.jump_reach,
                      page_out_idle=args.storage is not None,
                      balance=args.balance),
                  stepping=TimeStepping(dt=dt, verbose=rank0 and args.verbose),
                  thermal_bcs=thermal, mechanical_bcs=mechanical,
                  newton=options.newton_options(args, tangent=tangents[key],
                                                predictor=args.predictor,
                                                balance_initial_stress=True))
    where = observed_point(scene)
    th0 = orientations(scene, where)
    X = gather(scene.gauss_points())
    void0 = gather(scene.material.outputs()["void_ratio"])
    hist = {**demo.boundary_history(scene, MEASURED, corner),
            "th0": th0.tolist(), "cos2_cycle": [], "rotation_cycle": [],
            "void0": None if void0 is None else void0.tolist()}
    hist = demo.start_case(scene, checkpoints, hist, progress,   # --resume: from the
                           out / f"aniso_{name}", n_phase)          # last checkpoint
    th0 = np.array(hist["th0"])
    void0 = None if hist["void0"] is None else np.array(hist["void0"])

    def record(sc, info):
        demo.record_boundary(hist, sc, info, MEASURED, corner)
        if len(hist["newton"]) % (2 * n_phase) == 0:     # end of a cycle: the fabric
            th = orientations(sc, where)
            hist["cos2_cycle"].append(float(np.mean(np.cos(2 * th))))
            turn = np.angle(np.exp(1j * (th - th0)))       # grain rotation, (-pi, pi]
            hist["rotation_cycle"].append(float(np.mean(np.abs(turn))))

    run_steps(scene, n_steps, hist, record, checkpoints, progress, name)
    scene.close()
    th1 = orientations(scene, where)
    void1 = gather(scene.material.outputs()["void_ratio"])
    if not rank0:
        checkpoints.finish({})
        return {}
    nsr, c = np.array(hist["NSR"]), np.array(hist["corner"])
    mean_cos2 = lambda th: float(np.mean(np.cos(2 * th)))    # +1: all horizontal, -1: vertical
    res = {"rve": key, "beta": beta, "wall_s": time.perf_counter() - t0,
           "newton_iterations_total": int(sum(hist["newton"])),
           "newton_iterations_mean": float(np.mean(hist["newton"])),
           # steps accepted by the stall test at the DEM noise floor instead of Eq. 22
           "newton_stalled_steps": int(sum(hist["stalled"])),
           # steps that failed with the jump_reach bound and passed without it
           "newton_unbounded_steps": int(sum(hist.get("unbounded", []))),
           "NSR_initial_Pa": float(nsr[0]), "NSR_peak_Pa": float(nsr.max()),
           "NSR_rise_first_heating_Pa": float(nsr[n_phase] - nsr[0]),
           "NSR_end_Pa": float(nsr[-1]),
           "corner_uy_end_m": float(c[-1, 1]), "corner_uy_swing_m": float(np.ptp(c[:, 1])),
           "void_ratio_mean_initial": float(void0.mean()),
           "void_ratio_mean_end": float(void1.mean()),
           "orientation_mean_cos2theta_initial": mean_cos2(th0),
           "orientation_mean_cos2theta_end": mean_cos2(th1),
           # fabric of the observed RVE at the end of every cycle: <cos 2θ> of the major
           # axes and the mean |rotation| of its grains since the start
           "orientation_mean_cos2theta_cycle": hist["cos2_cycle"],
           "grain_rotation_mean_abs_cycle_rad": hist["rotation_cycle"]}
    say(f"RVE {key}, beta = {beta:g}: NSR {nsr[0] / 1e3:.2f} -> peak {nsr.max() / 1e3:.2f} -> end "
        f"{nsr[-1] / 1e3:.2f} kPa, corner u_y end {c[-1, 1] * 1e3:.3f} mm (swing "
        f"{res['corner_uy_swing_m'] * 1e3:.3f} mm), void ratio {void0.mean():.4f} -> "
        f"{void1.mean():.4f}, <cos 2θ> {res['orientation_mean_cos2theta_initial']:.3f} -> "
        f"{res['orientation_mean_cos2theta_end']:.3f}, Newton its "
        f"{res['newton_iterations_total']}; {res['wall_s']:.1f} s")
    res["_plot"] = dict(hist=hist, X=X, void0=void0, void1=void1, th0=th0, th1=th1)
    checkpoints.finish(res)
    return res


progress = Progress(len(betas) * len(args.rves) * 2 * n_phase * cycles, comm)
results = [run(key, beta) for beta in betas for key in args.rves]
# -

# ## Post-processing: summary; Figs. 18-21 with ``--plots`` (or ``python -m fe2dem.plots OUT``)

# +
if rank0:
    wall = time.perf_counter() - wall_start
    summary = {"cells": n_side ** 2, "gauss_points": 4 * n_side ** 2, "cycles": cycles,
               "steps_per_phase": n_phase, "dt_s": dt, "ranks": comm.size,
               "wall_time_s": wall,
               "rves": {k: {"packing": RVES[k], "eta": etas[k], "KpG_x": tests[k].KpG_x,
                            "KpG_y": tests[k].KpG_y, "G": tests[k].G} for k in args.rves},
               "cases": demo.public(results)}

    demo.finish(folder, "anisotropy", summary, results, args.plots)  # fe2dem.plots
    say(f"wrote {out}/summary.json, XDMF files{'' if not args.plots else ', aniso_*.png'}; "
        f"wall time {wall:.1f} s on {comm.size} rank(s)")
# -
