# fe2dem on Debian 13 (trixie): DOLFINx 0.9 and the rest of the stack from Debian's packages.
FROM debian:trixie-slim

ENV DEBIAN_FRONTEND=noninteractive \
    OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 \
    OMPI_MCA_rmaps_base_oversubscribe=1 PRTE_MCA_rmaps_default_mapping_policy=:oversubscribe \
    NUMBA_CACHE_DIR=/var/cache/numba MPLBACKEND=Agg

RUN apt-get update && apt-get install -y --no-install-recommends \
        python3-dolfinx python3-numba python3-gmsh python3-h5py python3-pyvista \
        python3-pytest python3-mpi4py python3-petsc4py python3-pip python3-matplotlib \
        python3-meshio python3-scipy python3-psutil python3-setuptools xvfb xauth \
        openmpi-bin procps python-is-python3 \
    && rm -rf /var/lib/apt/lists/* && mkdir -p /var/cache/numba

WORKDIR /opt/fe2dem
COPY . .
RUN pip install --no-deps --no-build-isolation --break-system-packages -e .

CMD ["python3", "demos/hollow_disk.py"]
