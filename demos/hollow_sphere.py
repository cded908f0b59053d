# # Thermally induced stress in a thick-walled hollow sphere (3D)
#
# The 3D counterpart of the paper's hollow disk (§3.2): a sphere of inner radius
# r0 = 0.5 m and outer radius r1 = 5 m, confined by a pressure sigma0 = 20 kPa on both
# surfaces (DEM: the RVEs' consolidation stress), is heated to T0 on its inner surface
# and kept at 0 °C on its outer one. At steady state
# ``T(r) = T0 r0 (r1 - r) / (r (r1 - r0))`` and the thermal stresses are the closed form
# of Timoshenko & Goodier (§152), in ``fe2dem.analytical``.
#
# This demo illustrates how to
#
# - mesh an octant of the sphere with curved 20-node serendipity hexahedra (2x2x2 Gauss
#   points) and hold its three symmetry planes with rollers,
# - run the same staggered scheme as in 2D (heat solve, Newton on the mechanics,
#   commit) on a 3D mesh, with the isotropic thermo-elastic law,
# - compare with the closed form and write XDMF (ParaView), a picture and a summary.
#
# Run it with ``python demos/hollow_sphere.py`` (576 hexahedra, seconds), with
# ``--material dem`` (a 500-sphere RVE at each of the 8 Gauss points of 72 hexahedra,
# about 30 s; E and nu of the closed form from element tests of the RVE along the
# sphere's strain path) or under ``mpirun -n N``.
#
# The DEM path needs RVEs that stay near their linear range: the closed form is linear
# elasticity, and where the RVEs yield near r0 the stresses redistribute through the
# whole wall (issue #16: the frictionless 20 kPa packing at T0 = 50 sheds its shear
# stress near r0 and was 25 % off everywhere). Its defaults are therefore a dense packing
# consolidated at 100 kPa and tested at mu = 0.5 (sigma0 = 100 kPa, shear modulus within
# 15 % of its small-strain value up to a shear strain of 2.5e-4) and T0 = 10 °C.

# +
from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np
from mpi4py import MPI

from fe2dem import (HeatOptions, Pressure, Roller, Scene, Temperature, ThermoElastic,
                    TimeStepping, cli, demo, options)
from fe2dem import analytical as an
from fe2dem.demo import gather, rank0, say, total
from fe2dem.runs import RunFolder
from fe2dem.strict_json import ratio
from meshes import hollow_sphere as hs

r0, r1, sigma0 = 0.5, 5.0, 20e3        # m, m, Pa (confining pressure on both surfaces)
E, nu, beta = 8.8e6, 0.3, 1e-4          # Pa, -, 1/K (3D constants of the law)
#: the DEM path's RVE: 500 spheres prepared frictionless and dense at 100 kPa, tested at
#: mu = 0.5 (sigma0 is then 100 kPa, the packing's consolidation stress)
DEM_PACKING = "spheres_random_500_100kPa_mutest05.h5"
# -

# ## The scene: octant, rollers on the symmetry planes, pressure on both surfaces
#
# The initial stress -sigma0 1 balances the pressures, so the first residual is zero
# and the step's whole response is thermal.

# +
def elastic_law():
    """The analytical path: the law, its constants and its exact tangent."""
    return ThermoElastic(E, nu, beta, plane="3d", conductivity=2.4, heat_capacity=2.12e6,
                         initial_stress=-sigma0), "material", E, nu


