# # Thermal cycling of a granular column, with a DEM RVE at every Gauss point
#
# The column of Zhao, Zhao & Lai (2020), §4.1: a 1 m x 1 m granular column (8 x 8
# eight-node cells, 256 Gauss points) is heated on one side by a square wave, 100 °C for
# 10 steps of 3 h, then 0 °C for 10 steps, repeated; the other sides stay at 0 °C. Four
# cases: the top is either under a constant stress of 20 kPa (CS) or held by rollers (CV,
# constant volume; rollers on the other sides always), and the heat enters either on the
# right (R) or on the top (T): CSR, CST, CVR, CVT. The RVE is a random packing of disks
# (radii uniform in [2.5, 5] mm) consolidated at 20 kPa with friction mu = 0.5. The paper
# reports the normal stress averaged on the right boundary (NSR) and on the top (NST),
# which relax with the cycles, and the top-right corner displacement.
#
# This demo illustrates how to
#
# - calibrate the contact thermal resistance eta of the RVE to the bulk conductivity of
#   2.4 W/(m K) the paper aims at (docs/physics.md §1: the printed eta = 1.5e5 K/(W m) gives a
#   conductivity some 300 times lower),
# - drive the staggered scheme with a time-dependent (square wave) Dirichlet temperature,
# - measure boundary stresses with ``Scene.mean_normal_stress`` (consistent reactions)
#   and a point displacement with ``Scene.displacement_at``,
# - plot the paper's Figs. 14-17: NSR / NST against time, the CVR-CVT 1:1 plot, the
#   corner displacement and the displacement fields after cycling.
#
# Run it with ``python demos/granular_column.py`` (fast default: 4 x 4 cells, 2 cycles
# of 2 x 5 steps of 6 h, i.e. the paper's 30 h phases, beta = 1e-5) or ``--paper``
# (8 x 8 cells, 10 cycles of 2 x 10 steps of 3 h, beta = 1e-5 and 5e-5). Both use the
# shipped 400-disk RVE: 100-disk RVEs (``--packing disks_random_100_20kPa_mu05.h5``,
# generated on first use) respond too jerkily for Newton at mu = 0.5. ``--cases``,
# ``--cycles``, ``--beta``, ``--n`` and ``--material elastic`` change single choices.
# It runs the same under ``mpirun -n N``.
#
# Newton and the DEM noise floor: a frictional packing relaxed from rest lands on one of
# many neighbouring equilibria, so the RVE stress carries a noise of a few hundred Pa
# that no Newton iteration removes. Eq. 22 (relative to R0) cannot be met on the small
# increments late in a phase. The stall test ends a step at Newton's best iterate once
# ||R|| stops falling, if that is below 3 % of R0 (``--stall-tol``) or below 1 % of the
# internal force norm (``--stall-atol-rel``, about 200 N/m here: for the hold phases,
# where R0 is itself at the noise level); an iterate that is still improving is never
# cut short. A few RVEs near a critical state jump to another equilibrium under a small
# cooling (3 kPa of their 20 kPa in the paper's configuration), leaving a residual that
# neither iterations nor step cuts lower: the noise-floor test (``--noise-cut 0.5``)
# accepts the best iterate once halving the increment did not change its residual (if it
# is below ``--noise-cap`` times the internal force norm: 0.05, with ``--paper`` 0.2, where
# the 5 beta0 floors reach 0.06-0.2), and ``--stall-committed`` lets the next steps end at
# the committed state's own residual (docs/cases.md §3). Such an RVE, re-run from its
# commit at every Newton iterate, lands on one side of its threshold or the other:
# ``--jump-tol 0.02`` (default) lets an RVE
# whose stress jumped between two iterates by more than 2 % of its stress continue from
# that trial for the rest of the attempt, so Newton converges past it (fast default at 5
# beta0: 21 -> 8 iterations per step), while an iterate moves it by at most
# ``--jump-reach`` of its increment; a step that fails so is tried again without that
# bound (``--unbound-fallback``). The paper's CSR at 5 beta0 runs to the end; the other
# cases still stop at a collapse (docs/cases.md §3). ``--skip-tol`` keeps the RVEs
# that are barely loaded out of the DEM.

# +
from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

from fe2dem import (Pressure, Roller, Scene, Temperature, ThermoElastic, cli, demo, options,
                    square_wave)
