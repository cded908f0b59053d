"""The run folder (fe2dem.runs): checked and locked before any work, earlier summary
removed at start, summary written last as strict JSON saying whether the run finished."""

import os
import re
import subprocess
import sys
import tempfile
from argparse import Namespace
from pathlib import Path

import pytest

from fe2dem import strict_json
from fe2dem.errors import UserError
from fe2dem.provenance import git_commit
from fe2dem.runs import RunFolder

CHECKOUT = Path(__file__).resolve().parents[2]


@pytest.fixture
def run_folder():
    """RunFolder factory whose runs are released at the end of the test."""
    made = []

    def make(path, **kw):
        made.append(RunFolder(path, **kw))
        return made[-1]
    yield make
    for r in made:
        r.close()


def test_second_run_is_refused_and_changes_nothing(tmp_path, run_folder):
    first = run_folder(tmp_path / "out")
    (first.path / "summary.json").write_text('{"complete": true}')
    before = {p.name: p.read_bytes() for p in first.path.iterdir()}
    with pytest.raises(UserError, match=re.escape(f"{tmp_path / 'out'} is in use by another "
                                                  f"run (pid {os.getpid()} ")):
        RunFolder(tmp_path / "out")
    assert {p.name: p.read_bytes() for p in first.path.iterdir()} == before
    first.close()
    run_folder(tmp_path / "out")                   # free again once the first one ends


def test_earlier_summary_and_its_files_removed_at_start(tmp_path, run_folder):
    out = tmp_path / "out"
    out.mkdir()
    for name in ("case_A.xdmf", "case_A.h5", "packing.h5", "notes.txt"):
        (out / name).write_text("x")
    (out / "summary.json").write_text(strict_json.dumps(
        {"complete": True, "files": ["case_A.xdmf", "case_A.h5", "../escape.txt"]}))
    (tmp_path / "escape.txt").write_text("x")
    run_folder(out)
    assert sorted(p.name for p in out.iterdir()) == [".lock", "notes.txt", "packing.h5"]
    assert (tmp_path / "escape.txt").exists()     # only plain names inside the folder


def test_summary_complete_strict_and_records_the_run(tmp_path, run_folder):
    args = Namespace(out=str(tmp_path), n=3, T0=[0.0])
    run = run_folder(tmp_path / "out", args=args, demo="demo")
    (run.path / "case.xdmf").write_text("x")
    (run.path / "case.h5").write_text("x")
    (run.path / "case_gauss.h5").write_text("x")
    (run.path / "packing.h5").write_text("x")     # an input, not a result
    path = run.write_summary({"cases": [{"error": float("nan")}]})
    s = strict_json.loads(path.read_text())
    assert s["complete"] is True
    assert s["run"]["args"] == {"out": str(tmp_path), "n": 3, "T0": [0.0]}
    assert s["run"]["demo"] == "demo" and s["run"]["mpi_size"] == 1
    assert s["run"]["git_commit"] == git_commit() and "version" in s["run"]
    assert s["files"] == ["case.h5", "case.xdmf", "case_gauss.h5"]
    assert s["cases"][0]["error"] is None and "not a finite" in s["cases"][0]["undefined"]["error"]
    assert not [p for p in run.path.iterdir() if p.name.endswith(".tmp")]


def test_home_is_expanded(tmp_path, monkeypatch, run_folder):
    monkeypatch.setenv("HOME", str(tmp_path))
    assert run_folder("~/results").path == tmp_path / "results"
    assert (tmp_path / "results").is_dir()


def _unwritable_folder(tmp_path) -> Path:
    d = tmp_path / "read_only"
    d.mkdir()
    d.chmod(0o555)
    try:
        tempfile.TemporaryFile(dir=d).close()
    except OSError:
        return d
    for d in (Path("/sys/kernel"), Path("/proc/sys")):        # root: write bits ignored
        try:
            tempfile.TemporaryFile(dir=d).close()
        except OSError:
            return d
    pytest.skip("no folder that this user cannot write")


def test_unwritable_or_uncreatable_folder_refused(tmp_path):
    (tmp_path / "a_file").write_text("x")
    for bad, why in ((tmp_path / "a_file" / "sub", "cannot be created"),
                     (tmp_path / "a_file", "not a folder"),
                     (_unwritable_folder(tmp_path), "not writable")):
        with pytest.raises(UserError, match=f"output folder {re.escape(str(bad))}: .*{why}"):
            RunFolder(bad)


def test_failed_run_says_so_on_disk(tmp_path):
    code = ("import sys; from fe2dem.runs import RunFolder; "
            "RunFolder(sys.argv[1]); raise RuntimeError('boom')")
    proc = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True,
                          text=True, cwd=CHECKOUT, timeout=60)
    assert proc.returncode == 1
    s = strict_json.loads((tmp_path / "summary.json").read_text())
    assert s["complete"] is False and s["error"] == "RuntimeError: boom"


def test_git_commit_read_without_git(tmp_path):
    assert git_commit(tmp_path) is None
    git = tmp_path / "repo" / ".git"
    (git / "refs" / "heads").mkdir(parents=True)
    (git / "HEAD").write_text("ref: refs/heads/topic\n")
    (git / "refs" / "heads" / "topic").write_text("a" * 40 + "\n")
    assert git_commit(tmp_path / "repo") == "a" * 40
    (git / "refs" / "heads" / "topic").unlink()
    (git / "packed-refs").write_text("# pack-refs\n" + "b" * 40 + " refs/heads/topic\n")
    assert git_commit(tmp_path / "repo") == "b" * 40
