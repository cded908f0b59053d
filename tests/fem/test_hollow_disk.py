"""Hollow disk of §3.2: steady heat (Eq. 28) and thermo-elastic stress (Eqs. 29-30).

E = 8.8 MPa, nu = 0.372, beta = 1e-4, T0 = 50, pressure 20 kPa on both surfaces and
initial stress -20 kPa I (so the initial residual vanishes). Errors: relative L2 of T,
max |sigma - sigma_ex| at the Gauss points over the max thermal stress, relative L2 of u_r.
"""

import numpy as np
import ufl
from dolfinx import fem

from fe2dem import Pressure, Scene, Temperature, ThermoElastic
from fe2dem.scene_options import HeatOptions, TimeStepping
from fe2dem.spaces import Spaces
from fe2dem import analytical as an
from meshes import hollow_disk

E, NU, BETA, T0, S0 = 8.8e6, 0.372, 1e-4, 50.0, 20e3
R0, R1 = 0.5, 5.0


def solve(n_radial, n_circ, order=2, family="S", degree=2, quadrature_degree=None,
          cell="quadrilateral"):
    mesh, _, ft = hollow_disk.build(n_radial, n_circ, order=order, cell=cell)
    mat = ThermoElastic(E, NU, BETA, conductivity=2.4, heat_capacity=2e6, initial_stress=-S0)
    scene = Scene(Spaces(mesh, family=family, degree=degree, quadrature_degree=quadrature_degree), ft, mat,
                  heat_options=HeatOptions(mode="steady"),
                  thermal_bcs=[Temperature(hollow_disk.INNER, T0),
                               Temperature(hollow_disk.OUTER, 0.0)],
                  mechanical_bcs=[Pressure(hollow_disk.INNER, S0),
                                  Pressure(hollow_disk.OUTER, S0)],
                  stepping=TimeStepping(verbose=False))
    scene.step()
    return scene


def errors(scene):
    mesh = scene.spaces.mesh
    comm = mesh.comm
    dxe = ufl.Measure("dx", domain=mesh, metadata={"quadrature_degree": 8})
    x = ufl.SpatialCoordinate(mesh)
    r = ufl.sqrt(x[0] ** 2 + x[1] ** 2)
    T_ex = T0 * ufl.ln(R1 / r) / np.log(R1 / R0)
    def l2(e, ref):
        a = comm.allreduce(fem.assemble_scalar(fem.form(e ** 2 * dxe)))
        b = comm.allreduce(fem.assemble_scalar(fem.form(ref ** 2 * dxe)))
        return np.sqrt(a / b)
    # radial displacement: u.x/r against the plane-stress solution (as a UFL expression)
    c = E * BETA * T0 / (2 * np.log(R1 / R0))
    lg = np.log(R0 / R1) * R0 ** 2 / (R1 ** 2 - R0 ** 2)
    s_r = c * ((r ** 2 - R1 ** 2) * lg + r ** 2 * ufl.ln(r / R1)) / r ** 2
    s_t = c * ((r ** 2 + R1 ** 2) * lg + r ** 2 * ufl.ln(r / R1) + r ** 2) / r ** 2
    ur_ex = r * ((s_t - NU * s_r) / E + BETA * T_ex)
    u = scene.u
    ur = (u[0] * x[0] + u[1] * x[1]) / r
    X = scene.gauss_points()
    rr = np.hypot(X[:, 0], X[:, 1])
    sr, st, srt = an.polar_stress(X, scene.stress)
    er, et = an.hollow_disk_stress(rr, T0, E, BETA, R0, R1, sigma0=S0)
    scale = np.abs(an.hollow_disk_stress(np.linspace(R0, R1, 2001), T0, E, BETA, R0, R1)[1]).max()
    gmax = lambda a: comm.allreduce(float(np.max(a)) if a.size else 0.0, op=_max())
    return {"T": l2(scene.T - T_ex, T_ex),
            "sigma_r": gmax(np.abs(sr - er)) / scale,
            "sigma_theta": gmax(np.abs(st - et)) / scale,
            "sigma_rtheta": gmax(np.abs(srt)) / scale,
            "u": l2(ur - ur_ex, ur_ex)}


def _max():
    from mpi4py import MPI
    return MPI.MAX


def test_initial_residual_vanishes():
    """Initial stress -sigma0 I with the matching pressure: zero residual, no iteration."""
    mesh, _, ft = hollow_disk.build(4, 8, order=2)
    mat = ThermoElastic(E, NU, BETA, initial_stress=-S0)
    scene = Scene(mesh, ft, mat, mechanical_bcs=[Pressure(1, S0), Pressure(2, S0)],
                  stepping=TimeStepping(verbose=False))
    assert scene.heat_mode == "none"
    b = scene.mechanics.assemble_residual()
    assert b.norm() < 1e-10 * scene.mechanics.internal_force_norm()
    info = scene.step()
    assert info.newton.iterations == 0
    assert np.allclose(scene.stress, -S0 * np.eye(2), atol=1e-9 * S0)