from fe2dem.demo import comm, gather, rank0, say
from fe2dem.scene_options import TimeStepping
from fe2dem.progress import Progress
from fe2dem.resume import run_steps
from fe2dem.runs import RunFolder
from fe2dem.tangent import isotropic_mandel
from meshes import column
# -

# ## Problem definition
#
# Every value is checked before any work: a bad one ends in one line naming it and its
# valid range (``fe2dem.cli``).

# +
CASES = ("CSR", "CST", "CVR", "CVT")
GENERATED = "disks_random_100_20kPa_mu05.h5"    # not shipped: generated on first use
parser = cli.DemoParser(
    description="Granular column of Zhao, Zhao & Lai (2020) §4.1: square-wave heating of "
                "one side with DEM RVEs at the Gauss points; NSR, NST, corner displacement.")
parser.add_argument("--paper", action="store_true",
                    help="the paper's configuration: 8 x 8 cells, 400-disk RVEs, 10 cycles, "
                         "beta = 1e-5 and 5e-5")
parser.add_argument("--cases", nargs="+", choices=CASES, default=list(CASES),
                    help="CS/CV: constant stress / constant volume; R/T: heated on the "
                         "right / top (default: all four)")
parser.add_argument("--beta", type=cli.nonnegative_float, nargs="+", default=None,
                    help="thermal expansion of the grains [1/K], >= 0 with a thermal strain "
                         "|beta T-high| <= 0.05 (default 1e-5; --paper: 1e-5 5e-5)")
demo.add_cycling(parser, cycles=(2, 10), n=(4, 8), steps=(5, 10), dt_hours=(6, 3))
parser.add_argument("--material", choices=("dem", "elastic"), default="dem",
                    help="DEM RVEs (default) or an isotropic thermo-elastic stand-in")
parser.add_argument("--packing", default=None,
                    help="RVE packing file (default: disks_random_400_20kPa_mu05.h5; "
                         "disks_random_100_20kPa_mu05.h5 is generated if asked for)")
demo.add_tangent(parser)
options.add_newton(parser, stall_atol_rel=1e-2, stall_committed=True, noise_cut=0.5,
                   paper_noise_cap=options.PAPER_NOISE_CAP)
parser.add_argument("--ftol", type=cli.tolerance, default=1e-4,
                    help="DEM equilibrium tolerance (unbalanced-force ratio, in (0, 1)) of "
                         "the RVEs")
parser.add_argument("--out", default="output/granular_column", help="output folder")
options.add_dem(parser, warm_start=False,
                warm_start_why=": with friction 0.5 the iterates' path changes the CV case's "
                               "NSR rise by 12 %%")
options.add_rve_solver(parser)
options.add_jump_tol(parser, 0.02)
options.add_resume(parser, "a phase")
options.add_plots(parser)
args = options.parse(parser)                 # user errors in one line (--debug: tracebacks)

sigma0 = 20e3                                   # Pa, confining stress (compression +)
mu = 0.5
cycles = args.cycles or (10 if args.paper else 2)
betas = args.beta or ([1e-5, 5e-5] if args.paper else [1e-5])
n_cells_side = args.n or (8 if args.paper else 4)
dt = 3600.0 * (args.dt_hours or (3.0 if args.paper else 6.0))
n_phase = args.steps_per_phase or (10 if args.paper else 5)
checkpoint_every = n_phase if args.checkpoint_every is None else args.checkpoint_every
cli.check_thermal_strain(parser, "--beta", betas, args.T_high, f"T-high = {args.T_high:g} °C")
if args.material == "dem":                      # the RVE packing: found and readable
    import dem_kernel
    name = args.packing or "disks_random_400_20kPa_mu05.h5"
    generate = (name == GENERATED and not Path(name).is_file()
                and not Path(dem_kernel.packing_path(name)).is_file())
    if not generate:
        path, packing = demo.packing(name)
elif args.packing:
    parser.error("--packing needs --material dem")
folder = RunFolder(args.out, args, comm, demo="granular_column",  # checked, locked
                   keep_results=args.resume)
out = folder.path
comm.barrier()
wall_start = time.perf_counter()
# -

# ## The RVE: packing, conductivity calibration and element tests
#
# k_ij of Eq. 13 (rebuilt, docs/physics.md §1) is proportional to 1/eta, so one evaluation
# gives the eta of the target conductivity. The element tests (uniaxial strain 1e-4)
# give the isotropic K and G used as the Newton tangent: the affine stiffness of
# Eq. 18 is several times stiffer than the relaxed response of a random packing.

