"""The unbounded fallback under mpirun (run by test_mpi.py): only rank 0's material has
a bound to lift (fragile while bounded); rank 1's is elastic with nothing to lift. Both
ranks must take the fallback together (the decision is collective); the result equals
the elastic answer. Prints the step's outcome and the stress norm as JSON (rank 0)."""

import json

import numpy as np
from mpi4py import MPI

from fe2dem import DisplacementField, Roller, Scene, ThermoElastic
from fe2dem.scene_options import NewtonOptions, TimeStepping
from meshes import column

E, NU, BETA, LIMIT = 1e7, 0.3, 1e-4, 2e-3


class BoundedFragile(ThermoElastic):
    """NaN stresses for increments above LIMIT while bounded (rank 0 only)."""

    def __init__(self, *args, fragile):
        super().__init__(*args)
        self.bounded, self.fragile, self.calls = True, fragile, []

    def unbound(self, on):
        self.calls.append(bool(on))
        if not self.fragile:
            return False                       # nothing to lift on this rank
        changes = self.bounded == on
        self.bounded = not on
        return changes

    def update(self, grad_du, temperature, active=None):
        r = super().update(grad_du, temperature, active)
        if self.fragile and self.bounded and np.abs(grad_du).max() > LIMIT:
            r.stress = r.stress * np.nan
        return r


comm = MPI.COMM_WORLD
mesh, _, ft = column.build(4)
bcs = [Roller(column.LEFT, 0), Roller(column.BOTTOM, 1),
       DisplacementField(column.TOP, lambda x, t: np.vstack([0 * x[0], -7e-3 * t + 0 * x[0]]))]
out = {"size": comm.size}
for name, fragile in (("fallback", comm.rank == 0), ("reference", False)):
    mat = BoundedFragile(E, NU, BETA, fragile=fragile)
    scene = Scene(mesh, ft, mat, mechanical_bcs=bcs, stepping=TimeStepping(verbose=False),
                  newton=NewtonOptions(max_cuts=1))
    info = scene.step()
    out[name] = {"unbounded": info.newton.unbounded, "cuts": info.newton.cuts,
                 "calls": comm.allgather(mat.calls),
                 "stress_norm": float(np.sqrt(comm.allreduce(float(np.sum(scene.stress ** 2)))))}
if comm.rank == 0:
    print("RESULT " + json.dumps(out))
