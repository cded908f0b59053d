"""fe2dem installs as a package: after a (non-editable) ``pip install``, a user script
outside the checkout imports ``fe2dem``, ``dem_kernel`` and ``meshes`` from the installed
copy, finds the shipped packings and runs a small hollow-disk scene correctly.

The install needs no network: a venv that sees the system packages (DOLFINx, NumPy, ...)
and ``--no-deps --no-build-isolation --no-index`` with the system's setuptools.
"""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("dolfinx")
REPO = Path(__file__).resolve().parents[2]
SOURCES = ("pyproject.toml", "README.md", "fe2dem", "dem_kernel", "meshes")

USER_SCRIPT = r'''
import json
import numpy as np
import fe2dem, dem_kernel, meshes
from fe2dem import Scene, ThermoElastic, Temperature, Pressure, analytical
from fe2dem import HeatOptions, TimeStepping
from meshes import hollow_disk
from dem_kernel import Packing, packing_path

mesh, _, facets = hollow_disk.build(4, 16, order=2)
T0, p, E, nu, beta = 50.0, 2e4, 8.8e6, 0.372, 1e-4
scene = Scene(mesh, facets, ThermoElastic(E, nu, beta, initial_stress=-p),
              heat_options=HeatOptions(mode="steady"), stepping=TimeStepping(verbose=False),
              thermal_bcs=[Temperature(hollow_disk.INNER, T0), Temperature(hollow_disk.OUTER, 0.0)],
              mechanical_bcs=[Pressure(hollow_disk.INNER, p), Pressure(hollow_disk.OUTER, p)])
scene.step()
r = np.linalg.norm(scene.gauss_points(), axis=1)
T_err = np.max(np.abs(scene.T_gauss - analytical.hollow_disk_temperature(r, T0))) / T0
pts = np.array([[5.0, 0.0], [0.0, 2.0]])
u = scene.displacement_at(pts)
u_r = np.einsum("ij,ij->i", u, pts / np.linalg.norm(pts, axis=1)[:, None])
u_exact = analytical.hollow_disk_displacement(np.linalg.norm(pts, axis=1), T0, E, nu, beta)
packing = packing_path("disks_random_100_20kPa.h5")
print(json.dumps({"files": [m.__file__ for m in (fe2dem, dem_kernel, meshes)],
                  "packing": packing, "grains": len(Packing.load(packing).radius),
                  "T_err": float(T_err),
                  "u_err": float(np.max(np.abs(u_r - u_exact) / np.abs(u_exact)))}))
'''


def copy_sources(dest: Path) -> Path:
    """The files the package is built from, copied so that the build writes nothing into
    the checkout (a local pip build leaves build/ and *.egg-info beside the sources)."""
    dest.mkdir(parents=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for name in SOURCES:
        src = REPO / name
        if src.is_dir():
            shutil.copytree(src, dest / name, ignore=ignore)
        else:
            shutil.copy2(src, dest / name)
    return dest


def check(cmd, **kw):
    proc = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)
    assert proc.returncode == 0, f"{cmd}:\n{proc.stdout}\n{proc.stderr}"
    return proc


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(python of a venv with fe2dem installed, that venv's folder)."""
    for module in ("setuptools", "pip", "venv"):
        if subprocess.run([sys.executable, "-c", f"import {module}"]).returncode:
            pytest.skip(f"no {module} for {sys.executable}: nothing to build/install with "
                        "offline (Debian: python3-setuptools, python3-pip, python3-venv)")
    base = tmp_path_factory.mktemp("install")
    src = copy_sources(base / "src")
    venv = base / "venv"
    check([sys.executable, "-m", "venv", "--system-site-packages", venv])
    python = venv / "bin" / "python"
    check([python, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation",
           "--no-index", src], timeout=300)
    return python, venv


def test_installed_package_runs_a_scene_outside_the_checkout(installed, tmp_path):
    python, venv = installed
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    script = tmp_path / "user_scene.py"
    script.write_text(USER_SCRIPT)
    out = check([python, script], cwd=tmp_path, env=env, timeout=300).stdout
    result = json.loads(out.strip().splitlines()[-1])
    for f in result["files"] + [result["packing"]]:
        assert Path(f).resolve().is_relative_to(venv.resolve()), f
    assert result["grains"] == 100
    assert result["T_err"] < 0.02          # Eq. 28 on a 4 x 16 curved mesh
    assert result["u_err"] < 0.02          # radial displacement against Eq. 29's