# +
if args.material == "dem":
    import dem_kernel
    from dem_kernel.element_test import element_test
    from fe2dem.dem_material import DEMMaterial

    if generate:
        path = out / name                       # not shipped: generate it once
        if rank0 and not path.exists():
            say(f"generating {name} (100 disks, mu_prep = 0.5, 20 kPa) ...")
            pk = dem_kernel.random_disk_packing(n=100, r_min=2.5e-3, r_max=5e-3, stress=sigma0,
                                                mu_prep=mu, seed=105)
            pk.meta["mu_test"] = mu
            pk.save(str(path))
        comm.barrier()
        packing = cli.load_packing(path)
    base = dem_kernel.DEMParams(mu=mu, c_s=800.0)
    k_uncal = 0.5 * np.trace(dem_kernel.RVEBatch.from_packing(packing, 1, base)
                             .committed_response().conductivity[0])
    eta = dem_kernel.calibrate_eta(packing, args.conductivity, base)
    say(f"RVE {path.name}: {packing.n} disks, mu = {mu}, void ratio {packing.void_ratio():.3f}; "
        f"bulk conductivity at eta = {base.eta:.3g} K/(W m): {k_uncal:.3g} W/(m K); "
        f"calibrated eta = {eta:.4g} K/(W m) for {args.conductivity} W/(m K)")
    test = element_test(packing, dem_kernel.DEMParams(mu=mu), strain=1e-4)
    say(f"element tests at strain 1e-4: K = {test.K:.4g} Pa, G = {test.G:.4g} Pa, "
        f"nu = {test.nu:.3f}, E = {test.E:.4g} Pa")


def make_material(beta):
    if args.material == "dem":
        params = dem_kernel.DEMParams(mu=mu, c_s=800.0, beta=beta, eta=eta, ftol=args.ftol,
                                      relaxation=args.relaxation, solver=args.rve_solver)
        tangent, rve_tangent = demo.tangents(args.tangent, isotropic_mandel(test.K, test.G),
                                              packing, params)
        return (lambda s: DEMMaterial(dem_kernel.RVEBatch.from_packing(
                    packing, s.n_points, params, storage=args.storage),
                    skip_tol=args.skip_tol, skip_tangent=isotropic_mandel(test.K, test.G),
                    warm_start=args.warm_start, jump_tol=args.jump_tol,
                    jump_reach=args.jump_reach,
                    page_out_idle=args.storage is not None,
                    balance=args.balance,
                    tangent=rve_tangent)), tangent
    return ThermoElastic(2.5e6, 0.6, beta, conductivity=args.conductivity,
                         heat_capacity=1.68e6, initial_stress=-sigma0), "material"
# -

# ## Mesh, boundary conditions and the square wave
#
# Facet tags LEFT, RIGHT, BOTTOM, TOP. Rollers on the left, right and bottom; the top
# carries the 20 kPa pressure (CS) or a roller (CV). The heated side follows the square
# wave (closed at the end of each phase, so the 10th step of a phase still heats); the
# three other sides stay at 0 °C.

# +
mesh, _, facet_tags = column.build(n_cells_side, comm=comm)
SIDES = {"L": column.LEFT, "R": column.RIGHT, "B": column.BOTTOM, "T": column.TOP}
MEASURED = {"NSR": column.RIGHT, "NST": column.TOP}   # normal stresses right and top
wave = square_wave(n_phase * dt, n_phase * dt, args.T_high)
corner = np.array([[1.0, 1.0]])


def boundary_conditions(case):
    heated = SIDES[case[2]]
    thermal = [Temperature(heated, wave)] + [Temperature(t, 0.0) for t in SIDES.values()
                                             if t != heated]
    mech = [Roller(column.LEFT, 0), Roller(column.RIGHT, 0), Roller(column.BOTTOM, 1)]
    mech.append(Pressure(column.TOP, sigma0) if case[:2] == "CS" else Roller(column.TOP, 1))
    return thermal, mech
# -

# ## Cycling one case
#
# Each step is the staggered scheme of §2.3.3: conductivity and heat capacity from the
# committed RVEs, a backward Euler heat step, the Gauss-point temperatures, Newton on
# the mechanics (every iteration re-applies the whole increment to the committed RVEs),
# commit. After each step the boundary stresses (compression positive, as in the paper)
# and the corner displacement are recorded.

