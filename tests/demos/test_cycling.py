"""Thermal cycling of frictional RVEs (paper §4, issue #12 item 5), reduced: a column at
5 beta0 ratchets (its corner settles further cycle after cycle and the soil densifies),
and an ellipse RVE at 10 beta0 changes its fabric (grain rotations accumulate, the major
axes turn away from their initial direction) while the column densifies."""

from __future__ import annotations

import numpy as np
import pytest

from test_demos import run_demo

pytest.importorskip("dolfinx")
pytest.importorskip("dem_kernel")


def test_column_ratchets_at_five_beta0(tmp_path):
    """The column ratchets at 5 beta0, and Newton on its frictional RVEs ends every step
    within a bounded number of iterations: with the demo's ``--jump-tol 0.02`` RVEs that
    avalanche between Newton iterates continue from their trial instead of jumping back
    and forth (measured: 3.5 iterations per step, 6 at most, no stalled step; 0.05: 3.8,
    7, 1; with ``--jump-tol 0``: 5.7, 26 and 4)."""
    s = run_demo("granular_column.py", tmp_path, "--cases", "CSR", "--n", "2", "--cycles",
                 "3", "--steps-per-phase", "2", "--beta", "5e-5")
    c = s["cases"][0]
    uy = np.array(c["corner_uy_end_of_cycle_m"])          # back at 0 °C each time
    assert len(uy) == 3
    assert np.all(np.diff(uy) < -1e-5), uy                  # settles > 10 µm per cycle
    assert uy[0] < 0
    assert c["void_ratio_mean_end"] < c["void_ratio_mean_initial"] - 1e-3
    assert c["newton_iterations_max"] <= 12 and c["newton_iterations_mean"] <= 5
    assert c["newton_stalled_steps"] <= 2
    assert 0 <= c["newton_noise_floor_steps"] <= c["newton_stalled_steps"]
    assert s["breakdown"]["rve_jumps"] > 0                  # jumped RVEs were continued


def test_ellipse_fabric_evolves_at_ten_beta0(tmp_path):
    s = run_demo("anisotropy.py", tmp_path, "--rves", "A", "--n", "1", "--cycles", "3",
                 "--steps-per-phase", "2", "--beta", "1e-4")
    c = s["cases"][0]
    rot = np.array(c["grain_rotation_mean_abs_cycle_rad"])
    cos2 = np.array(c["orientation_mean_cos2theta_cycle"])
    assert np.all(np.diff(rot) > 0.01), rot                 # rotations accumulate
    assert rot[0] > 0.01
    # RVE A: major axes horizontal (<cos 2θ> ~ 0.9), turned away from it by cycling
    assert 0.8 < cos2[-1] < c["orientation_mean_cos2theta_initial"] - 1e-3
    assert np.all(np.diff(cos2) < 0), cos2
    assert c["void_ratio_mean_end"] < c["void_ratio_mean_initial"] - 1e-3


def test_the_constant_volume_column_at_five_beta0_does_not_depend_on_the_newton_path(tmp_path):
    """The 2 x 2 constant-volume column at 5 beta0 over three cycles ends at the same
    pressure whether every iterate restarts each RVE from its commit (the paper's scheme,
    element tangent, ``--jump-tol 0``) or Newton runs with the scaled tangent, whose
    first corrections overshoot, and continues jumped RVEs (``--jump-tol 0.02``): the
    continuation is bounded by ``DEMMaterial.jump_reach``. Unbounded, the continued
    RVEs kept the slips of the overshoots and the column lost its whole confinement
    (NSR 0.02 kPa against 15.7 kPa). The end pressure of the two paths agrees to 15 % of
    the initial one, not closer: the last cooling at 5 beta0 is sensitive to the last
    bits of the DEM (scaled path 15.4 kPa with the twelfth session's kernel, 13.2 kPa
    with the thirteenth's, whose grain sums add in another order; the restarting path
    15.8 kPa with both)."""
    args = ("--cases", "CVR", "--n", "2", "--cycles", "3", "--steps-per-phase", "2",
            "--beta", "5e-5")
    plain = run_demo("granular_column.py", tmp_path / "plain", *args, "--jump-tol", "0")
    scaled = run_demo("granular_column.py", tmp_path / "scaled", *args, "--tangent",
                      "scaled", "--atol", "100")
    p, s = plain["cases"][0], scaled["cases"][0]
    assert p["NSR_end_Pa"] > 0.6 * p["NSR_initial_Pa"]          # relaxed, confined
    assert abs(s["NSR_end_Pa"] - p["NSR_end_Pa"]) < 0.15 * p["NSR_initial_Pa"], (
        s["NSR_end_Pa"], p["NSR_end_Pa"])
    assert abs(s["NSR_peak_first_cycle_Pa"] - p["NSR_peak_first_cycle_Pa"]) < (
        0.02 * p["NSR_initial_Pa"])


@pytest.mark.slow
def test_the_constant_volume_column_at_five_beta0_loses_its_confinement(tmp_path):
    """The reduced constant-volume column (4 x 4 cells) at 5 beta0 over six cycles runs
    to the end with the element tangent and the bounded continuation, its stress
    relaxing cycle after cycle until, in a cooling, its RVEs lose their contacts (as one
    RVE of the packing does alone at constant volume, tests/dem/test_thermal.py) and the
    heatings after it do not bring the stress back (about 5 minutes; measured: NSR after
    cycles 1-6 16.2, 12.2, 0, 0, 0, 0 kPa)."""
    s = run_demo("granular_column.py", tmp_path, "--cases", "CVR", "--cycles", "6",
                 "--beta", "5e-5", "--jump-tol", "0.02", "--noise-cap", "0.2",
                 "--noise-cut", "0.25", "--atol", "100", timeout=1800)
    c = s["cases"][0]
    assert c["steps"] == 60
    assert c["NSR_peak_first_cycle_Pa"] > 1.2 * c["NSR_initial_Pa"]   # heating: +35 %
    assert c["NSR_peak_last_cycle_Pa"] < 0.01 * c["NSR_initial_Pa"]   # unjammed
    assert abs(c["NSR_end_Pa"]) < 0.01 * c["NSR_initial_Pa"]
