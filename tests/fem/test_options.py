"""The demos' shared command-line switches (fe2dem.options)."""

import argparse

import pytest

from fe2dem import options
from fe2dem.errors import UserError
from fe2dem.scene_options import NewtonOptions


def test_newton_options_map_to_scene_arguments():
    p = argparse.ArgumentParser()
    options.add_newton(p, stall_atol_rel=1e-2)
    options.add_dem(p, warm_start=False)
    options.add_plots(p)
    a = p.parse_args([])
    assert options.newton_options(a) == NewtonOptions(eps_f=0.01, atol_rel=1e-10,
                                                      stall_tol=0.03, stall_atol_rel=1e-2,
                                                      acceleration=None)
    assert (a.warm_start, a.predictor, a.relaxation, a.plots, a.storage) == (
        False, True, "fire", False, None)
    a = p.parse_args(["--stall-tol", "0", "--stall-atol-rel", "0", "--warm-start",
                      "--no-predictor", "--plots", "--storage", "/scratch", "--aitken"])
    o = options.newton_options(a, predictor=a.predictor, tangent="initial")
    assert o.stall_tol is None and o.stall_atol_rel is None     # 0: off
    assert o.acceleration == "aitken" and o.predictor is False and o.tangent == "initial"
    assert a.warm_start and not a.predictor and a.plots and a.storage == "/scratch"


def test_anderson_switch():
    p = argparse.ArgumentParser()
    options.add_newton(p)
    o = options.newton_options(p.parse_args(["--anderson", "3"]))
    assert (o.acceleration, o.anderson_depth) == ("anderson", 3)
    with pytest.raises(ValueError, match="exclude each other"):
        options.newton_options(p.parse_args(["--anderson", "2", "--aitken"]))
    with pytest.raises(ValueError, match="anderson_depth"):
        NewtonOptions(acceleration="anderson", anderson_depth=0)


def test_stabilize_switch(capsys):
    p = argparse.ArgumentParser()
    options.add_newton(p)
    assert options.newton_options(p.parse_args([])).stabilize is None
    assert options.newton_options(p.parse_args(["--stabilize", "0.5"])).stabilize == 0.5
    for bad in ("0", "-1", "nan", "101"):
        with pytest.raises(SystemExit):
            p.parse_args(["--stabilize", bad])
        assert "--stabilize" in capsys.readouterr().err
    with pytest.raises(ValueError, match="stabilize"):
        NewtonOptions(stabilize=0.0)


def test_max_iter_switch(capsys):
    p = argparse.ArgumentParser()
    options.add_newton(p)
    assert options.newton_options(p.parse_args([])).max_iter == NewtonOptions.max_iter
    assert options.newton_options(p.parse_args(["--max-iter", "50"])).max_iter == 50
    for bad in ("0", "-3", "2.5"):
        with pytest.raises(SystemExit):
            p.parse_args(["--max-iter", bad])
        assert "--max-iter" in capsys.readouterr().err


def test_settle_switch():
    p = argparse.ArgumentParser()
    options.add_newton(p)
    assert options.newton_options(p.parse_args([])).settle == 0
    o = options.newton_options(p.parse_args(["--stabilize", "0.5", "--settle", "30"]))
    assert (o.stabilize, o.settle) == (0.5, 30)
    with pytest.raises(UserError, match="--stabilize"):
        options.newton_options(p.parse_args(["--settle", "30"]))


def test_atol_switch(capsys):
    p = argparse.ArgumentParser()
    options.add_newton(p)
    assert options.newton_options(p.parse_args([])).atol is None
    assert options.newton_options(p.parse_args(["--atol", "100"])).atol == 100.0
    for bad in ("0", "-1", "nan"):
        with pytest.raises(SystemExit):
            p.parse_args(["--atol", bad])
        assert "--atol" in capsys.readouterr().err


def test_newton_options_refuse_an_unknown_field():
    p = argparse.ArgumentParser()
    options.add_newton(p)
    with pytest.raises(ValueError, match="no option 'eps'"):
        options.newton_options(p.parse_args([]), eps=0.1)


def test_paper_noise_cap_is_the_default_under_paper_only_and_goes_into_the_key():
    """``add_newton(paper_noise_cap=...)``: ``--noise-cap`` defaults to it with
    ``--paper`` and to NOISE_CAP without; a value given wins; the resolved value is in
    ``args`` (a paper case's resume key holds it, a reduced one's leaves it out as
    before)."""
    from fe2dem.resume import case_key
    p = argparse.ArgumentParser()
    p.add_argument("--paper", action="store_true")
    options.add_newton(p, paper_noise_cap=0.2)
    caps = [options.paper_defaults(p.parse_args(a)).noise_cap
            for a in ([], ["--paper"], ["--paper", "--noise-cap", "0.1"])]
    assert caps == [options.NOISE_CAP, 0.2, 0.1]
    assert options.newton_options(options.paper_defaults(p.parse_args(["--paper"]))
                                  ).noise_cap_rel == 0.2
    reduced = options.paper_defaults(p.parse_args([]))
    paper = options.paper_defaults(p.parse_args(["--paper"]))
    assert "_paper_noise_cap" not in vars(paper)
    assert "noise_cap" not in case_key(reduced) and case_key(paper)["noise_cap"] == 0.2
    plain = argparse.ArgumentParser()
    options.add_newton(plain)                   # no paper default: as before
    assert plain.parse_args([]).noise_cap == options.NOISE_CAP