# +
def run_case(case: str, beta: float) -> dict:
    t0 = time.perf_counter()
    n_steps = 2 * n_phase * cycles
    name = f"{case}_beta{beta:g}"
    checkpoints, done = demo.open_case(out, name, args, checkpoint_every, progress, n_steps,
                                       case=case, beta=beta)
    if done is not None:                        # --resume: finished in an earlier run
        return done
    thermal, mech = boundary_conditions(case)
    material, tangent = make_material(beta)
    scene = Scene(mesh, facet_tags, material, thermal_bcs=thermal, mechanical_bcs=mech,
                  stepping=TimeStepping(dt=dt, verbose=rank0 and args.verbose),
                  newton=options.newton_options(args, tangent=tangent, predictor=args.predictor,
                                                balance_initial_stress=True))
    X = gather(scene.gauss_points())
    void0 = gather(scene.material.outputs().get("void_ratio", np.zeros(scene.spaces.n_points)))
    hist = {**demo.boundary_history(scene, MEASURED, corner),
            "void0": None if void0 is None else void0.tolist()}
    hist = demo.start_case(scene, checkpoints, hist, progress,   # --resume: from the
                           out / f"column_{name}", n_phase)          # last checkpoint
    void0 = None if hist["void0"] is None else np.array(hist["void0"])

    def record(sc, info):
        demo.record_boundary(hist, sc, info, MEASURED, corner)

    run_steps(scene, n_steps, hist, record, checkpoints, progress, name)
    scene.close()
    U = gather(scene.spaces.evaluate(scene.u))
    void = gather(scene.material.outputs().get("void_ratio", np.zeros(scene.spaces.n_points)))
    if not rank0:
        checkpoints.finish({})
        return {}
    nsr, nst = np.array(hist["NSR"]), np.array(hist["NST"])
    c = np.array(hist["corner"])
    per = 2 * n_phase
    last = slice(len(nsr) - per - 1, len(nsr))                  # last cycle, both ends
    heated_on_right = case[2] == "R"
    ns_heated = nsr if heated_on_right else nst
    res = {
        "case": case, "beta": beta, "wall_s": time.perf_counter() - t0,
        "steps": len(hist["newton"]), "newton_iterations_total": int(sum(hist["newton"])),
        "newton_iterations_max": int(max(hist["newton"])),
        "newton_iterations_mean": float(np.mean(hist["newton"])),
        # steps accepted by the stall test at the DEM noise floor instead of Eq. 22
        "newton_stalled_steps": int(sum(hist["stalled"])),
        # ... of which accepted by the noise-floor test (RVEs that jumped), and its largest ||R||
        "newton_noise_floor_steps": int(np.count_nonzero(hist["noise_floor"])),
        "newton_noise_floor_max": float(max(hist["noise_floor"], default=0.0)),
        # steps that failed with the jump_reach bound and passed without it
        "newton_unbounded_steps": int(sum(hist.get("unbounded", []))),
        "NSR_initial_Pa": float(nsr[0]), "NST_initial_Pa": float(nst[0]),
        # rise of the boundary stresses during the first heating phase
        "NSR_rise_first_heating_Pa": float(nsr[n_phase] - nsr[0]),
        "NST_rise_first_heating_Pa": float(nst[n_phase] - nst[0]),
        "NSR_peak_first_cycle_Pa": float(nsr[:per + 1].max()),
        "NSR_peak_last_cycle_Pa": float(nsr[last].max()),
        "NSR_end_Pa": float(nsr[-1]), "NST_end_Pa": float(nst[-1]),
        "heated_side_peak_first_cycle_Pa": float(ns_heated[:per + 1].max()),
        "heated_side_peak_last_cycle_Pa": float(ns_heated[last].max()),
        "corner_ux_end_m": float(c[-1, 0]), "corner_uy_end_m": float(c[-1, 1]),
        "corner_uy_swing_last_cycle_m": float(np.ptp(c[last, 1])),
        "corner_ux_swing_last_cycle_m": float(np.ptp(c[last, 0])),
        # ratcheting: the corner at the end of every cycle (back at 0 °C)
        "corner_uy_end_of_cycle_m": [float(c[per * (k + 1), 1]) for k in range(cycles)],
        "void_ratio_mean_initial": float(void0.mean()),
        "void_ratio_mean_end": float(void.mean()),
    }
    res["_plot"] = dict(hist=hist, X=X, U=U, void=void)
    say(f"{case}, beta = {beta:g}: {res['steps']} steps, Newton its {res['newton_iterations_total']}"
        f" (max {res['newton_iterations_max']}), NSR {nsr[0] / 1e3:.2f} -> peak "
        f"{res['NSR_peak_first_cycle_Pa'] / 1e3:.2f} (1st cycle), {res['NSR_peak_last_cycle_Pa'] / 1e3:.2f}"
        f" kPa (last), end {nsr[-1] / 1e3:.2f} kPa; NST end {nst[-1] / 1e3:.2f} kPa; corner "
        f"u = ({c[-1, 0] * 1e3:.3f}, {c[-1, 1] * 1e3:.3f}) mm, u_y swing "
        f"{res['corner_uy_swing_last_cycle_m'] * 1e3:.3f} mm; void ratio {void0.mean():.4f} -> "
        f"{void.mean():.4f}; {res['wall_s']:.1f} s")
    checkpoints.finish(res)
    return res


