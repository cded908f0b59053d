"""Numba threads per process (dem_kernel.threads)."""
from dem_kernel.threads import default_threads


def test_threads_follow_affinity_and_ranks_per_node():
    # serial, whole machine
    assert default_threads({}, affinity=8, cpus=8, cap=8) == 8
    # restricted by taskset / a batch system to 2 of 8 cores
    assert default_threads({}, affinity=2, cpus=8, cap=8) == 2
    # mpirun -n 4, not bound: the node's 8 cores shared
    assert default_threads({"OMPI_COMM_WORLD_LOCAL_SIZE": "4"}, affinity=8, cpus=8,
                           cap=8) == 2
    # Open MPI binding each rank to one core: one thread, whatever the rank count
    assert default_threads({"OMPI_COMM_WORLD_LOCAL_SIZE": "2"}, affinity=1, cpus=2,
                           cap=2) == 1
    # more ranks than cores, MPICH's variable, Numba's cap
    assert default_threads({"MPI_LOCALNRANKS": "16"}, affinity=8, cpus=8, cap=8) == 1
    assert default_threads({"SLURM_NTASKS_PER_NODE": "2(x3)"}, affinity=8, cpus=8,
                           cap=3) == 3
