"""Smoke tests: the FEniCSx 0.9 stack the project builds on works as fe2dem needs it.

Each test checks one capability with a result that can be wrong: a Poisson problem on
quadrilaterals with the paper's serendipity degree-2 element against an exact solution,
a quadrature-space tensor function with 2x2 Gauss points per cell, a Numba kernel, an XDMF
file read back by an independent reader, and the same Poisson error under ``mpirun -n 2``.
"""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

dolfinx = pytest.importorskip("dolfinx")
from mpi4py import MPI  # noqa: E402

HERE = Path(__file__).parent
sys.path.insert(0, str(HERE))
from poisson_s2 import solve_poisson  # noqa: E402


def test_dolfinx_version():
    major, minor = (int(x) for x in dolfinx.__version__.split(".")[:2])
    assert (major, minor) >= (0, 9)


def test_poisson_serendipity_quadrilateral_converges():
    """u = sin(pi x) sin(pi y) on the unit square: S2 gives L2 error O(h^3)."""
    e1 = solve_poisson(MPI.COMM_WORLD, 8)
    e2 = solve_poisson(MPI.COMM_WORLD, 16)
    rate = np.log2(e1 / e2)
    assert e2 < 2e-3
    assert 2.6 < rate < 3.4, rate


def test_quadrature_tensor_function_has_2x2_points_per_cell():
    import basix.ufl
    import ufl
    from dolfinx import fem, mesh

    msh = mesh.create_unit_square(MPI.COMM_SELF, 3, 2, mesh.CellType.quadrilateral)
    Qe = basix.ufl.quadrature_element(msh.basix_cell(), value_shape=(2, 2), degree=2)
    Q = fem.functionspace(msh, Qe)
    n_cells = msh.topology.index_map(2).size_local
    f = fem.Function(Q)
    assert f.x.array.size == n_cells * 4 * 4
    # Fill with x at every Gauss point and integrate: exact for a linear integrand.
    x = ufl.SpatialCoordinate(msh)
    expr = fem.Expression(ufl.as_matrix([[x[0], 0], [0, x[1]]]), Q.element.interpolation_points())
    f.interpolate(expr)
    dx = ufl.Measure("dx", metadata={"quadrature_degree": 2, "quadrature_scheme": "default"})
    val = fem.assemble_scalar(fem.form((f[0, 0] + 2 * f[1, 1]) * dx(domain=msh)))
    assert abs(val - 1.5) < 1e-12


def test_numba_kernel_compiles_and_runs_in_parallel():
    import numba

    @numba.njit(parallel=True, cache=False)
    def pair_sum(x):
        s = np.zeros(x.shape[0])
        for i in numba.prange(x.shape[0]):
            for j in range(x.shape[0]):
                s[i] += (x[i] - x[j]) ** 2
        return s

    x = np.linspace(0.0, 1.0, 200)
    ref = ((x[:, None] - x[None, :]) ** 2).sum(axis=1)
    assert np.allclose(pair_sum(x), ref)
    assert os.environ.get("NUMBA_CACHE_DIR"), "in-env must give Numba a writable cache"
    assert os.access(os.environ["NUMBA_CACHE_DIR"], os.W_OK)


def test_xdmf_written_and_read_back_independently(tmp_path):
    import h5py
    from dolfinx import fem, io, mesh

    msh = mesh.create_unit_square(MPI.COMM_SELF, 4, 4, mesh.CellType.quadrilateral)
    V = fem.functionspace(msh, ("Lagrange", 1))
    u = fem.Function(V, name="T")
    u.interpolate(lambda x: 3.0 * x[0] + x[1])
    path = tmp_path / "field.xdmf"
    with io.XDMFFile(msh.comm, path, "w") as f:
        f.write_mesh(msh)
        f.write_function(u, 0.0)
    with h5py.File(path.with_suffix(".h5"), "r") as h5:
        geom = h5["Mesh/mesh/geometry"][()]
        (key,) = h5["Function/T"].keys()
        vals = h5[f"Function/T/{key}"][()].ravel()
    assert np.allclose(vals, 3.0 * geom[:, 0] + geom[:, 1])


@pytest.mark.mpi
def test_poisson_two_ranks_gives_serial_error():
    serial = solve_poisson(MPI.COMM_SELF, 8)
    out = subprocess.run(["mpirun", "-n", "2", sys.executable, str(HERE / "poisson_s2.py"), "8"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    err = float(out.stdout.strip().splitlines()[-1].split("=")[1])
    assert abs(err - serial) < 1e-12 * max(1.0, serial) + 1e-14


def test_numba_cache_is_reused_between_processes(tmp_path):
    """A cached kernel compiled by one process is loaded, not recompiled, by the next."""
    mod = tmp_path / "cached_kernel.py"
    mod.write_text(
        "import numba, numpy as np\n"
        "@numba.njit(cache=True)\n"
        "def axpy(a, x, y):\n"
        "    return a * x + y\n"
        "axpy(2.0, np.ones(3), np.ones(3))\n"
        "print(sum(axpy.stats.cache_hits.values()))\n")
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    runs = [subprocess.run([sys.executable, str(mod)], capture_output=True, text=True,
                           env=env, cwd=tmp_path, timeout=120) for _ in range(2)]
    for r in runs:
        assert r.returncode == 0, r.stderr
    assert [int(r.stdout.split()[-1]) for r in runs] == [0, 1]