progress = Progress(len(betas) * len(args.cases) * 2 * n_phase * cycles, comm)
results = []
for beta in betas:
    for case in args.cases:
        results.append(run_case(case, beta))
# -

# ## Post-processing: the paper's checks, summary and pictures
#
# - CV gives a higher NSR plateau than CS (the top cannot rise to relieve the stress),
# - heating on the right raises NSR more than heating on top,
# - CVR and CVT are rotations of each other: NSR of one against NST of the other lies on
#   the 1:1 line (for an isotropic RVE),
# - the corner displacement swings more in CSR than in CST (paper: about 2.5 times).
#
# The pictures (Figs. 14-17): ``--plots``, or later ``python -m fe2dem.plots OUT``.

# +
if rank0:
    wall = time.perf_counter() - wall_start
    by = {(r["case"], r["beta"]): r for r in results}
    checks = {}
    for beta in betas:
        b = f"{beta:g}"
        g = lambda c, k: by[(c, beta)][k] if (c, beta) in by else None
        if g("CSR", "NSR_rise_first_heating_Pa") is not None and g("CST", "NSR_rise_first_heating_Pa") is not None:
            checks[f"NSR_rise_R_over_T_CS_beta{b}"] = (g("CSR", "NSR_rise_first_heating_Pa")
                                                      / g("CST", "NSR_rise_first_heating_Pa"))
            if g("CST", "corner_uy_swing_last_cycle_m"):
                checks[f"corner_swing_CSR_over_CST_beta{b}"] = (
                    g("CSR", "corner_uy_swing_last_cycle_m") / g("CST", "corner_uy_swing_last_cycle_m"))
        if g("CVR", "NSR_rise_first_heating_Pa") is not None and g("CVT", "NSR_rise_first_heating_Pa") is not None:
            checks[f"NSR_rise_R_over_T_CV_beta{b}"] = (g("CVR", "NSR_rise_first_heating_Pa")
                                                      / g("CVT", "NSR_rise_first_heating_Pa"))
            a = np.array(by[("CVR", beta)]["_plot"]["hist"]["NSR"])
            c = np.array(by[("CVT", beta)]["_plot"]["hist"]["NST"])
            checks[f"CVR_NSR_vs_CVT_NST_max_rel_diff_beta{b}"] = float(
                np.abs(a - c).max() / np.abs(a - a[0]).max())
        if g("CVR", "NSR_peak_first_cycle_Pa") is not None and g("CSR", "NSR_peak_first_cycle_Pa") is not None:
            checks[f"NSR_peak_CVR_over_CSR_beta{b}"] = (g("CVR", "NSR_peak_first_cycle_Pa")
                                                       / g("CSR", "NSR_peak_first_cycle_Pa"))
    for k, v in checks.items():
        say(f"{k}: {v:.3f}")
    summary = {"material": args.material, "cells": n_cells_side ** 2,
               "gauss_points": 4 * n_cells_side ** 2, "cycles": cycles,
               "steps_per_phase": n_phase, "dt_s": dt, "ranks": comm.size,
               "wall_time_s": wall, "checks": checks,
               "cases": demo.public(results)}
    if args.material == "dem":
        summary["rve"] = {"packing": path.name, "grains": int(packing.n), "mu": mu,
                          "eta_calibrated": eta, "conductivity_at_eta_1.5e5": float(k_uncal),
                          "element_test_1e-4": {"K": test.K, "G": test.G, "nu": test.nu,
                                                "E": test.E}}

    demo.finish(folder, "granular_column", summary, results, args.plots)  # fe2dem.plots
    say(f"wrote {out}/summary.json, XDMF files"
        f"{'' if not args.plots else ', column_*.png'}; wall time {wall:.1f} s on "
        f"{comm.size} rank(s)")
# -
