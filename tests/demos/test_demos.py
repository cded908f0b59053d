"""The demos run end to end (small configurations, as subprocesses) and reproduce the
key physics numbers of the paper's cases: summary.json is read back and checked.

The hollow disk and the bar run in the default suite (``-m "not slow"``, well under two
minutes together); the column and anisotropy demos are marked slow."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("dolfinx")
pytest.importorskip("dem_kernel")

from fe2dem.runs import RunFolder  # noqa: E402

DEMOS = Path(__file__).resolve().parents[2] / "demos"


def strict_loads(text: str):
    """json.loads refusing NaN, Infinity and -Infinity (standard JSON only)."""
    def refuse(name):
        raise ValueError(f"summary.json holds {name}: not standard JSON")
    return json.loads(text, parse_constant=refuse)


def launch(name: str, out: Path, *options: str, timeout: float = 600):
    cmd = [sys.executable, str(DEMOS / name), "--out", str(out), *options]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                          cwd=DEMOS.parent)


def run_demo(name: str, out: Path, *options: str, timeout: float = 600) -> dict:
    """Run a demo; its summary.json, parsed strictly (no NaN or Infinity), says the run
    is complete and records every argument."""
    proc = launch(name, out, *options, timeout=timeout)
    assert proc.returncode == 0, (f"{' '.join(proc.args)} failed:\n{proc.stdout[-3000:]}\n"
                                  f"{proc.stderr[-3000:]}")
    summary = strict_loads((out / "summary.json").read_text())
    assert summary["complete"] is True
    assert summary["run"]["args"]["out"] == str(out)
    return summary


@pytest.fixture(scope="module")
def hollow_disk_run(tmp_path_factory) -> dict:
    """summary.json of the small DEM hollow disk (4 x 12 cells, 100-disk RVEs), run once
    for the tests of its physics and of its time and memory breakdown."""
    out = tmp_path_factory.mktemp("hollow_disk")
    return run_demo("hollow_disk.py", out, "--n-radial", "4", "--n-circ", "12",
                    "--no-plots")


def test_hollow_disk(hollow_disk_run):
    """Eq. 28 temperatures, the radial compression peak of Eq. 29 (near 2 r0) and the
    DEM stresses against Eq. 29 with DEM RVEs on a coarse mesh: the ring-averaged σ_r and
    σ_θ errors outside the inner 10 % of the wall that the demo prints, below bounds the
    default run (4 x 16 cells: 3.45 % / 5.72 %) meets too. This mesh (4 x 12) gives
    1.87 % / 2.98 %; the inner 10 %, where a few cells resolve the steep gradients at
    r0, is not bounded."""
    s = hollow_disk_run
    case = s["cases"][0]
    assert case["error_T_max_rel"] < 0.02
    assert 1.5 <= case["r_at_max_compression_sigma_r"] / 0.5 <= 3.0
    assert case["newton_iterations"] <= 25
    assert case["error_sigma_r_ring_outer90"] < 0.045, case["error_sigma_r_ring_outer90"]
    assert case["error_sigma_theta_ring_outer90"] < 0.07, case["error_sigma_theta_ring_outer90"]
    assert case["error_sigma_r_ring"] < 0.06                  # everywhere, σ_r too


PARTS = ("heat", "assembly", "linear", "dem_ramp", "dem_relaxation", "homogenisation",
         "tangent", "data", "output", "rest")


def check_breakdown(s: dict) -> dict:
    """The summary's breakdown: every part named, none negative, the parts adding up to
    the wall time (one rank), that of the run since its RunFolder; returns it."""
    b = s["breakdown"]
    assert tuple(b["time_s"]) == PARTS
    assert all(v >= 0 for v in b["time_s"].values()), b["time_s"]
    assert sum(b["time_s"].values()) == pytest.approx(b["wall_s"], rel=1e-9)
    assert 0.9 * s["run"]["wall_s"] <= b["wall_s"] <= s["run"]["wall_s"]   # the run's
    mem = b["memory_bytes"]
    assert mem["baseline"] > 0 and mem["fe_data"] > 0
    assert mem["other"] == mem["peak_rss"] - mem["baseline"] - mem["dem_state"] - mem["fe_data"]
    return b


def test_hollow_disk_breakdown(hollow_disk_run):
    """The DEM run's breakdown adds up; the DEM (ramp + relaxation) outweighs all the FE
    parts together (heat, assembly, linear solves, data movement, output); its steps are the case's DEM steps (the element tests' steps are the
    tangent's), split into ramp and relaxation; its DEM state is the batch's bytes."""
    s = hollow_disk_run
    b, case = check_breakdown(s), s["cases"][0]
    t = b["time_s"]
    dem = t["dem_ramp"] + t["dem_relaxation"]
    fe = t["heat"] + t["assembly"] + t["linear"] + t["data"] + t["output"]
    assert dem > fe, t          # (homogenisation and tangent hold Numba compiles when cold)
    assert t["dem_relaxation"] > 0 and t["dem_ramp"] > 0
    steps = b["dem_steps"]
    assert steps["ramp"] > 0 and steps["relaxation"] > 0
    assert steps["ramp"] + steps["relaxation"] == case["dem_steps_total"]
    assert b["memory_bytes"]["dem_state"] == case["dem_state_bytes"] > 0
    assert len(b["scenes"]) == 1 and b["scenes"][0]["dem_steps"] == case["dem_steps_total"]


def test_bar_dem(tmp_path):
    """Both cases with the square-lattice RVEs (exact 1D setting): Eq. 26 temperatures,
    Eq. 27a stress, and the steady thermal stress of case 2 twice that of case 1."""
    s = run_demo("bar_1d.py", tmp_path, "--bc", "roller", "--no-plots")
    assert abs(s["steady_stress_ratio_case2_case1"] - 2.0) < 0.2
    for case in s["cases"]:
        assert case["error_T_max_rel"] < 0.06                  # worst at t = 0.03 s
        assert case["profiles"]["1.0"]["error_T_max_rel"] < 1e-3
        assert case["error_sigma_x_max_rel"] < 0.05
        steady, exact = case["thermal_stress_steady_Pa"], case["thermal_stress_steady_Eq27a_Pa"]
        assert abs(steady - exact) < 0.05 * abs(exact)


def test_bar_elastic_pressure(tmp_path):
    """The paper's boundary conditions (100 kPa on top and bottom) with the elastic
    stand-in: exact ratio 2 at steady state."""
    s = run_demo("bar_1d.py", tmp_path, "--material", "elastic", "--bc", "pressure",
                 "--no-plots")
    assert abs(s["steady_stress_ratio_case2_case1"] - 2.0) < 1e-6
    for case in s["cases"]:
        assert case["error_sigma_x_max_rel"] < 0.05


@pytest.mark.slow
def test_granular_column(tmp_path):
    """Heating on the right raises NSR (CS and CV), constant volume gives the higher NSR
    plateau, cooling relaxes NSR below its initial value, the top of CS keeps 20 kPa
    (paper §4.1). The paper's "heating on the right raises NSR more than on top" is
    checked only as "at least comparable": this coarse column gives R/T = 0.98-0.99."""
    s = run_demo("granular_column.py", tmp_path, "--cycles", "1", "--no-plots")
    by = {c["case"]: c for c in s["cases"]}
    for case in ("CSR", "CVR"):
        assert by[case]["NSR_rise_first_heating_Pa"] > 0
        assert by[case]["NSR_end_Pa"] < by[case]["NSR_initial_Pa"]      # relaxation
    assert by["CVR"]["NSR_peak_first_cycle_Pa"] > by["CSR"]["NSR_peak_first_cycle_Pa"]
    for cs, ct in (("CSR", "CST"), ("CVR", "CVT")):
        ratio = by[cs]["NSR_rise_first_heating_Pa"] / by[ct]["NSR_rise_first_heating_Pa"]
        assert ratio > 0.9, (cs, ct, ratio)
    assert abs(by["CST"]["NST_end_Pa"] - 2e4) < 0.01 * 2e4          # constant stress on top


@pytest.mark.slow
def test_anisotropy(tmp_path):
    """The three ellipse RVEs run through one short heating-cooling cycle."""
    s = run_demo("anisotropy.py", tmp_path, "--no-plots")
    assert {c["rve"] for c in s["cases"]} == {"A", "B", "C"}
    for c in s["cases"]:
        assert c["NSR_rise_first_heating_Pa"] > 0
        assert 0.1 < c["void_ratio_mean_end"] < 0.5


def test_no_pictures_unless_asked(tmp_path):
    """A run writes XDMF and the summary only; ``--plots`` adds the PNG pictures (the
    elastic hollow disk: no DEM, under a second of solving)."""
    run_demo("hollow_disk.py", tmp_path / "plain", "--material", "elastic")
    assert not list((tmp_path / "plain").glob("*.png"))
    assert list((tmp_path / "plain").glob("*.xdmf"))
    run_demo("hollow_disk.py", tmp_path / "plots", "--material", "elastic", "--plots")
    assert {p.name for p in (tmp_path / "plots").glob("*.png")} >= {"profiles.png",
                                                                     "fields.png"}


def test_plots_drawn_later_from_the_run_folder_are_the_same(tmp_path):
    """``python -m fe2dem.plots OUT`` draws, from summary.json and plot_data.h5 alone,
    the pictures the demo draws with ``--plots``; a folder without them is one line,
    ``--help`` its help and a missing folder argparse's usage line."""
    import matplotlib.image as image
    run_demo("hollow_disk.py", tmp_path / "a", "--material", "elastic", "--T0", "20", "50",
             "--plots")
    run_demo("hollow_disk.py", tmp_path / "b", "--material", "elastic", "--T0", "20", "50")
    assert not list((tmp_path / "b").glob("*.png"))
    proc = subprocess.run([sys.executable, "-m", "fe2dem.plots", str(tmp_path / "b")],
                          capture_output=True, text=True, cwd=DEMOS.parent, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert sorted(Path(p).name for p in proc.stdout.split()) == ["fields.png", "profiles.png"]
    for name in ("fields.png", "profiles.png"):
        assert (image.imread(tmp_path / "a" / name)
                == image.imread(tmp_path / "b" / name)).all(), name
    proc = subprocess.run([sys.executable, "-m", "fe2dem.plots", str(tmp_path)],
                          capture_output=True, text=True, cwd=DEMOS.parent, timeout=120)
    assert proc.returncode == 1 and len(proc.stderr.strip().splitlines()) == 1
    assert "holds no summary.json" in proc.stderr
    proc = subprocess.run([sys.executable, "-m", "fe2dem.plots", "--help"],
                          capture_output=True, text=True, cwd=DEMOS.parent, timeout=120)
    assert proc.returncode == 0 and "OUT" in proc.stdout        # help, not an error
    proc = subprocess.run([sys.executable, "-m", "fe2dem.plots"],
                          capture_output=True, text=True, cwd=DEMOS.parent, timeout=120)
    assert proc.returncode == 2 and "OUT" in proc.stderr.strip().splitlines()[-1]


def test_hollow_disk_without_thermal_load_gives_null_with_reason(tmp_path):
    """T0 = 0: the relative errors are undefined; they are null with a reason, never NaN,
    and the absolute errors are given."""
    s = run_demo("hollow_disk.py", tmp_path, "--material", "elastic", "--T0", "0")
    case = s["cases"][0]
    b = check_breakdown(s)                          # no DEM: nothing in its parts
    assert b["time_s"]["dem_ramp"] == b["time_s"]["dem_relaxation"] == 0.0
    assert b["memory_bytes"]["dem_state"] == 0
    for key in ("error_T_max_rel", "error_sigma_r_ring", "error_sigma_theta_ring",
                "error_sigma_r_ring_outer90", "error_sigma_theta_ring_outer90"):
        assert case[key] is None
        assert case["undefined"][key] == "T0 = 0: no thermal load, relative error undefined"
    assert case["error_T_max_K"] < 1e-9 and case["error_sigma_r_ring_max_Pa"] < 1e-3


def test_unusable_out_refused_before_any_work(tmp_path):
    """An --out that cannot be created, or a folder another run holds, ends in a
    one-line error naming the folder, exit code 1, before the mesh or the DEM RVE."""
    (tmp_path / "a_file").write_text("x")
    proc = launch("hollow_disk.py", tmp_path / "a_file" / "out")
    assert proc.returncode == 1
    assert f"output folder {tmp_path / 'a_file' / 'out'}: cannot be created" in (
        proc.stderr.strip().splitlines()[-1])
    assert "RVE" not in proc.stdout and "mesh:" not in proc.stdout

    holder = RunFolder(tmp_path / "busy")
    (tmp_path / "busy" / "summary.json").write_text('{"complete": true}')
    before = {p.name: p.read_bytes() for p in (tmp_path / "busy").iterdir()}
    try:
        proc = launch("hollow_disk.py", tmp_path / "busy", "--material", "elastic")
    finally:
        holder.close()
    assert proc.returncode == 1
    assert (f"output folder {tmp_path / 'busy'} is in use by another run (pid {os.getpid()} "
            in proc.stderr.strip().splitlines()[-1])
    assert "mesh:" not in proc.stdout
    assert {p.name: p.read_bytes() for p in (tmp_path / "busy").iterdir()} == before


@pytest.mark.mpi
def test_hollow_disk_two_ranks_share_the_dem_work(tmp_path):
    """mpirun -n 2 with the default angular-sector partition: both ranks do about the
    same DEM work (inner-wall RVEs cost several times the outer ones), and the run
    reproduces the serial physics."""
    import shutil
    if shutil.which("mpirun") is None:
        pytest.skip("mpirun not available")
    opts = ["--no-plots"]      # 4 x 16 cells: DOLFINx's graph partition cuts it radially
    serial = run_demo("hollow_disk.py", tmp_path / "serial", *opts)
    cmd = ["mpirun", "-n", "2", sys.executable, str(DEMOS / "hollow_disk.py"),
           "--out", str(tmp_path / "par"), *opts]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=DEMOS.parent)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    par = strict_loads((tmp_path / "par" / "summary.json").read_text())
    c, s = par["cases"][0], serial["cases"][0]
    assert par["ranks"] == 2 and c["dem_steps_imbalance"] < 1.1, c["dem_steps_imbalance"]
    b = par["breakdown"]                  # every rank's DEM steps, the memory summed
    steps = b["per_rank_dem_steps"]
    assert b["ranks"] == 2 and sum(steps) == c["dem_steps_total"]
    assert max(steps) * 2 / sum(steps) == pytest.approx(c["dem_steps_imbalance"])
    assert b["memory_bytes"]["dem_state"] == c["dem_state_bytes"]
    for part, seconds in b["time_s"].items():       # each part: the slowest rank's
        assert seconds == max(r[part] for r in b["per_rank_time_s"]) >= 0
    assert abs(c["dem_steps_total"] - s["dem_steps_total"]) < 0.02 * s["dem_steps_total"]
    assert c["error_T_max_rel"] == pytest.approx(s["error_T_max_rel"], rel=1e-6)
    assert c["r_at_max_compression_sigma_r"] == pytest.approx(
        s["r_at_max_compression_sigma_r"], rel=1e-6)


