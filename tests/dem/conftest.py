import os

import pytest

from dem_kernel import Packing, packing_path


def _load(name):
    path = packing_path(name)
    if not os.path.exists(path):
        pytest.skip(f"{name} missing: run python -m dem_kernel.make_packings")
    return Packing.load(path)


@pytest.fixture(scope="session")
def random100():
    return _load("disks_random_100_20kPa.h5")


@pytest.fixture(scope="session")
def random400():
    return _load("disks_random_400_20kPa.h5")


@pytest.fixture(scope="session")
def square400():
    return _load("square_400_100kPa.h5")



@pytest.fixture(scope="session")
def spheres500():
    return _load("spheres_random_500_20kPa.h5")