def sphere_tests(gamma: float):
    """K and G of the RVE along the sphere's own strain path, at the shear strain
    ``gamma`` = eps_r - eps_t: isochoric axisymmetric compression and extension along x,
    y and z (G: the six averaged, their spread the packing's anisotropy) and isotropic
    compression by eps_v = gamma (K), seven RVEs relaxed together."""
    from dem_kernel import make_batch
    g = np.zeros((7, 3, 3))
    for a in range(3):
        axis = np.full(3, -gamma / 3.0)
        axis[a] = 2.0 * gamma / 3.0
        g[2 * a], g[2 * a + 1] = np.diag(axis), np.diag(-axis)
    g[6] = -gamma / 3.0 * np.eye(3)
    batch = make_batch(packing, 7, params)
    ds = batch.apply(g, np.full(7, params.T_ref)).stress - batch.committed_response().stress
    dev = ds - np.trace(ds, axis1=1, axis2=2)[:, None, None] / 3.0 * np.eye(3)
    G = np.array([dev[i, i // 2, i // 2] / (2.0 * g[i, i // 2, i // 2]) for i in range(6)])
    K = -np.trace(ds[6]) / 3.0 / gamma
    return float(K), float(G.mean()), float(np.ptp(G) / G.mean())


def dem_rves(T0: float):
    """The DEM path: one sphere RVE per Gauss point; the closed form's E and nu from
    :func:`sphere_tests` at the case's shear strain (a quarter of beta T0, as the disk's
    element strain), the same constants as Newton's isotropic tangent."""
    from dem_kernel import make_batch
    from fe2dem.dem_material import DEMMaterial
    from fe2dem.tangent import isotropic_mandel
    gamma = args.element_strain or max(0.25 * beta * abs(T0), 1e-5)
    K, G, spread = sphere_tests(gamma)
    E_c, nu_c = 9 * K * G / (3 * K + G), (3 * K - 2 * G) / (2 * (3 * K + G))
    say(f"sphere-path element tests at gamma = {gamma:.2e}: K = {K:.4g} Pa, G = {G:.4g} Pa "
        f"(axes spread {100 * spread:.1f} %): E = {E_c:.4g} Pa, nu = {nu_c:.3f}")
    return (lambda s: DEMMaterial(make_batch(packing, s.n_points, params),
                                  balance=args.balance),
            isotropic_mandel(K, G, dim=3), E_c, nu_c)


def solve(T0: float, mesh, facets, material, tangent):
    scene = Scene(mesh, facets, material, heat_options=HeatOptions(mode="steady"),
                  thermal_bcs=[Temperature(hs.INNER, T0), Temperature(hs.OUTER, 0.0)],
                  mechanical_bcs=[Pressure(hs.INNER, sigma0), Pressure(hs.OUTER, sigma0),
                                  Roller(hs.X0, 0), Roller(hs.Y0, 1), Roller(hs.Z0, 2)],
                  newton=options.newton_options(args, tangent=tangent,
                                                balance_initial_stress=True),
                  output=str(out / f"hollow_sphere_T{T0:g}"),
                  stepping=TimeStepping(verbose=rank0))
    return (scene, *demo.single_step(scene))
# -

# ## Compare with the closed form
#
# Radial and mean hoop stress at every Gauss point; the response is the change from the
# initial (consolidation) stress, compared with the closed form's thermal stresses, as
# averages over shells of Gauss points of one radius (the 3D rings of the hollow disk)
# and point by point; errors relative to T0 and to the largest thermal stress (the hoop
# stress at r0), also outside the inner 10 % of the wall.

# +
def shells(r):
    """Labels of shells of Gauss points of (nearly) one radius: the sorted radii split
    where they jump by more than 2 % (the mesh's radial layers of Gauss points)."""
    order = np.argsort(r)
    labels = np.empty(len(r), dtype=np.int64)
    labels[order] = np.concatenate([[0], np.cumsum(np.diff(r[order]) > 0.02 * r[order][1:])])
    return labels


def compare(T0: float, X, dS, T, E: float, nu: float) -> dict:
    r = np.linalg.norm(X, axis=1)
    srr, stt = an.spherical_stress(X, dS)
    er, et = an.hollow_sphere_stress(r, T0, E, nu, beta, r0, r1)
    scale = abs(an.hollow_sphere_stress(r0, T0, E, nu, beta, r0, r1)[1])
    T_ex = an.hollow_sphere_temperature(r, T0, r0, r1)
    no_load = f"T0 = {T0:g}: no thermal load, relative error undefined"
    err = np.maximum(np.abs(srr - er), np.abs(stt - et))
    lab = shells(r)
    n = np.bincount(lab)
    rc, (m_sr, m_st, m_er, m_et) = (np.bincount(lab, r) / n,
                                    [np.bincount(lab, v) / n for v in (srr, stt, er, et)])
    shell_err = np.maximum(np.abs(m_sr - m_er), np.abs(m_st - m_et))
    away, shell_away = r > r0 + 0.1 * (r1 - r0), rc > r0 + 0.1 * (r1 - r0)
    order = np.argsort(r)
    return {"T0": T0, "E": E, "nu": nu,
            "error_T_max_rel": ratio(np.abs(T - T_ex).max(), T0, no_load),
            "error_T_l2_rel": ratio(np.linalg.norm(T - T_ex), np.linalg.norm(T_ex), no_load),
            "error_sigma_max_rel": ratio(err.max(), scale, no_load),
            "error_sigma_outer90_rel": ratio(err[away].max(), scale, no_load),
            "error_sigma_shell_rel": ratio(shell_err.max(), scale, no_load),
            "error_sigma_shell_outer90_rel": ratio(shell_err[shell_away].max(), scale, no_load),
            "thermal_stress_scale_Pa": float(scale),
            "_plot": {"r": r[order], "srr": srr[order] - sigma0, "stt": stt[order] - sigma0,
                      "T": T[order]}}


def run_case(T0: float, mesh, facets) -> dict:
    t0 = time.perf_counter()
    material, tangent, E_c, nu_c = dem_rves(T0) if args.material == "dem" else elastic_law()
    scene, info, S_init = solve(T0, mesh, facets, material, tangent)
    X, dS, T = (gather(a) for a in (scene.gauss_points(), scene.stress - S_init, scene.T_gauss))
    n = total(scene.spaces.n_points)
    step_wall = total(info.wall, op=MPI.MAX)
    dem_steps = int(total(int(getattr(scene.material, "total_steps", 0))))
    if not rank0:
        return {}
    return {**compare(T0, X, dS, T, E_c, nu_c), "gauss_points": n,
            "wall_s": time.perf_counter() - t0, "step_wall_s": step_wall,
            # the load step (heat + Newton with all its DEM) per Gauss point
            "ms_per_gauss_point_step": 1e3 * step_wall / n,
            "newton_iterations": info.newton.iterations,
            "dem_steps_total": dem_steps}
# -

# ## Command line, run, summary

# +
def command_line():
    parser = cli.DemoParser(description="Hollow sphere (3D counterpart of the paper's §3.2): "
                            "steady heat conduction and thermal stresses on an octant of "
                            "hexahedra, against the closed form of Timoshenko & Goodier.")
    parser.add_argument("--T0", type=cli.finite_float, nargs="+", default=None,
                        help="inner-surface temperatures [°C] (default 50; dem: 10, where "
                             "the RVEs stay near their linear range); |T0| <= 500")
    parser.add_argument("--material", choices=("elastic", "dem"), default="elastic",
                        help="the isotropic thermo-elastic law (default) or DEM RVEs of "
                             "500 spheres")
    parser.add_argument("--n-radial", type=cli.positive_int, default=None,
                        help="cells through the wall, >= 1 (default 12; dem: 6)")
    parser.add_argument("--n-circ", type=cli.positive_int, default=None,
                        help="cells along each edge of the three patches of the octant, "
                             ">= 1 (default 4: 3 x 4 x 4 x 12 = 576 hexahedra; dem: 2)")
    parser.add_argument("--packing", default=None,
                        help="RVE packing file (dem; default: the shipped "
                             f"{DEM_PACKING}, dense, tested at mu = 0.5)")
    parser.add_argument("--mu", type=cli.float_in(0, 10, include_lo=True, include_hi=True),
                        default=None,
                        help="friction of the RVEs' contacts (dem), in [0, 10] (default: "
                             "the packing's mu_test)")
    parser.add_argument("--dem-ftol", type=cli.tolerance, default=None,
                        help="DEM equilibrium tolerance (dem; unbalanced-force ratio in "
                             "(0, 1), default 1e-4)")
    parser.add_argument("--element-strain", type=cli.float_in(0, 0.05, include_hi=True),
                        default=None,
                        help="shear strain of the element tests that give E and nu of the "
                             "closed form (dem), in (0, 0.05] (default: beta T0 / 4)")
    options.add_newton(parser)
    options.add_balance(parser)
    options.add_output(parser, "output/hollow_sphere")
    return parser


parser = command_line()
args = options.parse(parser)
args.T0 = args.T0 or [10.0 if args.material == "dem" else 50.0]
cli.check_thermal_strain(parser, "--T0", args.T0, beta, f"beta = {beta:g} 1/K")
dem = args.material == "dem"
if dem:                                 # the RVE packing: found and readable, or one line
    import dem_kernel
    path, packing = demo.packing(args.packing or DEM_PACKING)
    if packing.dim != 3:
        parser.error(f"--packing {path.name}: a 2D packing; the sphere needs a 3D one")
    mu = packing.meta.get("mu_test", 0.001) if args.mu is None else args.mu
    params = dem_kernel.DEMParams(mu=mu, beta=beta, **({"ftol": args.dem_ftol}
                                                       if args.dem_ftol else {}))
    # the surfaces' pressure: the RVEs' consolidation stress, which balances it
    sigma0 = float(packing.meta.get("target_stress", sigma0))
elif args.packing or args.mu is not None or args.element_strain or args.dem_ftol:
    parser.error("--packing, --mu, --dem-ftol and --element-strain need --material dem")
n_radial = args.n_radial or (6 if dem else 12)
n_circ = args.n_circ or (2 if dem else 4)
folder = RunFolder(args.out, args, MPI.COMM_WORLD, demo="hollow_sphere")
out = folder.path
wall_start = time.perf_counter()
mesh, _, facets = hs.build(n_radial, n_circ, r0=r0, r1=r1)
n_cells = total(mesh.topology.index_map(3).size_local)
say(f"mesh: {n_cells} hexahedra (octant), {MPI.COMM_WORLD.size} rank(s)")
results = [run_case(T0, mesh, facets) for T0 in args.T0]
if rank0:
    for res in results:
        say(f"T0 = {res['T0']:g} °C: Newton {res['newton_iterations']} its, relative L2 |T - "
            f"exact| = {res['error_T_l2_rel']:.2e}, max |sigma - exact| = "
            f"{100 * res['error_sigma_max_rel']:.2f} % of the largest thermal stress "
            f"({100 * res['error_sigma_outer90_rel']:.2f} % outside the inner 10 %); shell "
            f"averages {100 * res['error_sigma_shell_rel']:.2f} % "
            f"({100 * res['error_sigma_shell_outer90_rel']:.2f} % outside the inner 10 %)")
    summary = {"material": args.material, "beta": beta, "sigma0": sigma0,
               "cells": n_cells, "ranks": MPI.COMM_WORLD.size,
               "wall_time_s": time.perf_counter() - wall_start, "cases": demo.public(results)}
    if dem:
        summary["rve"] = {"packing": path.name, "grains": int(packing.n), "mu": params.mu,
                          "ftol": params.ftol}
    demo.finish(folder, "hollow_sphere", summary, results, args.plots,
                constants={"r0": r0, "r1": r1})
    say(f"wrote {out}/summary.json and XDMF files")
# -
