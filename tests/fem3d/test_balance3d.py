"""Cost-balanced RVE updates of sphere RVEs (fe2dem.balance with RVEBatch3D) under
mpirun -n 2: the updates computed on the other rank come back bit for bit."""

import json
import os
import shutil
import subprocess
import sys

import pytest

SCRIPT = os.path.join(os.path.dirname(__file__), "mpi_balance3d.py")


@pytest.mark.mpi
@pytest.mark.skipif(shutil.which("mpirun") is None, reason="mpirun not available")
def test_cost_balanced_sphere_rves_equal_the_mesh_partition_bit_for_bit():
    """A heated box of hexahedra, one steady step: displacements, stresses and each
    point's DEM steps equal those of the mesh partition to the last bit, RVE updates
    moved between the ranks, and the same DEM steps were run in all."""
    out = subprocess.run(["mpirun", "-n", "2", sys.executable, SCRIPT], capture_output=True,
                         text=True, timeout=300, env={**os.environ, "NUMBA_NUM_THREADS": "1"})
    assert out.returncode == 0, out.stdout + out.stderr
    line = [ln for ln in out.stdout.splitlines() if ln.startswith("RESULT ")]
    assert line, out.stdout + out.stderr
    r = json.loads(line[-1][7:])
    assert r["size"] == 2
    assert r["u_equal"] and r["stress_equal"] and r["owner_steps_equal"], r
    assert r["moved"] > 0, r
    assert sum(r["work_cost"]) == sum(r["work_mesh"]), r
