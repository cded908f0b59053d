# # Thermally induced stress in a thick-walled hollow disk, with a DEM RVE at every Gauss point
#
# The benchmark of §3.2 of Zhao, Zhao & Lai (2020): a granular disk, inner radius
# r0 = 0.5 m, outer radius r1 = 5 m, confined by a pressure sigma0 = 20 kPa on both
# surfaces, is heated to T0 on its inner surface and kept at 0 °C on its outer one. At
# steady state the temperature follows Eq. 28 and the stress Eq. 29, where E is the
# Young's modulus of the granular assembly measured by an element test on its RVE.
#
# This demo illustrates how to
#
# - build the paper's mesh (structured, radially graded quadrilaterals, serendipity
#   degree-2 fields, 2x2 Gauss points per cell) with gmsh,
# - put a periodic DEM RVE (a packing of disks consolidated at sigma0) at every Gauss
#   point and measure its elastic constants with element tests,
# - run the paper's staggered scheme (§2.3.3): heat solve with the RVEs' conductivity,
#   temperatures to the Gauss points, Newton loop on the mechanics with the DEM
#   stiffness (Eq. 18) as tangent, commit,
# - compare with Eqs. 28-30 and write XDMF (ParaView), PNG pictures and a summary.
#
# Run it with ``python demos/hollow_disk.py`` (fast default: 64 cells, 256 RVEs of 100
# disks), ``--paper`` (400 cells, 1600 RVEs of 400 disks, T0 = 10, 25, 50 °C) or
# ``--material elastic`` (the analytical thermo-elastic law instead of DEM). It runs
# the same under ``mpirun -n N``.

# +
from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np
import ufl
from mpi4py import MPI

from fe2dem import Pressure, Scene, Temperature, ThermoElastic, cli, options
from fe2dem import analytical as an
from fe2dem.balance import imbalance
from fe2dem.demo import comm, gather, rank0, say, total
from fe2dem import demo
from fe2dem.scene_options import HeatOptions, TimeStepping
from fe2dem.spaces import Spaces
from fe2dem.runs import RunFolder
from fe2dem.strict_json import ratio
from fe2dem.tangent import isotropic_mandel
from meshes import hollow_disk

r0, r1, sigma0 = 0.5, 5.0, 20e3        # m, m, Pa (confining pressure on both surfaces)
beta = 1e-4                             # linear thermal expansion of the grains [1/K]
# -

# ## Step 0: the RVE and its elastic constants
#
# One packing (disks, radii uniform in [2.5, 5] mm, consolidated isotropically to
# 20 kPa) is copied to every Gauss point. Eq. 29 needs the Young's modulus of the
# assembly: as in the paper's Fig. 8, uniaxial-strain element tests give
# ``K + G = dσ11/dε11`` and ``K − G = dσ22/dε11``, then ``ν = (K−G)/(K+G)`` and
# ``E = 2K(1−ν)``. With the elastic material the paper's values (E = 8.8 MPa,
# ν = 0.372) are used and no DEM is run at all.
#
# A granular packing is not linear: its E halves between 1e-4 and 1e-3 strain. Eq. 29
# is therefore compared with the secant E measured at the strain level of the case
# (β T0 / 4 by default, compression and extension averaged), while Newton gets the
# small-strain constants as an isotropic tangent (``--tangent element``). The DEM's own
# Eq. 18 stiffness (``--tangent material``) is affine: for a disordered packing it is
# several times too stiff in shear and Newton then converges slowly.

# +
def element_tests(T0: float):
    """(E, nu) of Eq. 29 (secant, at the case's strain level) and (K, G) of the Newton
    tangent (at 1e-4), from DEM element tests."""
    from dem_kernel.element_test import element_test
    small = element_test(packing, params, strain=1e-4)          # for the Newton tangent
    strain = args.element_strain or 0.25 * beta * abs(T0) or 1e-4
    c = element_test(packing, params, strain=strain, symmetric=True)  # secant, for Eq. 29
    for s, k in ((1e-4, small), (strain, c)):
        say(f"element tests at strain {s:.2e}: K = {k.K:.4g} Pa, G = {k.G:.4g} Pa, "
            f"nu = {k.nu:.3f}, E = {k.E:.4g} Pa (x/y anisotropy {100 * k.anisotropy():.1f} %)")
    return c.E, c.nu, small.K, small.G


