"""Every user error of every demo ends in ONE line naming the option (or the file), with
exit code 2 (usage) or 1 (bad input found after parsing), before any work; valid edge
values (cooling, T0 = 0) are accepted (issue 11, items 6 and 9).

The table runs in one process (``cli_harness.py``: the imports are paid once); a real
interpreter exit is checked separately for one case of each code."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("dolfinx")
h5py = pytest.importorskip("h5py")

ROOT = Path(__file__).resolve().parents[2]
DEMOS = ROOT / "demos"
HARNESS = Path(__file__).with_name("cli_harness.py")
HD, BAR, COL, ANI = "hollow_disk.py", "bar_1d.py", "granular_column.py", "anisotropy.py"

# (demo, arguments, exit code, text the one line must contain)
CASES = [
    (HD, ["--n-radial", "0"], 2, "--n-radial must be an integer >= 1, got 0"),
    (HD, ["--n-circ", "2"], 2, "--n-circ"),
    (HD, ["--eps-f", "-1"], 2, "--eps-f"),
    (HD, ["--T0", "nan"], 2, "--T0"),
    (HD, ["--T0", "inf"], 2, "--T0"),
    (HD, ["--T0", "1e5"], 2, "--T0"),
    (HD, ["--T0", "50", "-1000"], 2, "--T0"),
    (HD, ["--strain-per-step", "10"], 2, "--strain-per-step"),
    (HD, ["--dem-ftol", "0"], 2, "--dem-ftol"),
    (HD, ["--element-strain", "-1e-3"], 2, "--element-strain"),
    (HD, ["--tangent", "bogus"], 2, "element"),
    (HD, ["--material", "elastic", "--packing", "x.h5"], 2, "--packing"),
    (HD, ["--packing", "no_such_packing.h5"], 1, "no_such_packing.h5"),
    (HD, ["--packing", "{not_hdf5}"], 1, "not_hdf5.h5"),
    (HD, ["--packing", "{no_datasets}"], 1, "no_datasets.h5"),
    (HD, ["--bogus"], 2, "--bogus"),
    (BAR, ["--dt=-0.01"], 2, "--dt"),
    (BAR, ["--dt", "0"], 2, "--dt"),
    (BAR, ["--nx", "0"], 2, "--nx"),
    (BAR, ["--t-end", "0.001"], 2, "--t-end"),
    (BAR, ["--times", "5"], 2, "--times"),
    (BAR, ["--beta", "1e-3"], 2, "--beta"),
    (BAR, ["--packing", "{not_hdf5}"], 1, "not_hdf5.h5"),
    (COL, ["--n", "0"], 2, "--n "),
    (COL, ["--cycles=-1"], 2, "--cycles"),
    (COL, ["--steps-per-phase", "0"], 2, "--steps-per-phase"),
    (COL, ["--dt-hours", "0"], 2, "--dt-hours"),
    (COL, ["--beta", "1e-3"], 2, "--beta"),
    (COL, ["--tangent", "bogus"], 2, "element"),
    (COL, ["--eps-f", "-1"], 2, "--eps-f"),
    (COL, ["--ftol", "1"], 2, "--ftol"),
    (COL, ["--noise-cap", "1.5"], 2, "--noise-cap"),
    (COL, ["--jump-tol=-0.1"], 2, "--jump-tol"),
    (ANI, ["--jump-tol", "x"], 2, "--jump-tol"),
    (COL, ["--jump-reach", "0"], 2, "--jump-reach"),
    (ANI, ["--jump-reach=-1"], 2, "--jump-reach"),
    (COL, ["--anderson=-1"], 2, "--anderson"),
    (ANI, ["--max-iter", "0"], 2, "--max-iter"),
    (COL, ["--settle=-1"], 2, "--settle"),
    (COL, ["--settle", "5"], 1, "--stabilize"),
    (HD, ["--aitken", "--anderson", "2"], 1, "--anderson"),
    (COL, ["--rve-solver", "newton"], 2, "explicit"),
    (COL, ["--conductivity", "-2.4"], 2, "--conductivity"),
    (COL, ["--packing", "{no_datasets}"], 1, "no_datasets.h5"),
    (ANI, ["--n", "0"], 2, "--n "),
    (ANI, ["--cycles", "0"], 2, "--cycles"),
    (ANI, ["--steps-per-phase=-1"], 2, "--steps-per-phase"),
    (ANI, ["--beta", "nan"], 2, "--beta"),
    (ANI, ["--T-high", "inf"], 2, "--T-high"),
    (ANI, ["--stall-tol", "1"], 2, "--stall-tol"),
    (ANI, ["--skip-tol=-1"], 2, "--skip-tol"),
]


@pytest.fixture(scope="module")
def bad_packings(tmp_path_factory):
    """A file that is not HDF5 and an HDF5 file without a packing's datasets."""
    d = tmp_path_factory.mktemp("packings")
    (d / "not_hdf5.h5").write_text("not an HDF5 file\n")
    with h5py.File(d / "no_datasets.h5", "w") as f:
        f.attrs["kind"] = "disk"
        f["cell"] = [[1.0, 0.0], [0.0, 1.0]]
    return {"not_hdf5": str(d / "not_hdf5.h5"), "no_datasets": str(d / "no_datasets.h5")}


