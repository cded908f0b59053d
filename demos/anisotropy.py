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
# default uses the smaller beta because, at beta = 5e-5, the first step of RVE B (vertical
# ellipses) needs many Newton cuts, each with expensive ellipse contacts (minutes).

# +
from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np
from mpi4py import MPI

from fe2dem import Pressure, Roller, Scene, Temperature, cli, options, square_wave
from fe2dem.scene_options import TimeStepping
from fe2dem.io import Output
from fe2dem.progress import Progress
from fe2dem.resume import CaseCheckpoints, case_key, run_steps
from fe2dem.runs import RunFolder
from meshes import column

comm = MPI.COMM_WORLD
rank0 = comm.rank == 0


def say(*a):
    if rank0:
        print(*a, flush=True)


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
parser.add_argument("--cycles", type=cli.positive_int, default=None,
                    help="cycles, >= 1 (default 1; --paper: 20)")
parser.add_argument("--n", type=cli.positive_int, default=None,
                    help="cells per side, >= 1 (default 2; --paper: 8)")
parser.add_argument("--steps-per-phase", type=cli.positive_int, default=None,
                    help="steps per heating (cooling) phase, >= 1 (default 3; --paper: 10)")
parser.add_argument("--dt-hours", type=cli.positive_float, default=None,
                    help="time step [h], > 0 (default 10; --paper: 3); a phase lasts "
                         "steps-per-phase x dt")
parser.add_argument("--T-high", type=cli.finite_float, default=100.0,
                    help="heating temperature [°C] (default 100; negative: cooling)")
parser.add_argument("--conductivity", type=cli.positive_float, default=2.4,
                    help="target bulk conductivity [W/(m K)], > 0, for the eta calibration")
parser.add_argument("--skip-tol", type=cli.nonnegative_float, default=1e-5,
                    help="Gauss points whose strain and thermal strain increments are below "
                         "this reuse their committed response through the element-test "
                         "tangent instead of running DEM (DEMMaterial skip_tol; 0: never)")
options.add_newton(parser, stall_atol_rel=1e-2)
options.add_dem(parser, warm_start=False)
parser.add_argument("--verbose", action="store_true", help="one line per time step")
options.add_resume(parser, "a phase")
parser.add_argument("--out", default="output/anisotropy", help="output folder")
options.add_plots(parser)
args = parser.parse_args()
cli.install_error_handler(args)         # user errors in one line (--debug: tracebacks)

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
packings = {key: cli.load_packing(cli.find_packing(RVES[key])) for key in args.rves}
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


def gather(a):
    parts = comm.gather(np.asarray(a), root=0)
    return np.concatenate(parts) if rank0 else None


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
    t0 = time.perf_counter()
    n_steps = 2 * n_phase * cycles
    name = f"{key}_beta{beta:g}"
    checkpoints = CaseCheckpoints(out, name, case_key(args, rve=key, beta=beta), comm,
                                  resume=args.resume, every=checkpoint_every, say=say)
    done = checkpoints.result()                 # --resume: finished in an earlier run
    if done is not None:
        progress.done(n_steps)
        return done
    params = dem_kernel.DEMParams(mu=mu, c_s=800.0, beta=beta, eta=etas[key],
                                  relaxation=args.relaxation)
    scene = Scene(mesh, facet_tags,
                  lambda s: DEMMaterial(dem_kernel.RVEBatch.from_packing(
                      packings[key], s.n_points, params, storage=args.storage),
                      skip_tol=args.skip_tol, skip_tangent=tangents[key],
                      warm_start=args.warm_start, page_out_idle=args.storage is not None),
                  stepping=TimeStepping(dt=dt, verbose=rank0 and args.verbose),
                  thermal_bcs=thermal, mechanical_bcs=mechanical,
                  newton=options.newton_options(args, tangent=tangents[key],
                                                predictor=args.predictor,
                                                balance_initial_stress=True))
    where = observed_point(scene)
    th0 = orientations(scene, where)
    X = gather(scene.gauss_points())
    void0 = gather(scene.material.outputs()["void_ratio"])
    hist = {"t_h": [0.0], "NSR": [-scene.mean_normal_stress(column.RIGHT)],
            "corner": [scene.displacement_at(corner)[0].tolist()], "newton": [],
            "stalled": [], "th0": th0.tolist(), "cos2_cycle": [], "rotation_cycle": [],
            "void0": None if void0 is None else void0.tolist()}
    k0, hist = checkpoints.start(scene, hist)   # --resume: from the last checkpoint
    progress.done(k0)
    scene.output = Output(out / (f"aniso_{name}" + (f"_from_step{k0}" if k0 else "")),
                          scene.spaces)
    scene.output_every = n_phase
    scene.write()
    th0 = np.array(hist["th0"])
    void0 = None if hist["void0"] is None else np.array(hist["void0"])

    def record(sc, info):
        hist["t_h"].append(sc.t / 3600.0)
        hist["NSR"].append(-sc.mean_normal_stress(column.RIGHT))
        hist["corner"].append(sc.displacement_at(corner)[0].tolist())
        hist["newton"].append(info.newton.iterations)
        hist["stalled"].append(bool(info.newton.stalled))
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