def dem_rves(K: float, G: float):
    """The DEM path: a factory of one RVE per Gauss point, and the Newton tangent."""
    import dem_kernel
    from fe2dem.dem_material import DEMMaterial
    tangent, rve_tangent = demo.tangents(args.tangent, isotropic_mandel(K, G), packing, params)

    def factory(spaces):
        return DEMMaterial(dem_kernel.RVEBatch.from_packing(packing, spaces.n_points,
                                                            params, storage=args.storage),
                           warm_start=args.warm_start, page_out_idle=args.storage is not None,
                           balance=args.balance,
                           tangent=rve_tangent)
    return factory, tangent


def elastic_law(E: float, nu: float):
    """The elastic path: the isotropic thermo-elastic law and its exact tangent."""
    tangent = "material" if args.tangent in ("element", "relaxed") else args.tangent
    return ThermoElastic(E, nu, beta, conductivity=2.4, heat_capacity=2.12e6,
                         initial_stress=-sigma0), tangent
# -

# ## Steps 1-7 of §2.3.3 for one inner temperature
#
# Structured quadrilaterals graded radially (finest at r0), curved on the circles; facet
# tags INNER (r = r0), OUTER (r = r1). The pressure acts on both surfaces; the initial
# stress of the consolidated RVEs balances it, so the first residual is small.
#
# The scene does, for its single steady step: (1) conductivity and heat capacity from
# the RVEs, (2-4) the steady heat solve (Eq. 20a) and the temperatures at the Gauss
# points, (5-7) the Newton loop on Eq. 20b — the first iterate is predicted through the
# tangent (no DEM), then every iteration hands each RVE the whole displacement-gradient
# increment and its temperature; the RVE relaxes to equilibrium (FIRE) from its previous
# trial (``--warm-start``; ``--no-warm-start``: from its committed state) and returns
# stress and tangent — until Eq. 22 holds, then commits. The stress of an RVE is not a
# smooth function of its strain at the level of its grain rearrangements, so the residual
# can stall a little above Eq. 22's 1 %: ``--stall-tol`` then accepts Newton's best
# iterate, or with ``--warm-start`` its last one if that passes too (a continued trial
# cannot be gone back to), and the summary says so.

# +
def solve(material, tangent, T0: float):
    """One steady step of the staggered scheme; returns the scene, its StepInfo and the
    initial (consolidation) stress."""
    spaces = Spaces(mesh, "S" if args.element == "S2" else "Lagrange", int(args.element[1]))
    scene = Scene(spaces, facet_tags, material, heat_options=HeatOptions(mode="steady"),
                  thermal_bcs=[Temperature(hollow_disk.INNER, T0),
                               Temperature(hollow_disk.OUTER, 0.0)],
                  mechanical_bcs=[Pressure(hollow_disk.INNER, sigma0),
                                  Pressure(hollow_disk.OUTER, sigma0)],
                  newton=options.newton_options(args, tangent=tangent, predictor=args.predictor,
                                                balance_initial_stress=True),
                  output=str(out / f"hollow_disk_T{T0:g}"),
                  stepping=TimeStepping(verbose=rank0))
    return (scene, *demo.single_step(scene))
# -

# ## Compare with Eqs. 28-30
#
# At each Gauss point the stress is turned to polar components (Eq. 30) and averaged
# over rings of equal radius, as in the paper's Fig. 10; the errors are relative to T0
# and to the peak thermal stress of Eq. 29, and quoted also outside the inner 10 % of
# the wall, where a few cells resolve the steep gradients at r0.