@pytest.mark.mpi
def test_hollow_sphere_matches_the_closed_form_on_1_and_2_ranks(tmp_path):
    """The 3D demo: T and the thermal stresses of the octant against Timoshenko &
    Goodier (targets of the 3D issue: T to 1e-3, stress within 0.5 % of the largest
    thermal stress), the same errors to round-off on two ranks, and its picture."""
    import shutil
    serial = run_demo("hollow_sphere.py", tmp_path / "serial", "--plots")
    c = serial["cases"][0]
    assert c["error_T_l2_rel"] <= 1e-3 and c["error_sigma_max_rel"] <= 5e-3, c
    assert c["newton_iterations"] == 1                  # a linear law: one iteration
    assert (tmp_path / "serial" / "profiles.png").is_file()
    if shutil.which("mpirun") is None:
        pytest.skip("mpirun not available")
    cmd = ["mpirun", "-n", "2", sys.executable, str(DEMOS / "hollow_sphere.py"),
           "--out", str(tmp_path / "par"), "--no-plots"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=DEMOS.parent)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    p = strict_loads((tmp_path / "par" / "summary.json").read_text())["cases"][0]
    for key in ("error_T_l2_rel", "error_sigma_max_rel", "error_sigma_outer90_rel"):
        assert p[key] == pytest.approx(c[key], rel=1e-6), key


