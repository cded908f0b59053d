"""Output for ParaView (XDMF) and raw Gauss-point data (HDF5).

* ``<path>.xdmf`` (+ ``.h5``): per written step the temperature ``T`` and displacement
  ``u`` (interpolated into Lagrange of the mesh's geometry degree, as XDMF requires) and
  every Gauss-point field as *named scalar* cell functions (DG0, the cell average with the
  Gauss weights): ``sigma_xx, sigma_yy, sigma_xy`` and the material outputs (tensors as
  ``name_xx, name_yy, name_xy``). No 2x2 tensors are written: DOLFINx 0.9 writes them in
  a layout ParaView misreads (ENVIRONMENT.md).
* ``<path>_gauss.h5`` (h5py, rank 0): ``coordinates`` (N, d) of all Gauss points
  (gathered, rank-major), and a group ``step_000000`` ... per written step with attribute
  ``t`` and datasets ``stress`` (N, d, d), ``temperature`` (N,), and each material output.

Both files are closed after every written step and reopened in append mode for the next
one (DOLFINx's ``XDMFFile(..., "a")`` adds the functions to the existing time series of
the mesh written first). An HDF5 file left open by a killed process is unreadable ("bad
object header version number") and takes every step with it; closed after each step,
the files hold every step written so far whenever the run stops. SIGTERM and Ctrl-C
arriving during a write are held back until the files are closed
(:mod:`fe2dem.signals`); only a SIGKILL landing inside the write itself (a
few milliseconds per step) can still damage a file. Closing and reopening costs under
1.5 ms per written step (measured over 50 steps: the paper's 400-cell hollow disk 5.5 ->
5.6 ms per written step, the 64-cell column 4.5 -> 5.2 ms).
"""

from __future__ import annotations

import numpy as np
from dolfinx import fem, io as dio

from .signals import deferred_signals
from .spaces import Spaces


def _components(name: str, value: np.ndarray, n: int) -> dict[str, np.ndarray]:
    v = np.asarray(value, dtype=float)
    if v.shape == (n,):
        return {name: v}
    if v.ndim == 2 and v.shape[1] in (2, 3):
        return {f"{name}_{'xyz'[i]}": v[:, i] for i in range(v.shape[1])}
    if v.ndim == 3 and v.shape[1] == v.shape[2] and v.shape[1] in (2, 3):
        d = v.shape[1]
        out = {f"{name}_{'xyz'[i] * 2}": v[:, i, i] for i in range(d)}
        for i, j in ((0, 1), (1, 2), (0, 2))[: 1 if d == 2 else 3]:
            out[f"{name}_{'xyz'[i]}{'xyz'[j]}"] = 0.5 * (v[:, i, j] + v[:, j, i])
        return out
    return {}                                    # other shapes: HDF5 only


class Output:
    """XDMF + Gauss-point HDF5 writer (collective).

    Parameters
    ----------
    path : str or Path
        Path without extension.
    spaces : Spaces
    gauss_hdf5 : bool
        Also write the raw Gauss-point values.
    """

    def __init__(self, path, spaces: Spaces, gauss_hdf5: bool = True):
        self.spaces = spaces
        self.path = str(path)
        mesh = spaces.mesh
        self.comm = mesh.comm
        gdeg = mesh.geometry.cmap.degree
        self._W = fem.functionspace(mesh, ("Lagrange", gdeg))
        self._V = fem.functionspace(mesh, ("Lagrange", gdeg, (mesh.geometry.dim,)))
        self._DG0 = fem.functionspace(mesh, ("DG", 0))
        self._T = fem.Function(self._W, name="T")
        self._u = fem.Function(self._V, name="u")
        self._cell_fields: dict[str, fem.Function] = {}
        with deferred_signals(), dio.XDMFFile(self.comm, self.path + ".xdmf", "w") as xdmf:
            xdmf.write_mesh(mesh)
        w = spaces.gauss_weights().reshape(spaces.n_cells, spaces.points_per_cell)
        self._w = w / w.sum(axis=1, keepdims=True)
        self._dg_dofs = self._DG0.dofmap.list[: spaces.n_cells, 0]
        self.gauss_hdf5 = bool(gauss_hdf5)
        if gauss_hdf5:
            coords = self._gather(spaces.gauss_points())
            if self.comm.rank == 0:
                with deferred_signals(), self._gauss_file("w") as h5:
                    h5.create_dataset("coordinates", data=coords)
        self.n_written = 0
        self.closed = False
        self.comm.barrier()           # the files exist before any rank reopens them

    def _gauss_file(self, mode: str):
        import h5py
        return h5py.File(self.path + "_gauss.h5", mode)

    def _gather(self, a: np.ndarray):
        parts = self.comm.gather(np.ascontiguousarray(a), root=0)
        return np.concatenate(parts, axis=0) if self.comm.rank == 0 else None

    def cell_average(self, values: np.ndarray) -> np.ndarray:
        """Gauss-weighted cell averages of point values (n_points,) -> (n_cells,)."""
        s = self.spaces
        return np.sum(self._w * np.asarray(values).reshape(s.n_cells, s.points_per_cell), axis=1)

    def write(self, t: float, T: fem.Function, u: fem.Function, stress: np.ndarray,
              fields: dict[str, np.ndarray] | None = None,
              temperature: np.ndarray | None = None) -> None:
        """Write one step: nodal T and u, Gauss-point stress and material fields.

        Collective. Both files are complete and closed again when this returns.
        """
        if self.closed:
            raise RuntimeError(f"Output {self.path}: write after close()")
        functions = self._nodal_and_cell_functions(T, u, stress, fields)
        data = {"stress": np.asarray(stress)}
        if temperature is not None:
            data["temperature"] = np.asarray(temperature)
        for k, v in (fields or {}).items():
            data[k] = np.asarray(v)
        gathered = {k: self._gather(v) for k, v in data.items()} if self.gauss_hdf5 else {}
        with deferred_signals():
            with dio.XDMFFile(self.comm, self.path + ".xdmf", "a") as xdmf:
                for f in functions:
                    xdmf.write_function(f, t)
            if self.gauss_hdf5 and self.comm.rank == 0:
                with self._gauss_file("a") as h5:
                    g = h5.create_group(f"step_{self.n_written:06d}")
                    g.attrs["t"] = t
                    for k, v in gathered.items():
                        g.create_dataset(k, data=v)
        self.n_written += 1
        self.comm.barrier()           # rank 0 has saved the XML before anyone reopens it

    def _nodal_and_cell_functions(self, T, u, stress, fields) -> list[fem.Function]:
        """T and u in the geometry's Lagrange space and the DG0 cell averages of the
        Gauss-point scalars, ready to write."""
        n = self.spaces.n_points
        self._T.interpolate(T)
        self._u.interpolate(u)
        scalars = _components("sigma", stress, n)
        for k, v in (fields or {}).items():
            scalars.update(_components(k, v, n))
        functions = [self._T, self._u]
        for name, vals in scalars.items():
            f = self._cell_fields.get(name)
            if f is None:
                f = self._cell_fields[name] = fem.Function(self._DG0, name=name)
            f.x.array[self._dg_dofs] = self.cell_average(vals)
            f.x.scatter_forward()
            functions.append(f)
        return functions

    def close(self) -> None:
        """End the output (the files are already closed after every step)."""
        self.closed = True

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