# +
def compare(T0: float, E: float, fields: dict) -> dict:
    """Errors against Eq. 28 (T) and Eq. 29 (σ_r, σ_θ), on rank 0."""
    X, S, Tg = fields["X"], fields["S"], fields["T"]
    r = np.hypot(X[:, 0], X[:, 1])
    sr, st, srt = an.polar_stress(X, S)                                   # Eq. 30
    T_ex = an.hollow_disk_temperature(r, T0, r0, r1)                      # Eq. 28
    edges = np.unique(np.round(r, 8))                  # rings: averages over theta
    edges = np.concatenate([[r0], 0.5 * (edges[1:] + edges[:-1]), [r1]])
    rc, ring = an.ring_average(X, np.stack([sr, st, srt, Tg], 1), edges)
    sr_m, st_m, srt_m, T_m = ring.T
    scale = np.abs(an.hollow_disk_stress(np.linspace(r0, r1, 2001), T0, E, beta, r0, r1)[1]).max()
    er_m, et_m = an.hollow_disk_stress(rc, T0, E, beta, r0, r1, sigma0=sigma0)  # Eq. 29
    away = rc > r0 + 0.1 * (r1 - r0)
    no_load = f"T0 = {T0:g}: no thermal load, relative error undefined"
    res = {
        # relative to T0 and to the peak thermal stress: undefined (null + reason) at T0 = 0
        "error_T_max_rel": ratio(np.abs(Tg - T_ex).max(), T0, no_load),
        "error_sigma_r_ring": ratio(np.abs(sr_m - er_m).max(), scale, no_load),
        "error_sigma_theta_ring": ratio(np.abs(st_m - et_m).max(), scale, no_load),
        "error_sigma_r_ring_outer90": ratio(np.abs(sr_m - er_m)[away].max(), scale, no_load),
        "error_sigma_theta_ring_outer90": ratio(np.abs(st_m - et_m)[away].max(), scale, no_load),
        "error_T_max_K": float(np.abs(Tg - T_ex).max()),
        "error_sigma_r_ring_max_Pa": float(np.abs(sr_m - er_m).max()),
        "max_sigma_rtheta_ring_Pa": float(np.abs(srt_m).max()),
        "max_shear_strain": float(fields["shear"].max()),
        "r_at_max_compression_sigma_r": float(rc[np.argmin(sr_m)]),
        "thermal_stress_scale_Pa": float(scale),
    }
    res["_plot"] = dict(X=X, U=fields["U"], T=Tg, shear=fields["shear"], rc=rc, sr=sr_m,
                        st=st_m, srt=srt_m, T_ring=T_m)
    return res


def gauss_fields(scene) -> dict:
    """Gauss-point positions, stress, temperature, displacement and maximum
    (engineering) shear strain e1 - e2, gathered on rank 0."""
    strain = scene.spaces.evaluate(ufl.sym(ufl.grad(scene.u)))
    shear = np.sqrt((strain[:, 0, 0] - strain[:, 1, 1]) ** 2 + 4 * strain[:, 0, 1] ** 2)
    return {k: gather(v) for k, v in (("X", scene.gauss_points()), ("S", scene.stress),
                                      ("T", scene.T_gauss), ("shear", shear),
                                      ("U", scene.spaces.evaluate(scene.u)))}
# -

# ## One case: the DEM path and the elastic path
#
# Both paths run the same scene and the same comparison; the DEM path measures E first
# and records the DEM work (steps, memory, balance between the ranks).

# +
def run_case(T0: float) -> dict:
    t_case = time.perf_counter()
    if args.material == "dem":
        E, nu, K, G = element_tests(T0)
        material, tangent = dem_rves(K, G)
    else:
        E, nu = 8.8e6, 0.372
        material, tangent = elastic_law(E, nu)
    scene, info, stress_initial = solve(material, tangent, T0)
    fields = gauss_fields(scene)
    work = dem_work(scene)
    n_gauss, step_wall = total(scene.spaces.n_points), total(info.wall, op=MPI.MAX)
    if not rank0:
        return {}
    res = {"T0": T0, "E": E, "nu": nu, "gauss_points": n_gauss,
           "wall_s": time.perf_counter() - t_case, "step_wall_s": step_wall,
           "newton_iterations": info.newton.iterations, "newton_cuts": info.newton.cuts,
           "newton_stalled": info.newton.stalled,
           "residuals": [float(v) for v in info.newton.residuals], **work}
    return {**res, **compare(T0, E, fields)}


def dem_work(scene) -> dict:
    """DEM steps (all ranks), DEM state memory and the busiest rank's share of the steps
    over the mean: the bound on the parallel efficiency (1 for the elastic law)."""
    rank_steps = comm.allgather(int(getattr(scene.material, "total_steps", 0)))
    batch = getattr(scene.material, "batch", None)
    steps = sum(rank_steps)
    return {"dem_steps_total": int(steps),
            "dem_state_bytes": int(total(batch.memory_bytes() if batch is not None else 0)),
            "dem_steps_imbalance": imbalance(rank_steps)}