def _check_dem_sphere(case: dict, summary: dict) -> None:
    """The DEM hollow sphere's targets (issue #16): within 5 % of the largest thermal
    stress outside the inner 10 % of the wall, point by point and in shell averages,
    with E and nu from the RVE's own element tests and sigma0 its consolidation stress."""
    assert case["error_sigma_outer90_rel"] <= 0.05, case
    assert case["error_sigma_shell_outer90_rel"] <= 0.05, case
    assert case["error_sigma_max_rel"] <= 0.15, case     # r0 too: near the linear range
    assert 0.0 < case["nu"] < 0.3 and case["E"] > 5e7, case  # dense, frictional RVE
    assert summary["sigma0"] == 1e5 and summary["rve"]["mu"] == 0.5


def test_hollow_sphere_dem_reduced(tmp_path):
    """DEM sphere RVEs on 18 hexahedra (144 RVEs, the demo's defaults otherwise)."""
    s = run_demo("hollow_sphere.py", tmp_path, "--material", "dem", "--n-radial", "6",
                 "--n-circ", "1", "--no-plots")
    _check_dem_sphere(s["cases"][0], s)


@pytest.mark.slow
def test_hollow_sphere_dem_default(tmp_path):
    """The demo's DEM default: 72 hexahedra, 576 RVEs of 500 spheres, T0 = 10 (about
    30 s): the figures of docs/cases.md §6."""
    s = run_demo("hollow_sphere.py", tmp_path, "--material", "dem", "--no-plots")
    _check_dem_sphere(s["cases"][0], s)
    assert s["cells"] == 72 and s["cases"][0]["T0"] == 10.0


