"""A small FEM x DEM bar (the 400-disk square packing, heated from one end) run with
``balance="mesh"`` and ``balance="cost"``, cold and warm-started, printing as JSON
(rank 0) whether displacements and stresses agree bit for bit, the RVE updates moved
and the DEM steps each rank ran; run by test_mpi.py under mpirun -n 2."""

import json

import numpy as np
from mpi4py import MPI

import dem_kernel
from fe2dem import Roller, Scene, Temperature, timing
from fe2dem.dem_material import DEMMaterial
from fe2dem.scene_options import TimeStepping
from meshes import bar

comm = MPI.COMM_WORLD
packing = dem_kernel.Packing.load(dem_kernel.packing_path("square_400_100kPa.h5"))
params = dem_kernel.DEMParams(mu=0.001, beta=1e-4)
mesh, _, ft = bar.build(8, 1)


class UnitDiffusivity(DEMMaterial):
    """k / (rho c) = 1 m^2/s (as demos/bar_1d.py): the heat front crosses the bar, so
    the DEM work is uneven along it."""

    def committed(self):
        r = super().committed()
        r.conductivity[:] = np.eye(2)
        r.heat_capacity[:] = 1.0
        return r


def _dem_steps():
    """DEM steps so far (ramp and relaxation) of this rank."""
    return timing.RUN.counts["dem_ramp_steps"] + timing.RUN.counts["dem_relaxation_steps"]


def run(balance, warm, jump_tol=0.0, round_min=None):
    steps0 = _dem_steps()
    scene = Scene(mesh, ft,
                  lambda s: UnitDiffusivity(dem_kernel.RVEBatch.from_packing(
                      packing, s.n_points, params), warm_start=warm, balance=balance,
                      jump_tol=jump_tol),
                  stepping=TimeStepping(dt=0.01, verbose=False),
                  thermal_bcs=[Temperature(bar.LEFT, 0.0), Temperature(bar.RIGHT, 100.0)],
                  mechanical_bcs=[Roller(bar.LEFT, 0), Roller(bar.RIGHT, 0),
                                  Roller(bar.TOP, 1), Roller(bar.BOTTOM, 1)])
    if round_min is not None and scene.material._balancer is not None:
        scene.material._balancer.round_min = round_min     # two rounds on this small bar
        scene.material._balancer.tol = 0.0          # (and whatever the last imbalance)
    scene.run(3)
    m = scene.material
    moved = m._balancer.moved if m._balancer is not None else 0
    rounds = m._balancer.two_rounds if m._balancer is not None else 0
    out = (scene.u.x.array.copy(), np.array(scene.stress, copy=True), m.total_steps,
           moved, _dem_steps() - steps0, m.jumps, rounds)
    scene.close()
    return out


result = {"size": comm.size}
# "jump": every point whose stress departs from its tangent's prediction continues from
# its trial (DEMMaterial(jump_tol) with a tiny tolerance), the marks decided per point
# "rounds": warm-started updates in two rounds (CostBalancer.first_share), as on large runs
for key, warm, jump, rmin in (("cold", False, 0.0, None), ("warm", True, 0.0, None),
                              ("jump", False, 1e-12, None), ("rounds", True, 0.0, 1)):
    mesh_run, cost_run = run("mesh", warm, jump), run("cost", warm, jump, rmin)
    result[key] = {
        "u_equal": comm.allreduce(bool(np.array_equal(mesh_run[0], cost_run[0])), MPI.LAND),
        "stress_equal": comm.allreduce(bool(np.array_equal(mesh_run[1], cost_run[1])),
                                       MPI.LAND),
        "owner_steps_equal": comm.allreduce(mesh_run[2] == cost_run[2], MPI.LAND),
        "moved": comm.allreduce(cost_run[3]),
        "work_mesh": comm.allgather(mesh_run[4]),
        "work_cost": comm.allgather(cost_run[4]),
        "jumps": comm.allreduce(cost_run[5]),
        "two_rounds": comm.allreduce(cost_run[6]),
    }
if comm.rank == 0:
    print("RESULT " + json.dumps(result))
