"""Numba threads per process: the cores this process may use, shared with the other MPI
ranks on its node.

Numba starts as many threads as the machine has cores. Under ``mpirun -n N`` every rank
would do so, and N ranks x all cores oversubscribe the node; Open MPI also binds each
rank to its own core(s), so the extra threads of a rank queue on one core (measured:
the paper's hollow disk at T0 = 50 on 2 ranks, load step 11.8 s with 2 threads per rank,
10.5 s with 1). ``dem_kernel`` therefore sets, at import and unless
``NUMBA_NUM_THREADS`` is set, as many threads as :func:`default_threads` gives.
"""
from __future__ import annotations

import os

# launcher variables giving the number of ranks on this node
_LOCAL_SIZE_VARS = ("OMPI_COMM_WORLD_LOCAL_SIZE", "MPI_LOCALNRANKS", "PMI_LOCAL_SIZE",
                    "SLURM_NTASKS_PER_NODE")


def default_threads(environ=None, affinity: int | None = None, cpus: int | None = None,
                    cap: int | None = None) -> int:
    """Threads for this process: the cores in its affinity mask; if it may use every
    core of the node (not bound by the launcher), those divided by the ranks on the
    node. Never more than ``cap`` (Numba's maximum) and never fewer than 1. The
    arguments override the process's own values (for tests)."""
    env = os.environ if environ is None else environ
    if cpus is None:
        cpus = os.cpu_count() or 1
    if affinity is None:
        affinity = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else cpus
    if cap is None:
        import numba
        cap = numba.config.NUMBA_NUM_THREADS
    threads = affinity
    if affinity >= cpus:                       # not bound: share the node's cores
        for var in _LOCAL_SIZE_VARS:
            try:
                local = int(env.get(var, "").split("(")[0])
            except ValueError:
                continue
            if local > 0:
                threads = affinity // local
                break
    return max(1, min(threads, cap))


def set_default_threads() -> int:
    """Apply :func:`default_threads` unless ``NUMBA_NUM_THREADS`` is set; returns the
    number of threads in use."""
    import numba
    if "NUMBA_NUM_THREADS" not in os.environ:
        numba.set_num_threads(default_threads())
    return numba.get_num_threads()
