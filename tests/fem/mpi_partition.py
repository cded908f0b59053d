"""Hollow-disk partitions under mpirun: per-rank cell counts, radii and angles as JSON
(rank 0); run by test_mpi.py."""

import json

import numpy as np
from dolfinx.mesh import compute_midpoints
from mpi4py import MPI

from meshes import hollow_disk

comm = MPI.COMM_WORLD
out = {"size": comm.size}
for partition in ("sectors", "graph"):
    mesh, _, ft = hollow_disk.build(4, 16, order=2, partition=partition)
    n = mesh.topology.index_map(2).size_local
    mid = compute_midpoints(mesh, 2, np.arange(n, dtype=np.int32))
    angle = np.sort(np.arctan2(mid[:, 1], mid[:, 0]))
    inner = int(np.sum(ft.values[ft.indices < mesh.topology.index_map(1).size_local]
                       == hollow_disk.INNER))
    out[partition] = {
        "cells": comm.allgather(int(n)),
        "mean_r": comm.allgather(float(np.hypot(mid[:, 0], mid[:, 1]).mean())),
        "angles": comm.allgather(angle.tolist()),
        "inner_facets": comm.allreduce(inner),
    }
if comm.rank == 0:
    print("RESULT " + json.dumps(out))