# -

# ## Command line
#
# The fast default keeps the physics (every Gauss point has its own DEM RVE) but uses a
# coarser mesh and smaller RVEs than the paper. Every value is checked before any work:
# a bad one ends in one line naming it and its valid range (``fe2dem.cli``).

# +
def command_line():
    parser = cli.DemoParser(
        description="Hollow disk of Zhao, Zhao & Lai (2020) §3.2: steady heat conduction and "
                    "thermally induced stress with DEM RVEs at the Gauss points, against "
                    "Eqs. 28-29.")
    parser.add_argument("--paper", action="store_true",
                        help="the paper's configuration: 400 cells x 4 Gauss points x "
                             "400-disk RVEs, T0 = 10, 25, 50 °C")
    parser.add_argument("--T0", type=cli.finite_float, nargs="+", default=None,
                        help="inner-surface temperatures [°C] (default 50; --paper: 10 25 "
                             "50); negative: cooling; |T0| <= 500 (a thermal strain |beta "
                             "T0| <= 0.05 at beta = 1e-4: small strains, DEM overlaps well "
                             "below their limit)")
    parser.add_argument("--material", choices=("dem", "elastic"), default="dem",
                        help="DEM RVEs (default) or the isotropic thermo-elastic law")
    parser.add_argument("--n-radial", type=cli.positive_int, default=None,
                        help="cells through the wall, >= 1 (default 4; --paper: 10)")
    parser.add_argument("--n-circ", type=cli.int_at_least(3), default=None,
                        help="cells around the disk, >= 3 (default 16; --paper: 40)")
    parser.add_argument("--packing", default=None,
                        help="RVE packing file (default: shipped 100-disk packing; --paper: "
                             "400)")
    parser.add_argument("--element", choices=("S2", "Q1", "Q2"), default="S2",
                        help="displacement element: serendipity 2 with 2x2 Gauss points "
                             "(default, the paper's), Lagrange 1 (2x2) or Lagrange 2 (3x3)")
    parser.add_argument("--order", type=int, choices=(1, 2), default=2,
                        help="geometry order: 2 = curved cells on the circles (default)")
    demo.add_tangent(parser)
    parser.add_argument("--element-strain", type=cli.float_in(0, 0.05, include_hi=True),
                        default=None,
                        help="strain of the element tests that give E for Eq. 29, in (0, "
                             "0.05] (default: a quarter of the inner thermal strain, "
                             "|beta*T0|/4; 1e-4 at T0 = 0)")
    options.add_newton(parser)
    parser.add_argument("--dem-ftol", type=cli.tolerance, default=1e-3,
                        help="DEM equilibrium tolerance (unbalanced-force ratio in (0, 1), "
                             "default 1e-3: the stress of a near-frictionless RVE is not "
                             "reproducible below ~2 %% anyway, docs/performance.md)")
    parser.add_argument("--strain-per-step",
                        type=cli.float_in(0, cli.MAX_STRAIN_PER_STEP, include_hi=True),
                        default=1e-4,
                        help="DEM loading rate: strain applied per DEM step, in (0, 1e-3] "
                             "(a quasi-static ramp: larger steps hit the RVE instead of "
                             "loading it, see dem_kernel.DEMParams; default 1e-4)")
    options.add_dem(parser, warm_start=True)
    parser.add_argument("--partition", choices=("sectors", "graph"), default="sectors",
                        help="MPI cell partition: angular sectors (equal DEM work per rank) "
                             "or DOLFINx's graph partitioner")
    parser.add_argument("--out", default="output/hollow_disk", help="output folder")
    options.add_plots(parser)
    return parser


