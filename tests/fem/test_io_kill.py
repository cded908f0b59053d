"""Steps written survive a kill: the XDMF (.xdmf + .h5) and the Gauss-point HDF5 file
are complete after every written step (fe2dem.io closes them after each)."""

import signal
import subprocess
import sys
from pathlib import Path

import h5py
import pytest

from test_io import read_xdmf

pytest.importorskip("dolfinx")
SCRIPT = Path(__file__).with_name("killed_run.py")
FIELDS = ("T", "u", "sigma_xx", "sigma_yy", "sigma_xy", "volumetric_strain", "shear_strain")


def kill_run(path: Path, n_steps: int, how: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), str(path), str(n_steps), how],
                          capture_output=True, text=True, timeout=120,
                          cwd=SCRIPT.parents[2])


def assert_steps_readable(path: Path, n_written: int) -> None:
    """Every one of the ``n_written`` steps is listed in the .xdmf, and all its data
    (XDMF .h5 and Gauss-point .h5) reads back."""
    points, series = read_xdmf(str(path) + ".xdmf")      # reads every dataset it lists
    assert points.shape == (12, 2)
    for name in FIELDS:
        times = [t for t, *_ in series[name]]
        assert times == pytest.approx([0.02 * k for k in range(n_written)]), name
    with h5py.File(str(path) + "_gauss.h5", "r") as f:
        assert sorted(f) == ["coordinates"] + [f"step_{k:06d}" for k in range(n_written)]
        for k in range(n_written):
            g = f[f"step_{k:06d}"]
            assert g.attrs["t"] == pytest.approx(0.02 * k)
            assert g["stress"][...].shape == (20, 2, 2)
            assert g["temperature"][...].shape == (20,)


def test_sigkill_mid_run_keeps_every_written_step(tmp_path):
    proc = kill_run(tmp_path / "bar", 3, "KILL")
    assert proc.returncode == -signal.SIGKILL, proc.stderr[-2000:]
    assert_steps_readable(tmp_path / "bar", 4)           # the initial state + 3 steps


def test_sigterm_during_a_write_ends_the_run_after_it(tmp_path):
    """SIGTERM arriving inside a step's write is held back until both files are closed:
    the run ends with that step complete."""
    proc = kill_run(tmp_path / "bar", 2, "TERM-WRITE")
    assert proc.returncode == -signal.SIGTERM, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "not killed" not in proc.stdout
    assert_steps_readable(tmp_path / "bar", 4)           # initial + 2 + the one being written
