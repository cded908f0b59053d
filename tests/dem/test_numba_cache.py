"""Numba's cache of dem_kernel is keyed by the package's sources (dem_kernel.numba_cache).

Numba checks only a cached function's own file: a kernel that inlines a function from
another file keeps running the old code after that file changed. The first test shows
that failure of Numba on a two-file package and that the keyed folder cures it; the
others pin the key and the folder that the imported package really uses.
"""
from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numba
import pytest

import dem_kernel
from dem_kernel import numba_cache
from dem_kernel.batch_kernels import relax_batch

CALLER = """
from numba import njit
from .callee import value

@njit(cache=True)
def caller():
    return value()
"""
CALLEE = """
from numba import njit

@njit(cache=True, inline="always")
def value():
    return {v}
"""
RUN = """
import sys
from pathlib import Path
import numba
import pytest
sys.path.insert(0, sys.argv[1])
if sys.argv[2] == "keyed":
    from dem_kernel.numba_cache import source_key
    numba.config.CACHE_DIR = str(Path(sys.argv[3]) / ("numba-" + source_key(Path(sys.argv[1]) / "pkg")))
else:
    numba.config.CACHE_DIR = sys.argv[3]
from pkg.caller import caller
print(caller())
"""


def _run(root: Path, mode: str, cache: Path) -> int:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(Path(dem_kernel.__file__).parents[1]),
                                                       os.environ.get("PYTHONPATH", "")]))
    out = subprocess.run([sys.executable, "-c", RUN, str(root), mode, str(cache)], env=env,
                         capture_output=True, text=True, check=True)
    return int(out.stdout.split()[-1])


def test_an_edited_callee_is_stale_in_numbas_cache_but_not_in_a_keyed_one(tmp_path):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "caller.py").write_text(textwrap.dedent(CALLER))
    results = {}
    for mode in ("plain", "keyed"):
        cache = tmp_path / f"cache_{mode}"
        (pkg / "callee.py").write_text(textwrap.dedent(CALLEE.format(v=1)))
        first = _run(tmp_path, mode, cache)
        time.sleep(0.01)
        (pkg / "callee.py").write_text(textwrap.dedent(CALLEE.format(v=22)))
        results[mode] = (first, _run(tmp_path, mode, cache))
    assert results["plain"] == (1, 1), "Numba itself now sees edited callees"
    assert results["keyed"] == (1, 22)


def test_the_key_follows_every_source_file(tmp_path):
    for name, text in (("a.py", "x = 1\n"), ("b.py", "y = 2\n")):
        (tmp_path / name).write_text(text)
    k0 = numba_cache.source_key(tmp_path)
    assert numba_cache.source_key(tmp_path) == k0 and len(k0) == 16
    (tmp_path / "b.py").write_text("y = 3\n")
    k1 = numba_cache.source_key(tmp_path)
    (tmp_path / "c.py").write_text("")
    assert len({k0, k1, numba_cache.source_key(tmp_path)}) == 3
    (tmp_path / "notes.txt").write_text("not a source")
    assert numba_cache.source_key(tmp_path) == numba_cache.source_key(tmp_path)


def test_the_imported_kernels_cache_in_the_folder_of_their_sources():
    folder = Path(numba.config.CACHE_DIR)
    assert folder.name == "numba-" + numba_cache.source_key()
    if os.environ.get("NUMBA_CACHE_DIR"):
        assert folder.parent == Path(os.environ["NUMBA_CACHE_DIR"])
    assert Path(relax_batch._cache._cache_path).is_relative_to(folder)


def test_prune_removes_only_other_folders_unused_for_days(tmp_path):
    names = ["numba-aaaa", "numba-bbbb", "numba-cccc", "other"]
    for n in names:
        (tmp_path / n).mkdir()
    old = time.time() - 2 * numba_cache.STALE_DAYS * 86400
    for n in ("numba-aaaa", "numba-bbbb", "other"):
        os.utime(tmp_path / n, (old, old))
    removed = numba_cache.prune(tmp_path, keep="numba-aaaa")
    assert [p.name for p in removed] == ["numba-bbbb"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["numba-aaaa", "numba-cccc", "other"]


def test_cache_root_prefers_numba_cache_dir(tmp_path):
    assert numba_cache.cache_root({"NUMBA_CACHE_DIR": str(tmp_path / "c")}) == tmp_path / "c"
    assert numba_cache.cache_root({}) in (numba_cache.PACKAGE / "__pycache__",
                                          Path.home() / ".cache" / "fe2dem")


RVE_RUN = """
import hashlib, sys, warnings
import numpy as np
from dem_kernel import DEMParams, Packing, make_batch, packing_path
warnings.simplefilter("ignore")
p = Packing.load(packing_path(sys.argv[1]))
b = make_batch(p, 2, DEMParams(mu=0.5))
d = b.dim
g = 1e-4 * np.random.default_rng(0).standard_normal((2, d, d))
r = b.apply(g, np.array([3.0, -2.0]))
b.commit()
r2 = b.apply(0.5 * g, np.array([4.0, -1.0]))
print(hashlib.sha1(np.concatenate([r.stress.ravel(), r2.stress.ravel(),
                                   b.trial.s.ravel()]).tobytes()).hexdigest())
"""


@pytest.mark.slow
@pytest.mark.parametrize("packing", ["ellipses_random_400_20kPa.h5", "disks_random_400_20kPa.h5",
                                     "spheres_random_500_20kPa.h5"])
def test_rve_bits_do_not_depend_on_the_cache(tmp_path, packing):
    """An RVE update gives the same bits in a process that compiles the kernels and in
    one that loads them from Numba's cache. Two fresh processes in a new cache folder:
    the first compiles, the second loads (about a minute each shape).

    What broke it (each found by this test): fast-math flags on the superellipse
    geometry; reductions vectorised under ``reassoc`` in the grain passes (likely: the
    copies of a function compiled alone and inside its callers sum in different orders;
    the kernels now sum with ``integrate.tree_sum``); "contract" (FMA) in the SIMD grain
    loops; a disk scatter without its branch on open pairs, its sums in the fast-math
    force loop."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"),
               PYTHONPATH=os.pathsep.join([str(Path(dem_kernel.__file__).parents[1]),
                                           os.environ.get("PYTHONPATH", "")]))
    digests = []
    for _ in range(2):
        out = subprocess.run([sys.executable, "-c", RVE_RUN, packing], env=env,
                             capture_output=True, text=True, check=True)
        digests.append(out.stdout.split()[-1])
    assert any((tmp_path / "cache").rglob("*.nbi")), "nothing was cached"
    assert digests[0] == digests[1]
