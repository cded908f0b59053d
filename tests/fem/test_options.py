"""The demos' shared command-line switches (fe2dem.options)."""

import argparse

from fe2dem import options


def test_newton_options_map_to_scene_arguments():
    p = argparse.ArgumentParser()
    options.add_newton(p, stall_atol_rel=1e-2)
    options.add_dem(p, warm_start=False)
    options.add_plots(p)
    a = p.parse_args([])
    assert options.newton_kwargs(a) == dict(eps_f=0.01, atol_rel=1e-10, stall_tol=0.03,
                                            stall_atol_rel=1e-2, acceleration=None)
    assert (a.warm_start, a.predictor, a.relaxation, a.plots, a.storage) == (
        False, True, "fire", False, None)
    a = p.parse_args(["--stall-tol", "0", "--stall-atol-rel", "0", "--warm-start",
                      "--no-predictor", "--plots", "--storage", "/scratch", "--aitken"])
    kw = options.newton_kwargs(a)
    assert kw["stall_tol"] is None and kw["stall_atol_rel"] is None     # 0: off
    assert kw["acceleration"] == "aitken"
    assert a.warm_start and not a.predictor and a.plots and a.storage == "/scratch"
