"""DEM sphere RVEs behind the door on a 3D mesh (fe2dem.DEMMaterial with RVEBatch3D).

Free thermal expansion of a cube of hexahedra whose every Gauss point carries a
500-sphere RVE consolidated at 20 kPa: held by rollers on three faces and heated
uniformly by dT, it expands freely. Every length of an RVE scales with Eq. 16
(R = R_ref (1 + beta dT)), so the macro strain is beta dT 1 and the stress stays the
consolidation stress, to the RVEs' equilibrium tolerance.
"""
import numpy as np
import pytest
import ufl
from dolfinx import mesh as dmesh
from mpi4py import MPI

from fe2dem import HeatOptions, Roller, Scene, Temperature, ThermoElastic, TimeStepping
from fe2dem.dem_material import DEMMaterial

dk = pytest.importorskip("dem_kernel")

BETA, DT = 1e-4, 20.0


def _cube():
    m = dmesh.create_unit_cube(MPI.COMM_WORLD, 1, 1, 1, dmesh.CellType.hexahedron)
    m.topology.create_connectivity(2, 3)
    facets, values = [], []
    for tag, (axis, side) in enumerate([(a, s) for a in range(3) for s in (0.0, 1.0)], 1):
        f = dmesh.locate_entities_boundary(m, 2, lambda x, a=axis, s=side: np.isclose(x[a], s))
        facets.append(f)
        values.append(np.full(len(f), tag, dtype=np.int32))
    f = np.concatenate(facets)
    order = np.argsort(f)
    return m, dmesh.meshtags(m, 2, f[order], np.concatenate(values)[order])


def test_dem_cube_expands_freely_by_beta_dT():
    packing = dk.Packing.load(dk.packing_path("spheres_random_500_20kPa.h5"))
    params = dk.DEMParams(mu=0.5, beta=BETA)
    mesh, tags = _cube()
    scene = Scene(mesh, tags,
                  lambda s: DEMMaterial(dk.make_batch(packing, s.n_points, params)),
                  heat_options=HeatOptions(mode="steady"),
                  thermal_bcs=[Temperature(t, DT) for t in range(1, 7)],
                  mechanical_bcs=[Roller(1, 0), Roller(3, 1), Roller(5, 2)],
                  newton=__import__("fe2dem").NewtonOptions(balance_initial_stress=True),
                  stepping=TimeStepping(verbose=False))
    s0 = scene.stress.copy()
    assert s0.shape[1:] == (3, 3) and scene.material.dim == 3
    scene.step()
    eps = scene.spaces.evaluate(ufl.sym(ufl.grad(scene.u)))
    np.testing.assert_allclose(eps, np.broadcast_to(BETA * DT * np.eye(3), eps.shape),
                               atol=0.02 * BETA * DT)
    p0 = -np.trace(s0, axis1=1, axis2=2).mean() / 3
    np.testing.assert_allclose(scene.stress, s0, atol=0.05 * p0)


def test_2d_rves_on_a_3d_mesh_are_refused():
    packing = dk.Packing.load(dk.packing_path("disks_random_100_20kPa.h5"))
    mesh, tags = _cube()
    with pytest.raises(ValueError, match="3D"):
        Scene(mesh, tags, lambda s: DEMMaterial(dk.RVEBatch.from_packing(packing, s.n_points)),
              heat_options=HeatOptions(mode="steady"), thermal_bcs=[Temperature(1, 0.0)],
              mechanical_bcs=[Roller(1, 0)], stepping=TimeStepping(verbose=False))
