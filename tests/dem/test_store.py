"""File-backed RVE states (dem_kernel.store, paper §2.3.4): same results bit for bit,
and the memory of paged-out RVEs is released and read back intact."""
import os

import numpy as np
import pytest

from dem_kernel import DEMParams, RVEBatch


def _rss():
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    raise RuntimeError("no VmRSS")


def _load(n):
    g = np.zeros((n, 2, 2))
    g[:, 0, 0] = -2e-4
    g[:, 0, 1] = 1e-4 * np.linspace(0.5, 1.5, n)
    return g, np.linspace(0.0, 20.0, n)


@pytest.mark.skipif(not os.path.exists("/proc/self/status"), reason="needs Linux /proc")
def test_file_backed_batch_gives_the_same_bits_and_pages_out(random400, tmp_path):
    n = 48
    prm = DEMParams(ftol=1e-3)
    ram = RVEBatch.from_packing(random400, n, prm)
    disk = RVEBatch.from_packing(random400, n, prm, storage=tmp_path)
    assert isinstance(disk.committed.s, np.memmap) and isinstance(disk.trial.ft, np.memmap)
    assert not list(tmp_path.iterdir())          # unnamed files: nothing left behind
    assert ram.page_out() == 0                   # in memory: nothing to release
    g, T = _load(n)
    for b in (ram, disk):
        b.apply(g, T)
        b.commit()
    before = _rss()
    released = disk.page_out()
    after = _rss()
    file_backed = sum(a.nbytes for st in (disk.committed, disk.trial)
                      for a, _ in st.large_arrays())
    assert released > 0.9 * file_backed
    assert before - after > 0.5 * file_backed, (before, after, file_backed)
    # paged-out states come back intact: the next load step agrees bit for bit
    r_ram, r_disk = ram.apply(1.5 * g, T), disk.apply(1.5 * g, T)
    assert np.array_equal(r_ram.stress, r_disk.stress)
    assert np.array_equal(r_ram.steps, r_disk.steps)
    ram.commit()
    disk.commit()
    assert np.array_equal(ram.committed.s, disk.committed.s)
    assert np.array_equal(ram.committed.ft, disk.committed.ft)


def test_page_out_of_some_rves_leaves_the_others_resident(random400, tmp_path):
    """Paging out half of the RVEs changes nothing in the results of the other half."""
    n = 8
    disk = RVEBatch.from_packing(random400, n, DEMParams(ftol=1e-3), storage=tmp_path)
    ram = RVEBatch.from_packing(random400, n, DEMParams(ftol=1e-3))
    g, T = _load(n)
    assert disk.page_out(np.arange(0, n, 2)) > 0
    assert np.array_equal(ram.apply(g, T).stress, disk.apply(g, T).stress)


@pytest.mark.skipif(not os.path.exists("/proc/self/status"), reason="needs Linux /proc")
def test_file_backed_set_up_pages_out_as_it_goes(random400, tmp_path):
    """Set-up in chunks of 256 RVEs, each paged out: the batch never sits whole in
    memory, and the set-up equals the in-memory one in every chunk."""
    n = 300
    prm = DEMParams()
    before = _rss()
    disk = RVEBatch.from_packing(random400, n, prm, storage=tmp_path)
    grown = _rss() - before
    file_backed = sum(a.nbytes for st in (disk.committed, disk.trial)
                      for a, _ in st.large_arrays())
    assert grown < 0.4 * file_backed, (grown, file_backed)
    ram = RVEBatch.from_packing(random400, n, prm)
    for name in ("s", "th", "pi", "pj", "ft", "npair"):
        assert np.array_equal(getattr(ram.committed, name), getattr(disk.committed, name))
        assert np.array_equal(getattr(ram.trial, name), getattr(disk.trial, name))
    a, b = ram.committed_response(), disk.committed_response()
    assert np.array_equal(a.stress, b.stress) and np.array_equal(a.tangent, b.tangent)


def test_file_backed_ellipse_batch_keeps_its_warm_start_cache_on_file(tmp_path):
    """Ellipse RVEs keep a warm-start normal per trial pair slot: in a file-backed batch
    it is file-backed too and paged out with the trial, and results stay bit for bit."""
    from dem_kernel import Packing, packing_path
    p = Packing.load(packing_path("ellipses_random_400_20kPa.h5"))
    n = 4
    prm = DEMParams(mu=0.5, ftol=1e-3)
    ram = RVEBatch.from_packing(p, n, prm)
    disk = RVEBatch.from_packing(p, n, prm, storage=tmp_path)
    psi = disk._w["psi"]
    assert isinstance(psi, np.memmap) and psi.shape[0] == int(disk.coff[-1])
    g, T = _load(n)
    r_ram, r_disk = ram.apply(g, T), disk.apply(g, T)
    assert np.array_equal(r_ram.stress, r_disk.stress)
    states = sum(a.nbytes for st in (disk.committed, disk.trial) for a, _ in st.large_arrays())
    assert disk.page_out() > 0.9 * (states + psi.nbytes)
    r_ram, r_disk = ram.apply(1.5 * g, T, start="trial"), disk.apply(1.5 * g, T, start="trial")
    assert np.array_equal(r_ram.stress, r_disk.stress)
