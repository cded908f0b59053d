"""YADE side of benchmarks/yade_compare3d.py (run by ``yade -n -j1 -x``; not a module of
fe2dem). Periodic sphere packing with the linear contact law of dem_kernel:
kn = kt = 1e6 N/m for every pair (E_i = kn / R_i, poisson = kt / kn in YADE's FrictMat,
so that Ip2_FrictMat_FrictMat_FrictPhys gives kn = 2 E_i R_i E_j R_j / (E_i R_i + E_j R_j)
= kn), Coulomb friction, ScGeom shear rotation (Law2_ScGeom_FrictPhys_CundallStrack),
local damping 0.7 (NewtonIntegrator), an isotropic compression ramp then relaxation.

    yade -n -j1 -x benchmarks/yade_periodic_spheres.py PACKING.txt STEPS N_RAMP STRAIN DT MU OUT.json
"""
import json
import math
import sys
import time

from yade import utils
from yade.wrapper import (O, ForceResetter, InsertionSortCollider, Bo1_Sphere_Aabb,
                          InteractionLoop, Ig2_Sphere_Sphere_ScGeom,
                          Ip2_FrictMat_FrictMat_FrictPhys, Law2_ScGeom_FrictPhys_CundallStrack,
                          NewtonIntegrator, FrictMat)
from yade.minieigenHP import Matrix3, Vector3

path, steps, n_ramp, strain, dt, mu, out = sys.argv[1:8]
steps, n_ramp = int(steps), int(n_ramp)
strain, dt, mu = float(strain), float(dt), float(mu)
KN = 1.0e6
with open(path) as f:
    h = [float(x) for x in f.readline().split()]
    rows = [[float(x) for x in line.split()] for line in f if line.strip()]
skin = float(rows[0][4])
O.periodic = True
O.cell.hSize = Matrix3(*h)
for x, y, z, r, _ in rows:
    mat = O.materials.append(FrictMat(young=KN / r, poisson=1.0, density=2650.0,
                                      frictionAngle=math.atan(mu)))
    O.bodies.append(utils.sphere(Vector3(x, y, z), r, material=mat))
O.engines = [
    ForceResetter(),
    InsertionSortCollider([Bo1_Sphere_Aabb()], verletDist=skin),
    InteractionLoop([Ig2_Sphere_Sphere_ScGeom()], [Ip2_FrictMat_FrictMat_FrictPhys()],
                    [Law2_ScGeom_FrictPhys_CundallStrack()]),
    NewtonIntegrator(damping=0.7),
]
O.dt = dt
rate = strain / (n_ramp * dt)
t0 = time.perf_counter()
O.cell.velGrad = Matrix3(rate, 0, 0, 0, rate, 0, 0, 0, rate)
O.run(n_ramp, True)
O.cell.velGrad = Matrix3(0, 0, 0, 0, 0, 0, 0, 0, 0)
O.run(steps - n_ramp, True)
wall = time.perf_counter() - t0
s = utils.getStress()
kns = [i.phys.kn for i in O.interactions if i.isReal]
res = dict(wall_s=wall, steps=O.iter, real=O.interactions.countReal(),
           interactions=len(O.interactions), mean_stress=(s[0, 0] + s[1, 1] + s[2, 2]) / 3.0,
           kn_min=min(kns), kn_max=max(kns))
with open(out, "w") as f:
    json.dump(res, f)