@pytest.fixture(scope="module")
def results(bad_packings, tmp_path_factory):
    """Run the whole table in one process; each case writes (if it wrongly starts) into
    its own --out folder."""
    outs = tmp_path_factory.mktemp("outs")
    cases = []
    for i, (demo, argv, _, _) in enumerate(CASES):
        argv = [a.format(**bad_packings) for a in argv] + ["--out", str(outs / f"case{i}")]
        cases.append({"demo": str(DEMOS / demo), "argv": argv})
    proc = subprocess.run([sys.executable, str(HARNESS)], input=json.dumps(cases),
                          capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return outs, json.loads(proc.stdout)


@pytest.mark.parametrize("i", range(len(CASES)),
                         ids=[f"{d[:-3]} {' '.join(a)}" for d, a, _, _ in CASES])
def test_bad_value_is_one_line_before_any_work(results, i):
    outs, res = results
    demo, argv, code, text = CASES[i]
    r = res[i]
    lines = [ln for ln in r["stderr"].splitlines() if ln.strip()]
    assert r["code"] == code, r
    assert len(lines) == 1, r["stderr"]
    assert "Traceback" not in r["stderr"]
    assert lines[0].startswith(f"{demo}: error: ")
    assert text in lines[0], lines[0]
    assert not (outs / f"case{i}").exists(), "output folder created: work had started"
    assert r["seconds"] < 10, r["seconds"]     # parsing and a packing read, no solve


def _run(demo, *argv, timeout=120):
    return subprocess.run([sys.executable, str(DEMOS / demo), *argv], capture_output=True,
                          text=True, timeout=timeout, cwd=ROOT)


@pytest.mark.parametrize("argv, code", [(["--nx", "0"], 2),
                                        (["--packing", "no_such_packing.h5"], 1)])
def test_interpreter_exit_code_and_one_line(tmp_path, argv, code):
    """The same through a real interpreter exit: the parser's exit 2, and the excepthook
    of a UserError (exit 1, no traceback)."""
    p = _run(BAR, *argv, "--out", str(tmp_path / "out"))
    assert p.returncode == code, p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and "Traceback" not in p.stderr
    assert not (tmp_path / "out").exists()


def test_debug_keeps_the_traceback(tmp_path):
    p = _run(BAR, "--packing", "no_such_packing.h5", "--debug", "--out", str(tmp_path / "o"))
    assert p.returncode == 1
    assert "Traceback" in p.stderr and "UserError" in p.stderr


def test_cooling_and_zero_temperature_are_valid(tmp_path):
    """--T0=-50 (cooling) and T0 = 0 (no load) run: elastic, both in one run."""
    p = _run(HD, "--material", "elastic", "--T0", "0", "-50", "--out", str(tmp_path))
    assert p.returncode == 0, p.stderr[-2000:]
    cases = json.loads((tmp_path / "summary.json").read_text(), parse_constant=float)["cases"]
    assert [c["T0"] for c in cases] == [0.0, -50.0]


def test_cooling_with_dem_rves(tmp_path):
    """Cooling with the DEM: the element tests run at |beta T0| / 4 (a negative strain
    was refused by them)."""
    p = _run(HD, "--T0=-50", "--n-radial", "1", "--n-circ", "3", "--no-plots",
             "--out", str(tmp_path))
    assert p.returncode == 0, p.stderr[-2000:]
    case = json.loads((tmp_path / "summary.json").read_text())["cases"][0]
    assert case["T0"] == -50.0 and case["E"] > 0
