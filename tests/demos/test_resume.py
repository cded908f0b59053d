"""``--resume`` (issue #12, item 3): a column run killed mid-case goes on from its last
checkpoint and ends exactly where the uninterrupted run ends; finished cases are read
back; a checkpoint written with other arguments is not used."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("dolfinx")
pytest.importorskip("dem_kernel")

DEMO = Path(__file__).resolve().parents[2] / "demos" / "granular_column.py"
ARGS = ["--cases", "CSR", "CVR", "--n", "2", "--cycles", "1", "--steps-per-phase", "3",
        "--checkpoint-every", "1"]


def run(out: Path, *extra: str) -> subprocess.CompletedProcess:
    proc = subprocess.run([sys.executable, str(DEMO), "--out", str(out), *ARGS, *extra],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    return proc


def cases(out: Path) -> list[dict]:
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"]
    return [{k: v for k, v in c.items() if k != "wall_s"} for c in s["cases"]]


def kill_after_checkpoint(out: Path, step: int) -> None:
    """Start the run and SIGKILL it once the first case's checkpoint reaches ``step``."""
    meta = out / "checkpoints" / "CSR_beta1e-05.json"
    proc = subprocess.Popen([sys.executable, str(DEMO), "--out", str(out), *ARGS],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 240
    try:
        while time.time() < deadline and proc.poll() is None:
            try:
                if json.loads(meta.read_text())["step"] >= step:
                    break
            except (OSError, ValueError, KeyError):
                pass
            time.sleep(0.05)
        assert proc.poll() is None, "the run ended before it could be killed"
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()


def test_killed_run_resumes_to_the_uninterrupted_result(tmp_path):
    full, cut = tmp_path / "full", tmp_path / "cut"
    run(full)
    kill_after_checkpoint(cut, 2)
    assert not (cut / "summary.json").exists()              # it did not finish
    out = run(cut, "--resume").stdout
    assert "CSR_beta1e-05: resumed at step" in out
    assert cases(cut) == cases(full)                          # bit for bit
    # a second resume reads both finished cases back and gives the same summary
    again = run(cut, "--resume").stdout
    assert again.count("finished in an earlier run") == 2
    assert cases(cut) == cases(full)


def test_checkpoint_with_other_arguments_is_not_used(tmp_path):
    out = tmp_path / "run"
    run(out)
    other = run(out, "--resume", "--T-high", "50").stdout
    assert "written with other arguments" in other
    assert "finished in an earlier run" not in other
    half = cases(out)[0]["NSR_rise_first_heating_Pa"]
    fresh = tmp_path / "fresh"
    run(fresh, "--T-high", "50")
    assert half == cases(fresh)[0]["NSR_rise_first_heating_Pa"]   # computed, not read back


def test_case_key_leaves_out_what_does_not_change_results():
    """A case's key ignores the balance of the RVE updates (same results) and an option
    added later at the value runs had before it (``--rve-solver explicit``), so that a
    run checkpointed before either existed resumes; another solver is another key.
    ``--jump-reach`` counts only with ``--jump-tol`` on, and a run checkpointed before
    the bound existed (unbounded) is not resumed under the bounded default."""
    import argparse

    from fe2dem.resume import case_key

    base = dict(ftol=1e-4, tangent="element", out="x", resume=True)
    old = case_key(argparse.Namespace(**base), case="CVR", beta=1e-5)
    new = case_key(argparse.Namespace(**base, balance="cost", rve_solver="explicit",
                                      noise_cap=0.05, jump_tol=0.0, jump_reach=0.6),
                   case="CVR", beta=1e-5)
    assert new == old and "out" not in new
    other = case_key(argparse.Namespace(**base, balance="mesh", rve_solver="polish"),
                     case="CVR", beta=1e-5)
    assert other != old and other["rve_solver"] == "polish"
    jumps = dict(base, jump_tol=0.02)
    old_jumps = case_key(argparse.Namespace(**jumps), case="CVR", beta=1e-5)
    bounded = case_key(argparse.Namespace(**jumps, jump_reach=0.6), case="CVR", beta=1e-5)
    assert bounded != old_jumps and bounded["jump_reach"] == 0.6
    unbounded = case_key(argparse.Namespace(**jumps, jump_reach=1e9), case="CVR", beta=1e-5)
    assert unbounded == old_jumps