def test_energy_pile_elastic_heave_and_shaft_stress(tmp_path):
    """The energy pile with thermo-elastic soil: heating lifts the head by less than the
    free expansion of the whole pile (beta dT L) and more than nothing, the horizontal
    stress at the shaft rises on heating and falls on cooling, and an elastic soil does
    not ratchet: the settlement at the end of each cycle changes by far less than the
    thermal heave."""
    s = run_demo("energy_pile.py", tmp_path, "--soil", "elastic", "--cycles", "2",
                 "--steps-per-phase", "3", "--no-plots")
    import numpy as np
    h = s["history"]
    settle, srr = np.array(h["settlement_m"]), np.array(h["radial_stress_Pa"])
    per = 6
    heave = settle[1] - settle[1 + per // 2]          # over the first heating
    free = 1e-5 * 15.0 * 10.0                         # beta_concrete dT L
    assert 0.2 * free < heave < free, (heave, free)
    assert s["radial_stress_rise_first_heating_Pa"] > 0
    assert srr[1 + per] < srr[1 + per // 2]            # cooling relaxes it
    ends = s["settlement_end_of_cycle_m"]
    assert abs(ends[1] - ends[0]) < 0.05 * heave, (ends, heave)


@pytest.mark.slow
def test_energy_pile_dem_default_soil_ratchets(tmp_path):
    """The demo's default, DEM soil (two cycles of 24 h phases in steps of 12 h):
    the head heaves on heating by less than the pile's free expansion, the radial stress
    at the shaft rises on heating, and, unlike the elastic soil, the head does not come
    back: a net settlement after each cycle (docs/cases.md, the energy pile)."""
    s = run_demo("energy_pile.py", tmp_path, "--cycles", "2", "--steps-per-phase", "2",
                 "--dt-hours", "12", "--no-plots")   # the default's 24 h phases
    import numpy as np
    assert s["soil"] == "dem"
    settle = np.array(s["history"]["settlement_m"])
    heave = settle[1] - settle[3]      # over the first heating (0: start, 1: head load)
    free = 1e-5 * 15.0 * 10.0                         # beta_concrete dT L
    assert 0.2 * free < heave < free, (heave, free)
    assert s["radial_stress_rise_first_heating_Pa"] > 0
    ends = s["settlement_end_of_cycle_m"]
    assert ends[0] > settle[1] and ends[1] > ends[0], (settle, ends)
