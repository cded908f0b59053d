"""The hollow disk under mpirun -n 2 gives the serial errors to round-off."""

import json
import os
import shutil
import subprocess
import sys

import pytest

SCRIPT = os.path.join(os.path.dirname(__file__), "mpi_hollow_disk.py")


def _run(cmd):
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    line = [ln for ln in out.stdout.splitlines() if ln.startswith("RESULT ")]
    assert line, out.stdout + out.stderr
    return json.loads(line[-1][7:])


@pytest.mark.mpi
@pytest.mark.skipif(shutil.which("mpirun") is None, reason="mpirun not available")
def test_hollow_disk_two_processes(tmp_path):
    serial = _run([sys.executable, SCRIPT, str(tmp_path / "serial")])
    parallel = _run(["mpirun", "-n", "2", sys.executable, SCRIPT, str(tmp_path / "par")])
    assert serial["size"] == 1 and parallel["size"] == 2
    assert parallel["n_points"] == serial["n_points"] == parallel["h5_points"]
    assert parallel["h5_stress_min"] == pytest.approx(serial["h5_stress_min"], rel=1e-9)
    assert parallel["iterations"] == serial["iterations"] == 1
    assert serial["p_inner"] == pytest.approx(-2e4, rel=1e-4)     # curved: w ~ n
    assert serial["u_inner"] > 0 and serial["u_outer"] > 0
    for k in ("T", "sigma_r", "sigma_theta", "sigma_rtheta", "u", "bar_T", "bar_u", "bar_sigma",
              "u_inner", "u_outer", "p_inner"):
        assert parallel[k] == pytest.approx(serial[k], rel=1e-6, abs=1e-12), (k, serial, parallel)
