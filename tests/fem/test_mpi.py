"""The hollow disk under mpirun -n 2 gives the serial errors to round-off."""

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

SCRIPT = os.path.join(os.path.dirname(__file__), "mpi_hollow_disk.py")


def _run(cmd):
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    line = [ln for ln in out.stdout.splitlines() if ln.startswith("RESULT ")]
    assert line, out.stdout + out.stderr
    return json.loads(line[-1][7:])


@pytest.mark.mpi
@pytest.mark.skipif(shutil.which("mpirun") is None, reason="mpirun not available")
def test_hollow_disk_two_processes(tmp_path):
    serial = _run([sys.executable, SCRIPT, str(tmp_path / "serial")])
    parallel = _run(["mpirun", "-n", "2", sys.executable, SCRIPT, str(tmp_path / "par")])
    assert serial["size"] == 1 and parallel["size"] == 2
    assert parallel["n_points"] == serial["n_points"] == parallel["h5_points"]
    assert parallel["h5_stress_min"] == pytest.approx(serial["h5_stress_min"], rel=1e-9)
    assert parallel["iterations"] == serial["iterations"] == 1
    assert serial["p_inner"] == pytest.approx(-2e4, rel=1e-4)     # curved: w ~ n
    assert serial["u_inner"] > 0 and serial["u_outer"] > 0
    for k in ("T", "sigma_r", "sigma_theta", "sigma_rtheta", "u", "bar_T", "bar_u", "bar_sigma",
              "u_inner", "u_outer", "p_inner"):
        assert parallel[k] == pytest.approx(serial[k], rel=1e-6, abs=1e-12), (k, serial, parallel)


@pytest.mark.mpi
@pytest.mark.skipif(shutil.which("mpirun") is None, reason="mpirun not available")
def test_sector_partition_gives_every_rank_the_same_radii():
    """The hollow disk's default partition: two angular sectors of equal cell count, so
    both ranks hold the same radii (the DEM work grows towards the inner wall); the
    graph partitioner of this mesh (SCOTCH here) splits it radially instead, which
    costs the 2-rank run 11 % of its efficiency (docs/performance.md)."""
    r = _run(["mpirun", "-n", "2", sys.executable,
              os.path.join(os.path.dirname(__file__), "mpi_partition.py")])
    sec, graph = r["sectors"], r["graph"]
    assert sec["cells"] == [32, 32] and sum(graph["cells"]) == 64
    assert sec["inner_facets"] == graph["inner_facets"] == 16      # tags survive
    assert sec["mean_r"][0] == pytest.approx(sec["mean_r"][1], rel=1e-6)
    # disjoint angular ranges: one half-plane each
    a0, a1 = (np.array(a) for a in sec["angles"])
    assert a0.max() < a1.min() or a1.max() < a0.min()


@pytest.mark.mpi
@pytest.mark.skipif(shutil.which("mpirun") is None, reason="mpirun not available")
def test_cost_balanced_dem_equals_the_mesh_partition_bit_for_bit():
    """``DEMMaterial(balance="cost")`` under mpirun -n 2: RVE updates computed on the
    other rank come back bit for bit (displacements, stresses, each point's DEM steps,
    cold, warm-started, with jumped points continued and in two rounds per update), the
    work moves, and the DEM steps per rank even out."""
    r = _run(["mpirun", "-n", "2", sys.executable,
              os.path.join(os.path.dirname(__file__), "mpi_balance.py")])
    assert r["size"] == 2
    for key in ("cold", "warm", "jump", "rounds"):
        c = r[key]
        assert c["u_equal"] and c["stress_equal"] and c["owner_steps_equal"], (key, c)
        assert c["moved"] > 0, (key, c)
        assert (c["jumps"] > 0) == (key == "jump"), (key, c)
        assert (c["two_rounds"] > 0) == (key == "rounds"), (key, c)
        assert sum(c["work_cost"]) == sum(c["work_mesh"])     # the same steps, elsewhere
        mesh_imb = max(c["work_mesh"]) / np.mean(c["work_mesh"])
        cost_imb = max(c["work_cost"]) / np.mean(c["work_cost"])
        assert cost_imb < mesh_imb and cost_imb <= 1.05, (key, c)


@pytest.mark.mpi
@pytest.mark.skipif(shutil.which("mpirun") is None, reason="mpirun not available")
def test_bar_shares_identical_points_across_ranks(tmp_path):
    """demos/bar_1d.py, case 2 (heated from both ends: the points at x and at L - x are
    identical, and ``--share-identical`` runs one RVE update for all of them) under
    mpirun -n 2, whose mesh partition puts the two halves on different ranks: the
    serial run's DEM steps, not twice as many (each group is computed on one rank and
    its result sent to the others; 28 014 against 14 007 without), and its stresses and
    errors to round-off. The step counts agree to a few steps, not exactly: the sets are
    formed from inputs equal within ``share_tol``, and the inputs of the square lattice's
    points differ by round-off between rank counts, enough to split a set in one run
    and not in the other (14 004 against 14 007 steps after the thirteenth session's
    kernel changed the last bits of the DEM)."""
    opts = ["--cases", "2", "--no-plots"]
    demo = os.path.join(os.path.dirname(__file__), "..", "..", "demos", "bar_1d.py")
    env = {**os.environ, "NUMBA_NUM_THREADS": "1"}
    out = {}
    for ranks in (1, 2):
        folder = tmp_path / f"r{ranks}"
        cmd = [sys.executable, demo, "--out", str(folder), *opts]
        if ranks > 1:
            cmd = ["mpirun", "-n", str(ranks), *cmd]
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)
        assert p.returncode == 0, p.stdout + p.stderr
        out[ranks] = json.loads((folder / "summary.json").read_text())
    steps = {r: sum(s["breakdown"]["dem_steps"].values()) for r, s in out.items()}
    assert steps[1] > 0 and abs(steps[2] - steps[1]) <= 0.01 * steps[1], steps
    c1, c2 = out[1]["cases"][0], out[2]["cases"][0]
    for key in ("thermal_stress_t_end_Pa", "error_T_max_rel", "error_sigma_x_max_rel"):
        assert c2[key] == pytest.approx(c1[key], rel=1e-9), key


@pytest.mark.mpi
@pytest.mark.skipif(shutil.which("mpirun") is None, reason="mpirun not available")
def test_the_unbounded_fallback_is_taken_by_every_rank_together():
    """NewtonOptions.unbound_fallback under mpirun -n 2 when only one rank has a bound
    to lift: both ranks go on unbounded, the answer is the elastic one to round-off, and
    the bound is put back on the rank that lifted it."""
    r = _run(["mpirun", "-n", "2", sys.executable,
              os.path.join(os.path.dirname(__file__), "mpi_unbound.py")])
    assert r["size"] == 2
    fb, ref = r["fallback"], r["reference"]
    assert fb["unbounded"] and fb["cuts"] == 2 and not ref["unbounded"]
    assert fb["calls"] == [[True, False], [True, False]]
    assert np.isclose(fb["stress_norm"], ref["stress_norm"], rtol=1e-8)