def summarise(results: list[dict], wall: float) -> dict:
    """``summary.json`` (rank 0): the run, the cases and, for DEM, the RVE and costs."""
    n_gauss = results[0]["gauss_points"]           # the same mesh and element every case
    summary = {"material": args.material, "beta": beta, "sigma0": sigma0,
               "cells": n_cells, "gauss_points": n_gauss, "element": args.element,
               "ranks": comm.size, "wall_time_s": wall, "peak_rss_bytes": peak_rss,
               "cases": demo.public(results)}
    if args.material == "dem":
        summary["rve"] = {"packing": path.name, "grains": int(packing.n), "mu": params.mu,
                          "ftol": params.ftol, "strain_per_step": params.strain_per_step}
        summary["particles"] = int(packing.n) * n_gauss
        summary["peak_rss_bytes_per_particle"] = peak_rss / summary["particles"]
        for c in summary["cases"]:
            # the load step alone (heat solve + Newton on the DEM), and the whole case
            # (also element tests, Numba cache loading, RVE set-up, output)
            c["ms_per_gauss_point_step"] = 1e3 * c["step_wall_s"] / n_gauss
            c["ms_per_gauss_point_case"] = 1e3 * c["wall_s"] / n_gauss
            c["dem_state_bytes_per_particle"] = c["dem_state_bytes"] / summary["particles"]
    return summary


def report(res: dict) -> None:
    say(f"T0 = {res['T0']:g} °C: Newton {res['newton_iterations']} its, DEM steps "
        f"{res['dem_steps_total']}, max |T - Eq.28| / T0 = {res['error_T_max_rel']:.2e}, "
        f"ring-averaged |sigma_r - Eq.29| = {100 * res['error_sigma_r_ring']:.2f} %, "
        f"|sigma_theta - Eq.29| = {100 * res['error_sigma_theta_ring']:.2f} % of max "
        f"thermal stress ({100 * res['error_sigma_r_ring_outer90']:.2f} % / "
        f"{100 * res['error_sigma_theta_ring_outer90']:.2f} % outside the inner 10 %), "
        f"peak radial compression at r = {res['r_at_max_compression_sigma_r'] / r0:.2f} r0, "
        f"max shear strain {res['max_shear_strain']:.2e}")
# -

# ## The run: options checked, RVE loaded, mesh, cases, summary and pictures
#
# Stresses are plotted compression positive, as in the paper's Fig. 10 (the solver is
# tension positive internally): ``--plots``, or later ``python -m fe2dem.plots OUT``.

# +
parser = command_line()
args = options.parse(parser)         # user errors in one line (--debug: tracebacks)
T0_list = args.T0 or ([10.0, 25.0, 50.0] if args.paper else [50.0])
n_radial = args.n_radial or (10 if args.paper else 4)
n_circ = args.n_circ or (40 if args.paper else 16)
cli.check_thermal_strain(parser, "--T0", T0_list, beta, f"beta = {beta:g} 1/K")
if args.material == "dem":             # the RVE packing: found and readable, or one line
    path, packing = demo.packing(args.packing or ("disks_random_400_20kPa.h5" if args.paper
                                                  else "disks_random_100_20kPa.h5"))
elif args.packing:
    parser.error("--packing needs --material dem")
folder = RunFolder(args.out, args, comm, demo="hollow_disk")  # checked, locked
out = folder.path
wall_start = time.perf_counter()
if args.material == "dem":
    import dem_kernel
    controls = {k: v for k, v in (("ftol", args.dem_ftol),
                                  ("strain_per_step", args.strain_per_step),
                                  ("relaxation", args.relaxation)) if v is not None}
    params = dem_kernel.DEMParams(mu=packing.meta.get("mu_test", 0.001), beta=beta, **controls)
    say(f"RVE {path.name}: {packing.n} grains, test friction {params.mu}")

mesh, _, facet_tags = hollow_disk.build(n_radial, n_circ, r0=r0, r1=r1, order=args.order,
                                        comm=comm, partition=args.partition)
n_cells = total(mesh.topology.index_map(2).size_local)
say(f"mesh: {n_cells} quadrilaterals ({n_radial} x {n_circ}), geometry order {args.order}, "
    f"{comm.size} rank(s)")
results = []
for T0 in T0_list:
    say(f"\n--- T0 = {T0:g} °C ---")
    results.append(run_case(T0))
peak_rss = demo.peak_rss_bytes()
if rank0:
    wall = time.perf_counter() - wall_start
    for res in results:
        report(res)
    demo.finish(folder, "hollow_disk", summarise(results, wall), results, args.plots,
                constants={"r0": r0, "r1": r1})
    say(f"\nwrote {out}/summary.json, XDMF files{'' if not args.plots else ', profiles.png, fields.png'}"
        f"; wall time {wall:.1f} s on {comm.size} rank(s)")
# -