# ## Post-processing: Figs. 18-21

# +
if rank0:
    wall = time.perf_counter() - wall_start
    summary = {"cells": n_side ** 2, "gauss_points": 4 * n_side ** 2, "cycles": cycles,
               "steps_per_phase": n_phase, "dt_s": dt, "ranks": comm.size,
               "wall_time_s": wall,
               "rves": {k: {"packing": RVES[k], "eta": etas[k], "KpG_x": tests[k].KpG_x,
                            "KpG_y": tests[k].KpG_y, "G": tests[k].G} for k in args.rves},
               "cases": [{k: v for k, v in r.items() if not k.startswith("_")} for r in results]}

    if args.plots:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        colour = {"A": "C0", "B": "C1", "C": "C2"}
        fig, ax = plt.subplots(1, 2, figsize=(11, 3.8))          # Fig. 19
        for r in results:
            h = r["_plot"]["hist"]
            ls = "-" if r["beta"] == betas[0] else "--"
            lab = f"RVE {r['rve']}, beta={r['beta']:g}"
            ax[0].plot(h["t_h"], np.array(h["NSR"]) / 1e3, ls, color=colour[r["rve"]], label=lab)
            ax[1].plot(h["t_h"], np.array(h["corner"])[:, 1] * 1e3, ls, color=colour[r["rve"]],
                       label=lab)
        ax[0].set_ylabel("NSR [kPa] (compression +)")
        ax[1].set_ylabel("top-right corner u_y [mm]")
        for a in ax:
            a.set_xlabel("t [h]")
            a.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(out / "aniso_nsr_corner.png", dpi=100)
        plt.close(fig)

        last = [r for r in results if r["beta"] == betas[-1]]        # Fig. 20
        fig, ax = plt.subplots(1, len(last), figsize=(3.8 * len(last), 3.5), squeeze=False)
        for a, r in zip(ax[0], last):
            p = r["_plot"]
            m = a.tricontourf(p["X"][:, 0], p["X"][:, 1], p["void1"] - p["void0"], levels=12)
            fig.colorbar(m, ax=a, label="change of void ratio")
            a.set_aspect("equal")
            a.set_title(f"RVE {r['rve']}: e after cycling - e0 (e0 = {p['void0'].mean():.4f})",
                        fontsize=8)
        fig.tight_layout()
        fig.savefig(out / "aniso_void_ratio.png", dpi=100)
        plt.close(fig)

        fig, ax = plt.subplots(1, len(last), figsize=(3.6 * len(last), 3.8), squeeze=False,
                               subplot_kw={"projection": "polar"})   # Figs. 18, 21
        bins = np.linspace(0, 2 * np.pi, 37)
        for a, r in zip(ax[0], last):
            p = r["_plot"]
            for th, lab, style in ((p["th0"], "initial", dict(alpha=0.35)),
                                   (p["th1"], "after cycling", dict(fill=False, edgecolor="k"))):
                both = np.concatenate([th, th + np.pi])           # axes have no direction
                cnt, _ = np.histogram(both, bins)
                a.bar(0.5 * (bins[1:] + bins[:-1]), cnt / cnt.sum(), width=bins[1] - bins[0],
                      label=lab, **style)
            a.set_title(f"RVE {r['rve']}: major-axis orientations", fontsize=9)
            a.set_yticklabels([])
        ax[0, 0].legend(fontsize=7, loc="lower left")
        fig.tight_layout()
        fig.savefig(out / "aniso_orientation.png", dpi=100)
        plt.close(fig)
    folder.write_summary(summary)   # last (after the pictures), atomic, "complete": true
    say(f"wrote {out}/summary.json, XDMF files{'' if not args.plots else ', aniso_*.png'}; "
        f"wall time {wall:.1f} s on {comm.size} rank(s)")
# -
