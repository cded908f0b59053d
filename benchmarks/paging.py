"""Idle RVEs kept on disk (paper §2.3.4): memory of a file-backed batch of 400-disk RVEs
during set-up, after a load step and after ``RVEBatch.page_out``, and the cost of
reading the states back.

    python benchmarks/paging.py [--n-rve 1024] [--storage DIR]

Each mode runs in its own process: "memory" (the default batch) and "file"
(``storage=DIR``: the set-up pages every chunk out as it goes). Both then run a load
step (1e-3 compression + shear, 25 K), commit, page everything out (a no-op in memory)
and run a second step that reads every state back. Printed: RSS growth over the
process's baseline after set-up, after the first step and after ``page_out``, and the
wall time of both steps. Writes ``benchmarks/results/paging.csv``.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from _runner import write_csv  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"


def rss() -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    return 0


def measure(n: int, storage: str | None) -> dict:
    import dem_kernel
    from dem_kernel import DEMParams, RVEBatch
    pk = dem_kernel.Packing.load(dem_kernel.packing_path("disks_random_400_20kPa.h5"))
    g = np.zeros((n, 2, 2))
    g[:, 0, 0] = -1e-3
    g[:, 0, 1] = 5e-4
    T = np.full(n, 25.0)
    prm = DEMParams(ftol=1e-3, strain_per_step=1e-4)
    RVEBatch.from_packing(pk, 2, prm).apply(g[:2], T[:2])          # compile / load cache
    base = rss()
    b = RVEBatch.from_packing(pk, n, prm, storage=storage)
    setup = rss() - base
    t = time.perf_counter()
    b.apply(g, T)
    b.commit()
    step1 = time.perf_counter() - t
    after_step = rss() - base
    released = b.page_out()
    after_page_out = rss() - base
    t = time.perf_counter()
    r = b.apply(1.5 * g, T)
    step2 = time.perf_counter() - t
    return dict(mode="file" if storage else "memory", n_rve=n, particles=b.n_particles,
                batch_MB=round(b.memory_bytes() / 1e6, 1), rss_setup_MB=round(setup / 1e6, 1),
                rss_after_step_MB=round(after_step / 1e6, 1),
                released_MB=round(released / 1e6, 1),
                rss_after_page_out_MB=round(after_page_out / 1e6, 1),
                step1_s=round(step1, 3), step2_s=round(step2, 3),
                dem_steps_step2=int(r.steps.sum()))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-rve", type=int, default=1024)
    ap.add_argument("--storage", default=None, help="folder of the backing files (default: "
                                                    "a temporary folder next to the repo)")
    ap.add_argument("--mode", choices=("memory", "file"), default=None,
                    help=argparse.SUPPRESS)              # one measurement (subprocess)
    args = ap.parse_args()
    if args.mode:
        print(json.dumps(measure(args.n_rve, args.storage if args.mode == "file" else None)))
        return
    rows = []
    with tempfile.TemporaryDirectory(dir=Path(__file__).resolve().parents[2]) as tmp:
        for mode in ("memory", "file"):
            out = subprocess.run([sys.executable, __file__, "--mode", mode, "--n-rve",
                                  str(args.n_rve), "--storage", args.storage or tmp],
                                 capture_output=True, text=True, check=True)
            row = json.loads(out.stdout.strip().splitlines()[-1])
            rows.append(row)
            print(", ".join(f"{k}={v}" for k, v in row.items()), flush=True)
    write_csv(RESULTS / "paging.csv", rows)


if __name__ == "__main__":
    main()
