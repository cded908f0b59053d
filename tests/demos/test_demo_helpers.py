"""fe2dem.demo: the plumbing the demos share (tangent choice, shared switches, the
summary's cases, plot data that reads back as written)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mpi4py")

from fe2dem import cli, demo, plots  # noqa: E402


@pytest.mark.parametrize("choice, scene, rve", [("element", "E", "affine"),
                                                ("relaxed", "material", "relaxed"),
                                                ("material", "material", "affine"),
                                                ("fd", "fd", "affine")])
def test_tangent_choice(choice, scene, rve):
    assert demo.tangents(choice, "E") == (scene, rve)


def test_cycling_switches_defaults_and_ranges():
    parser = cli.DemoParser(prog="x")
    demo.add_cycling(parser, cycles=(2, 10), n=(4, 8), steps=(5, 10), dt_hours=(6, 3))
    demo.add_tangent(parser)
    args = parser.parse_args([])
    assert (args.cycles, args.n, args.T_high, args.conductivity, args.skip_tol,
            args.verbose, args.tangent) == (None, None, 100.0, 2.4, 1e-5, False, "element")
    with pytest.raises(SystemExit):
        parser.parse_args(["--cycles", "0"])
    assert "default 2; --paper: 10" in parser.format_help()


def test_public_drops_the_private_entries():
    assert demo.public([{"a": 1, "_plot": {}}]) == [{"a": 1}]


def test_plot_data_reads_back_in_order(tmp_path):
    cases = [{"hist": {"t_h": [0.0, 1.0], "corner": [[0, 1], [2, 3]], "void0": None},
              "profiles": {"0.3": {"T": np.arange(3.0)}, "0.1": {"T": np.ones(2)},
                           "steady": {"T": np.zeros(1)}}}, {}]
    plots.write_data(tmp_path, cases, {"r0": 0.5})
    constants, back = plots.read_data(tmp_path)
    assert constants == {"r0": 0.5} and len(back) == 2 and back[1] == {}
    assert list(back[0]["profiles"]) == ["0.3", "0.1", "steady"]      # as written
    assert np.array_equal(back[0]["hist"]["corner"], [[0, 1], [2, 3]])
    assert "void0" not in back[0]["hist"]
