"""dem_kernel: batched periodic 2D (disks, superellipses) and 3D (spheres) DEM RVEs for
FEM x DEM thermo-mechanics.

Pure NumPy + Numba + h5py (no DOLFINx). Public API::

    from dem_kernel import Packing, DEMParams, RVEBatch, calibrate_eta
    from dem_kernel import square_packing, random_disk_packing   # (dem_kernel.generate)
    from dem_kernel import RVEBatch3D, make_batch, fcc_packing, random_sphere_packing  # 3D
"""
from .numba_cache import use_keyed_cache as _use_keyed_cache

_use_keyed_cache()      # before any kernel is defined: a cache keyed by these sources

from .params import DEMParams  # noqa: E402
from .packing import Packing, PackingFileError
from .generate import square_packing, random_disk_packing, random_ellipse_packing
from .batch import RVEBatch, Response, stress_to_mandel, tangent_to_mandel
from .batch3d import RVEBatch3D, make_batch
from .generate3d import fcc_packing, random_sphere_packing
from .calibration import calibrate_eta
from .threads import set_default_threads

set_default_threads()      # share the node's cores between MPI ranks (threads.py)

import os as _os

PACKING_DIR = _os.path.join(_os.path.dirname(__file__), "packings")


def packing_path(name: str) -> str:
    """Path of a packing file shipped in ``dem_kernel/packings`` (e.g.
    ``"disks_random_100_20kPa.h5"``)."""
    return _os.path.join(PACKING_DIR, name)


__all__ = ["DEMParams", "Packing", "PackingFileError", "RVEBatch", "RVEBatch3D", "make_batch",
           "fcc_packing", "random_sphere_packing", "Response", "calibrate_eta",
           "square_packing", "random_disk_packing", "random_ellipse_packing",
           "stress_to_mandel", "tangent_to_mandel", "packing_path", "PACKING_DIR"]
