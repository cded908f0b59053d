"""A heated box of hexahedra with 500-sphere RVEs at its Gauss points, one steady step
(cold side 0 K, hot side +30 K: the ramps, hence the DEM work, grow across the box), run
with ``balance="mesh"`` and ``balance="cost"``; prints as JSON (rank 0) whether
displacements and stresses agree bit for bit, the RVE updates moved and the DEM steps
each rank ran. Run by test_balance3d.py under mpirun -n 2."""

import json

import numpy as np
from dolfinx import mesh as dmesh
from mpi4py import MPI

import dem_kernel as dk
from fe2dem import HeatOptions, NewtonOptions, Roller, Scene, Temperature, timing
from fe2dem.dem_material import DEMMaterial
from fe2dem.scene_options import TimeStepping

comm = MPI.COMM_WORLD
packing = dk.Packing.load(dk.packing_path("spheres_random_500_20kPa.h5"))
params = dk.DEMParams(mu=0.5, beta=1e-4)


def box():
    m = dmesh.create_box(comm, [[0.0, 0.0, 0.0], [4.0, 1.0, 1.0]], [4, 1, 1],
                         dmesh.CellType.hexahedron)
    m.topology.create_connectivity(2, 3)
    facets, values = [], []
    for tag, (axis, side) in enumerate([(0, 0.0), (0, 4.0), (1, 0.0), (2, 0.0)], 1):
        f = dmesh.locate_entities_boundary(m, 2, lambda x, a=axis, s=side: np.isclose(x[a], s))
        facets.append(f)
        values.append(np.full(len(f), tag, dtype=np.int32))
    f = np.concatenate(facets)
    order = np.argsort(f, kind="stable")
    return m, dmesh.meshtags(m, 2, f[order], np.concatenate(values)[order])


def dem_steps():
    return timing.RUN.counts["dem_ramp_steps"] + timing.RUN.counts["dem_relaxation_steps"]


def run(balance):
    steps0 = dem_steps()
    mesh, tags = box()
    scene = Scene(mesh, tags,
                  lambda s: DEMMaterial(dk.make_batch(packing, s.n_points, params),
                                        balance=balance),
                  heat_options=HeatOptions(mode="steady"),
                  thermal_bcs=[Temperature(1, 0.0), Temperature(2, 30.0)],
                  mechanical_bcs=[Roller(1, 0), Roller(3, 1), Roller(4, 2)],
                  newton=NewtonOptions(balance_initial_stress=True),
                  stepping=TimeStepping(verbose=False))
    scene.step()
    m = scene.material
    moved = m._balancer.moved if m._balancer is not None else 0
    out = (scene.u.x.array.copy(), np.array(scene.stress, copy=True), m.total_steps,
           moved, dem_steps() - steps0)
    scene.close()
    return out


mesh_run, cost_run = run("mesh"), run("cost")
result = {
    "size": comm.size,
    "u_equal": comm.allreduce(bool(np.array_equal(mesh_run[0], cost_run[0])), MPI.LAND),
    "stress_equal": comm.allreduce(bool(np.array_equal(mesh_run[1], cost_run[1])), MPI.LAND),
    "owner_steps_equal": comm.allreduce(mesh_run[2] == cost_run[2], MPI.LAND),
    "moved": comm.allreduce(cost_run[3]),
    "work_mesh": comm.allgather(mesh_run[4]),
    "work_cost": comm.allgather(cost_run[4]),
}
if comm.rank == 0:
    print("RESULT " + json.dumps(result))
