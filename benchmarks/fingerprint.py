"""Fingerprint of the DEM kernel's results, for refactors that must not change them.

    python benchmarks/fingerprint.py > before.txt      # on the old commit
    python benchmarks/fingerprint.py > after.txt       # on the new one
    diff before.txt after.txt                          # empty: bit for bit

Three small batches (100-disk, 400-ellipse and 500-sphere RVEs, mu = 0.5) go through
what a macro Newton loop does with them: apply from the committed state, commit, apply
again from the committed and then from the trial state (warm start), share a trial
(``copy_trial``) and commit. Printed per batch: short SHA-1 digests of the stresses,
tangents, DEM step counts, committed response and outputs, and the batch's bytes.

Each version runs the kernels compiled from its own sources: Numba's cache does not
see edits in functions inlined from other files, so dem_kernel keeps its cache in a
folder keyed by a hash of its sources (``dem_kernel/numba_cache.py``).
"""
from __future__ import annotations

import hashlib
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from dem_kernel import DEMParams, Packing, make_batch, packing_path  # noqa: E402

PACKINGS = ("disks_random_100_20kPa.h5", "ellipses_random_400_20kPa.h5",
            "spheres_random_500_20kPa.h5")


def digest(a) -> str:
    return hashlib.sha1(np.ascontiguousarray(a).tobytes()).hexdigest()[:12]


def fingerprint(name: str, rng) -> str:
    pk = Packing.load(packing_path(name))
    b = make_batch(pk, 3, DEMParams(mu=0.5))
    d = pk.dim
    g = 1e-4 * rng.standard_normal((3, d, d))
    T = 293.15 + np.array([0.0, 5.0, -3.0])
    r1 = b.apply(g, T)
    b.commit()
    r2 = b.apply(0.5 * g, T + 1)
    r3 = b.apply(0.6 * g, T + 1, start="trial")
    b.copy_trial([0], [2])
    b.commit()
    o = b.outputs()
    parts = [r1.stress, r1.tangent, r2.stress, r3.stress, r3.steps,
             b.committed_response().stress, o["void_ratio"], o["fabric"]]
    return " ".join([name, *map(digest, parts), str(b.memory_bytes())])


def main() -> None:
    rng = np.random.default_rng(0)
    for name in PACKINGS:
        print(fingerprint(name, rng), flush=True)


if __name__ == "__main__":
    main()
