"""RVE packings: the ``Packing`` record, its validation and HDF5 save/load.

The generators (lattices, random packings consolidated by a servo on an ``RVEBatch``)
are in :mod:`dem_kernel.generate`; this module imports nothing that runs DEM.
"""
from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field

import numpy as np

from .cell import check_cell
from .cell3d import check_cell3

KINDS = ("disk", "superellipse", "sphere")


@dataclass(repr=False)
class Packing:
    """One RVE at the reference temperature.

    Parameters
    ----------
    cell : (2, 2) float
        Cell matrix, m; columns are the periodic cell vectors.
    positions : (n, 2) float
        Particle centres (Cartesian), m.
    radius : (n,) float
        Disk radius, or semi-axis ``rx`` (body x axis) of a superellipse, m.
    orientation : (n,) float
        Angle of the body x axis, rad.
    z_p : float
        Out-of-plane thickness, m (V = cell area * z_p).
    kind : {"disk", "superellipse"}
    ry, eps : (n,) float or None
        Second semi-axis (m) and squareness (Eq. 23) of superellipses.
    pairs : (m, 2) int or None
        Contact pairs (i < j) with tangential history ``ft`` (m,) N.
    meta : dict
        Provenance: target stress, friction of preparation, seed, kn, kt, ...
    dim : {2, 3} or None
        Dimension; ``None``: from the shape of ``cell`` (files without it are 2D).
        3D packings hold spheres (``kind="sphere"``): ``cell`` (3, 3), ``positions``
        (n, 3), ``orientation`` (n, 3) rotation vectors (unused by the forces),
        ``ft`` (m, 3); ``z_p`` is unused.
    """

    cell: np.ndarray
    positions: np.ndarray
    radius: np.ndarray
    orientation: np.ndarray | None = None
    z_p: float = 0.125
    kind: str = "disk"
    ry: np.ndarray | None = None
    eps: np.ndarray | None = None
    pairs: np.ndarray | None = None
    ft: np.ndarray | None = None
    meta: dict = field(default_factory=dict)
    dim: int | None = None

    def __post_init__(self):
        self.cell = np.array(self.cell, dtype=float)
        self.positions = np.array(self.positions, dtype=float)
        self.radius = np.array(self.radius, dtype=float)
        if self.dim is None:
            self.dim = 3 if self.cell.shape == (3, 3) else 2
        self.dim = int(self.dim)
        if self.dim == 3 and self.kind == "disk":
            self.kind = "sphere"
        n = self.radius.shape[0] if self.radius.ndim == 1 else -1
        if self.orientation is None:
            self.orientation = np.zeros((max(n, 0), 3) if self.dim == 3 else max(n, 0))
        self.orientation = np.array(self.orientation, dtype=float)
        if self.kind == "superellipse":
            if self.ry is None:
                self.ry = self.radius.copy()
            if self.eps is None:
                self.eps = np.ones_like(self.radius)
            self.ry = np.array(self.ry, dtype=float)
            self.eps = np.array(self.eps, dtype=float)
        if self.pairs is None:
            self.pairs = np.zeros((0, 2), dtype=np.int64)
            self.ft = None
        self.pairs = np.array(self.pairs, dtype=np.int64).reshape(-1, 2)
        ft_shape = (len(self.pairs), 3) if self.dim == 3 else len(self.pairs)
        self.ft = np.zeros(ft_shape) if self.ft is None else np.array(self.ft, float)
        if self.dim == 3:
            self.ft = self.ft.reshape(-1, 3)
        self.validate()

    # ------------------------------------------------------------------ checks
    def validate(self) -> None:
        """Raise ``ValueError`` on an inconsistent or non-physical packing."""
        if self.kind not in KINDS:
            raise ValueError(f"kind must be one of {KINDS}, got {self.kind!r}")
        d = self.dim
        if d not in (2, 3) or (d == 3) != (self.kind == "sphere"):
            raise ValueError(f"dim must be 2 (disks, superellipses) or 3 (spheres), got "
                             f"dim={d!r} with kind={self.kind!r}")
        if self.cell.shape != (d, d):
            raise ValueError(f"cell must have shape ({d}, {d}), got {self.cell.shape}")
        (check_cell3 if d == 3 else check_cell)(self.cell)
        if self.radius.ndim != 1 or self.radius.size == 0:
            raise ValueError("radius must be a non-empty 1D array")
        n = self.radius.size
        if self.positions.shape != (n, d):
            raise ValueError(f"positions must have shape ({n}, {d}), got {self.positions.shape}")
        o_shape = (n, 3) if d == 3 else (n,)
        if self.orientation.shape != o_shape:
            raise ValueError(f"orientation must have shape {o_shape}")
        for name in ("positions", "radius", "orientation"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise ValueError(f"{name} contains NaN or inf")
        if np.any(self.radius <= 0):
            raise ValueError("radii (semi-axes) must be positive")
        if self.kind == "superellipse":
            if self.ry.shape != (n,) or self.eps.shape != (n,):
                raise ValueError("ry and eps must have shape (n,)")
            if np.any(~np.isfinite(self.ry)) or np.any(self.ry <= 0):
                raise ValueError("semi-axes ry must be positive")
            if np.any(~(self.eps > 0)) or np.any(self.eps >= 2):
                raise ValueError("squareness eps must lie in (0, 2) (convex shapes)")
        if not (math.isfinite(self.z_p) and self.z_p > 0):
            raise ValueError("z_p must be positive")
        if len(self.pairs):
            if self.pairs.min() < 0 or self.pairs.max() >= n or np.any(self.pairs[:, 0] >= self.pairs[:, 1]):
                raise ValueError("pairs must hold particle indices with i < j")
        if self.ft.shape != ((len(self.pairs), 3) if d == 3 else (len(self.pairs),)):
            raise ValueError("ft must have one entry (3D: one vector) per pair")

    def __repr__(self) -> str:
        src = self.meta.get("generator", "user")
        return (f"Packing(kind={self.kind!r}, n={self.n}, cell={self.cell.tolist()}, "
                f"z_p={self.z_p:g}, contacts={len(self.pairs)}, generator={src!r})")

    # ------------------------------------------------------------- properties
    @property
    def n(self) -> int:
        return int(self.radius.size)

    @property
    def radii(self) -> np.ndarray:
        """Alias of ``radius`` (disk radii / semi-axes rx), m."""
        return self.radius

    @property
    def rx(self) -> np.ndarray:
        return self.radius

    @property
    def semi_axes(self) -> tuple[np.ndarray, np.ndarray]:
        if self.kind == "disk":
            return self.radius, self.radius
        return self.radius, self.ry

    def solid_area(self) -> float:
        """Sum of grain areas (3D: volumes) at the reference temperature, m^2 (m^3)."""
        if self.kind == "sphere":
            return float(4.0 / 3.0 * np.pi * np.sum(self.radius ** 3))
        if self.kind == "disk":
            return float(np.pi * np.sum(self.radius ** 2))
        from .shapes import areas
        return float(areas(self.radius, self.ry, self.eps).sum())

    def void_ratio(self) -> float:
        return float(np.linalg.det(self.cell) / self.solid_area() - 1.0)

    # --------------------------------------------------------------------- IO
    def save(self, path) -> None:
        """Write to an HDF5 file (datasets + JSON metadata attribute)."""
        import h5py
        with h5py.File(path, "w") as f:
            f.attrs["format"] = "dem_kernel.Packing/1"
            f.attrs["kind"] = self.kind
            f.attrs["dim"] = self.dim
            f.attrs["z_p"] = self.z_p
            f.attrs["meta"] = json.dumps(self.meta)
            f["cell"] = self.cell
            f["positions"] = self.positions
            f["radius"] = self.radius
            f["orientation"] = self.orientation
            if self.kind == "superellipse":
                f["ry"] = self.ry
                f["eps"] = self.eps
            f["pairs"] = self.pairs.astype(np.int32)
            f["ft"] = self.ft

    @classmethod
    def load(cls, path) -> "Packing":
        """Read a packing written by ``save``; :class:`PackingFileError` (naming the file)
        if it is missing, not HDF5, lacks a dataset or holds an invalid packing."""
        import h5py
        try:
            with h5py.File(path, "r") as f:
                kind = str(f.attrs["kind"])
                return cls(cell=f["cell"][()], positions=f["positions"][()],
                           radius=f["radius"][()], orientation=f["orientation"][()],
                           z_p=float(f.attrs["z_p"]), kind=kind,
                           ry=f["ry"][()] if "ry" in f else None,
                           eps=f["eps"][()] if "eps" in f else None,
                           pairs=f["pairs"][()], ft=f["ft"][()],
                           meta=json.loads(f.attrs["meta"]),
                           dim=int(f.attrs["dim"]) if "dim" in f.attrs else 2)
        except FileNotFoundError:
            raise PackingFileError(f"packing file {str(path)!r} not found") from None
        except KeyError as e:
            raise PackingFileError(f"packing file {str(path)!r} lacks {_missing(e)} (not "
                                   "a file written by Packing.save)") from None
        except (OSError, ValueError, TypeError) as e:
            why = " ".join(str(e).split()) or type(e).__name__
            raise PackingFileError(f"packing file {str(path)!r} is not a readable packing "
                                   f"({why})") from None


class PackingFileError(ValueError):
    """A packing file that is missing or cannot be read as a packing; the message names
    the file."""


def _missing(err: KeyError) -> str:
    """The dataset or attribute named in h5py's KeyError ("... name doesn't exist ...")."""
    text = " ".join(str(err).split())
    m = re.search(r"name='?([^'),]+)'?", text) or re.search(r"'([^']+)'", text)
    return f"{m.group(1)!r}" if m else "a dataset or attribute"