def test_hollow_disk_400_cells_curved():
    """The paper's 400 cells (10 x 40), curved cells: within the docs/physics.md figures
    (T 2.1e-4, sigma_r / sigma_theta 0.04 %); straight cells: T 3.3e-3, 0.17 / 0.29 %."""
    scene = solve(10, 40, order=2)
    e = errors(scene)
    assert e["T"] < 3e-4 and e["sigma_r"] < 4e-4 and e["sigma_theta"] < 4e-4, e
    assert e["u"] < 3e-4 and e["sigma_rtheta"] < 1e-3, e
    e1 = errors(solve(10, 40, order=1))
    assert e1["T"] < 3.5e-3 and e1["sigma_r"] < 1.8e-3 and e1["sigma_theta"] < 3e-3, e1
    assert scene.history[-1].newton.iterations == 1
    # qualitative checks of docs/physics.md §2: peak radial compression inside the wall
    # near 2 r0, hoop stress back to -sigma0 near 4.3-4.5 r0
    r = np.linspace(R0, R1, 4001)
    sr, st = an.hollow_disk_stress(r, T0, E, BETA, R0, R1, S0)
    assert 1.6 * R0 < r[np.argmin(sr)] < 2.4 * R0
    assert 4.2 * R0 < r[np.argmin(np.abs(st + S0))] < 4.6 * R0


def test_hollow_disk_convergence():
    """Refinement by 2: T (L2) and u converge like h^3, Gauss-point stresses at least h^2."""
    e1, e2 = errors(solve(5, 10)), errors(solve(10, 20))
    rate = {k: np.log2(e1[k] / e2[k]) for k in e1}
    assert rate["T"] > 2.7 and rate["u"] > 2.5, rate
    assert rate["sigma_r"] > 2.0 and rate["sigma_theta"] > 2.0, rate


def test_straight_edges_limit_accuracy():
    """Straight-edged cells: geometry error dominates (T error ~10x the curved one)."""
    e_lin, e_cur = errors(solve(10, 20, order=1)), errors(solve(10, 20, order=2))
    assert e_lin["T"] > 5 * e_cur["T"]


def test_lagrange2_needs_degree4_quadrature():
    """9-node Lagrange with only 2x2 points is under-integrated (spurious modes, large
    hoop-stress error on straight cells); with the default degree 4 it is accurate."""
    e4 = errors(solve(10, 20, order=1, family="Lagrange"))
    e2 = errors(solve(10, 20, order=1, family="Lagrange", quadrature_degree=2))
    assert e4["sigma_theta"] < 0.06 and e2["sigma_theta"] > 5 * e4["sigma_theta"], (e4, e2)


def test_eq29_is_timoshenko_thin_disk():
    """Eq. 29's thermal part equals the Timoshenko plane-stress integral solution
    sigma_r = (E beta / r^2)[(r^2 - a^2)/(b^2 - a^2) ∫_a^b T r dr - ∫_a^r T r dr], and it
    satisfies equilibrium d(sigma_r)/dr + (sigma_r - sigma_theta)/r = 0 with free surfaces."""
    from scipy.integrate import quad
    T = lambda s: an.hollow_disk_temperature(s, T0, R0, R1)
    r = np.linspace(R0, R1, 50)
    Ib = quad(lambda s: T(s) * s, R0, R1)[0]
    Ir = np.array([quad(lambda s: T(s) * s, R0, ri)[0] for ri in r])
    sr_t = E * BETA / r ** 2 * ((r ** 2 - R0 ** 2) / (R1 ** 2 - R0 ** 2) * Ib - Ir)
    st_t = (E * BETA / r ** 2 * ((r ** 2 + R0 ** 2) / (R1 ** 2 - R0 ** 2) * Ib + Ir)
            - E * BETA * T(r))
    sr, st = an.hollow_disk_stress(r, T0, E, BETA, R0, R1)
    scale = np.abs(st).max()
    assert np.allclose(sr, sr_t, atol=1e-10 * scale) and np.allclose(st, st_t, atol=1e-10 * scale)
    h = 1e-6
    rr = np.linspace(0.6, 4.9, 20)
    dsr = (an.hollow_disk_stress(rr + h, T0, E, BETA)[0]
           - an.hollow_disk_stress(rr - h, T0, E, BETA)[0]) / (2 * h)
    sr, st = an.hollow_disk_stress(rr, T0, E, BETA)
    assert np.allclose(dsr + (sr - st) / rr, 0, atol=1e-6 * scale)
    assert np.allclose(an.hollow_disk_stress(np.array([R0, R1]), T0, E, BETA, sigma0=S0)[0], -S0)


def test_triangles_lagrange2():
    """P2 triangles (2 per quadrilateral, 3 Gauss points each) also converge."""
    e = errors(solve(10, 40, order=2, family="Lagrange", cell="triangle"))
    assert e["T"] < 3e-4 and e["sigma_r"] < 2e-2 and e["sigma_theta"] < 2e-2, e
