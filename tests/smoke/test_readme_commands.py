"""The README's quick-start commands need no `make`, and CI runs exactly the test one.

A ``--variant=apt`` Debian 13 root (the environment itself, where pytest usually runs) is
such a minimal system: the commands are run here through a nested ``scripts/in-env``.
"""

import re
import shlex
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def quick_start_commands():
    """The indented command lines of the README's "Quick start" section, in order."""
    text = (REPO / "README.md").read_text()
    section = text.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    paragraphs = re.split(r"\n\s*\n", section)
    blocks = [p for p in paragraphs if p.startswith("    ")]
    return [b.strip() for b in blocks]


def demo_and_test_commands():
    cmds = quick_start_commands()
    assert len(cmds) >= 2, cmds
    return cmds[0], cmds[1]


def test_quick_start_commands_need_no_make():
    for cmd in demo_and_test_commands():
        words = shlex.split(cmd)
        assert "make" not in words, cmd
        assert words[0] == "scripts/in-env", cmd


def test_ci_runs_the_readme_test_command():
    _, test_cmd = demo_and_test_commands()
    lines = [l.strip() for l in (REPO / ".ci" / "run").read_text().splitlines()]
    calls = [l for l in lines if l.startswith("scripts/in-env")]
    assert len(calls) == 1, calls
    assert shlex.split(calls[0])[:len(shlex.split(test_cmd))] == shlex.split(test_cmd)
    assert not any(re.match(r"make\b", l) for l in lines)


def run_ci(tmp_path, body):
    """``.ci/run`` on one generated test file; returns the CompletedProcess."""
    test_file = tmp_path / "test_generated.py"
    test_file.write_text(body)
    return subprocess.run([str(REPO / ".ci" / "run"), str(test_file), "-p", "no:cacheprovider"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=600)


def test_ci_passes_and_fails_with_pytest(tmp_path):
    """The README's test command runs here (no make) and .ci/run reports its status."""
    ok = run_ci(tmp_path, "def test_ok():\n    assert 1 + 1 == 2\n")
    assert ok.returncode == 0, ok.stdout + ok.stderr
    assert "1 passed" in ok.stdout
    bad = run_ci(tmp_path, "def test_bad():\n    assert 1 + 1 == 3\n")
    assert bad.returncode != 0 and "1 failed" in bad.stdout


def test_readme_demo_command_starts():
    demo_cmd, _ = demo_and_test_commands()
    proc = subprocess.run(shlex.split(demo_cmd) + ["--help"], cwd=REPO, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert "--out" in proc.stdout


@pytest.mark.slow
def test_readme_demo_command_runs(tmp_path):
    demo_cmd, _ = demo_and_test_commands()
    proc = subprocess.run(shlex.split(demo_cmd) + ["--out", str(tmp_path / "out")], cwd=REPO,
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "out" / "summary.json").exists()
