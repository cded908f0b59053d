"""Hollow-disk thermo-elastic run printing its error norms as JSON (rank 0); run by
test_mpi.py in serial and under mpirun -n 2."""

import json
import os
import sys

sys.path.insert(0, os.path.dirname(__file__))

import numpy as np  # noqa: E402
from mpi4py import MPI  # noqa: E402

from test_hollow_disk import errors, solve  # noqa: E402

scene = solve(6, 16, order=2)
e = {k: float(v) for k, v in errors(scene).items()}
e["iterations"] = scene.history[-1].newton.iterations
e["n_points"] = MPI.COMM_WORLD.allreduce(scene.spaces.n_points)
e["size"] = MPI.COMM_WORLD.size
e["u_inner"] = float(scene.displacement_at([[0.5, 0.0]])[0, 0])
e["u_outer"] = float(scene.displacement_at([[0.0, 5.0]])[0, 1])
e["p_inner"] = scene.mean_normal_stress(
    1, normal=lambda x: -x[:2] / np.hypot(x[0], x[1]))
if len(sys.argv) > 1:                  # also write the outputs (collective) and read back
    from fe2dem import Output
    out = Output(sys.argv[1], scene.spaces)
    scene.output = out
    scene.write()
    out.close()
    if MPI.COMM_WORLD.rank == 0:
        import h5py
        with h5py.File(sys.argv[1] + "_gauss.h5", "r") as f:
            e["h5_points"] = f["coordinates"].shape[0]
            e["h5_stress_min"] = float(f["step_000000/stress"][...].min())
# transient bar, case 1, with sub-stepping (dt = 2 dt_m)
import test_bar  # noqa: E402

_, eT, eu, es = test_bar.run_bar(1, 0.1, dt=0.02, policy="substep")
e.update(bar_T=float(eT), bar_u=float(eu), bar_sigma=float(es))
if MPI.COMM_WORLD.rank == 0:
    print("RESULT " + json.dumps(e))
