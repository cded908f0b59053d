"""fe2dem.cli: typed validators, one-line parser errors, user errors without traceback."""

import math
import sys

import pytest

from fe2dem import cli
from fe2dem.errors import UserError


def parser_with(**types):
    p = cli.DemoParser(prog="demo.py")
    for name, t in types.items():
        p.add_argument(f"--{name.replace('_', '-')}", type=t)
    return p


def refuse(capsys, parser, argv):
    """Parse argv expecting a refusal: the exit code and the one stderr line."""
    with pytest.raises(SystemExit) as e:
        parser.parse_args(argv)
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1, lines
    return e.value.code, lines[0]


@pytest.mark.parametrize("t, good, bad, text", [
    (cli.positive_int, ["1", "7"], ["0", "-3", "1.5", "x"], "an integer >= 1"),
    (cli.int_at_least(3), ["3"], ["2"], "an integer >= 3"),
    (cli.positive_float, ["1e-9", "3"], ["0", "-1", "nan", "inf", "x"], "a finite number > 0"),
    (cli.nonnegative_float, ["0", "2"], ["-1e-9", "nan"], "a finite number >= 0"),
    (cli.finite_float, ["-50", "0", "1e5"], ["nan", "inf", "-inf"], "a finite number"),
    (cli.tolerance, ["0.01", "0.99"], ["0", "1", "-1", "nan"], "a number in (0, 1)"),
    (cli.tolerance_or_off, ["0", "0.5"], ["1", "-0.1"], "a number in [0, 1)"),
    (cli.float_in(0, 1e-3, include_hi=True), ["1e-3"], ["10", "0"], "a number in (0, 0.001]")])
def test_validators_accept_their_range_and_name_it_otherwise(capsys, t, good, bad, text):
    p = parser_with(value=t)
    for v in good:
        assert math.isfinite(p.parse_args(["--value", v]).value)
    for v in bad:
        code, line = refuse(capsys, p, [f"--value={v}"])
        assert code == 2
        assert line.startswith(f"demo.py: error: --value must be {text}, got "), line
        assert line.endswith(f"{v}' (see --help)" if v in ("x", "1.5") else
                             f"got {v} (see --help)"), line


def test_parser_errors_are_one_line_with_usage_code(capsys):
    p = parser_with(n=cli.positive_int)
    p.add_argument("--tangent", choices=("element", "material"))
    for argv, text in ((["--bogus"], "unrecognized arguments: --bogus"),
                       (["--tangent", "x"], "choose from element, material"),
                       (["--n"], "--n: expected one argument")):
        code, line = refuse(capsys, p, argv)
        assert code == 2 and text in line and line.endswith("(see --help)"), line
    assert p.parse_args(["--debug"]).debug and not p.parse_args([]).debug


def test_thermal_strain_bound(capsys):
    p = cli.DemoParser(prog="demo.py")
    cli.check_thermal_strain(p, "--T0", [-500.0, 0.0, 500.0], 1e-4, "beta = 1e-4")
    cli.check_thermal_strain(p, "--T0", [1e9], 0.0, "beta = 0")       # no expansion
    with pytest.raises(SystemExit):
        cli.check_thermal_strain(p, "--T0", [50.0, -501.0], 1e-4, "beta = 1e-4")
    line = capsys.readouterr().err.strip()
    assert "--T0 must satisfy |T0| <= 500" in line and "got -501" in line


@pytest.fixture
def hook(monkeypatch):
    """install_error_handler on a recording default hook."""
    seen = []
    monkeypatch.setattr(sys, "excepthook", lambda *a: seen.append(a[1]))
    monkeypatch.setattr(sys, "argv", ["demo.py"])
    return seen


def test_user_error_is_one_line_other_errors_keep_the_default_hook(capsys, hook):
    cli.install_error_handler(None)
    sys.excepthook(UserError, UserError("packing file 'x.h5'\nnot found"), None)
    assert capsys.readouterr().err == "demo.py: error: packing file 'x.h5' not found\n"
    bug = KeyError("bug")
    sys.excepthook(KeyError, bug, None)
    assert hook == [bug] and capsys.readouterr().err == ""


def test_debug_leaves_the_default_hook(hook):
    import argparse
    cli.install_error_handler(argparse.Namespace(debug=True))
    err = UserError("x")
    sys.excepthook(UserError, err, None)
    assert hook == [err]


def test_convergence_error_is_a_user_error(capsys, hook):
    pytest.importorskip("dolfinx")
    from fe2dem.mechanics import ConvergenceError
    assert ConvergenceError in cli.user_error_types()
    cli.install_error_handler(None)
    sys.excepthook(ConvergenceError, ConvergenceError("Newton did not converge"), None)
    assert capsys.readouterr().err == "demo.py: error: Newton did not converge\n"
    assert hook == []


def test_packing_files_missing_or_corrupt_are_user_errors(tmp_path):
    pytest.importorskip("dem_kernel")
    with pytest.raises(UserError, match="'nope.h5' not found"):
        cli.find_packing("nope.h5")
    bad = tmp_path / "bad.h5"
    bad.write_text("x")
    assert cli.find_packing(str(bad)) == bad
    with pytest.raises(UserError, match=str(bad)):
        cli.load_packing(bad)
    assert cli.find_packing("disks_random_100_20kPa.h5").is_file()
