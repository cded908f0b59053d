"""scripts/in-env: paths mean the same file inside and outside, `python` and oversubscribed
`mpirun` work, and the native route copes with a minimal Debian 13 (empty apt lists).

pytest itself usually runs *inside* the environment (launched through the wrapper), where
a nested ``scripts/in-env`` takes the native route. So the chroot route is checked in two
ways: the folders the wrapper bound must be the host's own (the wrapper exports each one's
device and inode as seen on the host, ``FE2DEM_ENV_BINDS``), and its path plan is run
against a fake root (``--print-binds``). Tests that drive the chroot route end to end run
only when pytest is started on the host side.
"""

import os
import re
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
WRAPPER = REPO / "scripts" / "in-env"


def run(args, cwd=REPO, env=None, timeout=300):
    """Run ``args`` and return the CompletedProcess (text, both streams captured)."""
    return subprocess.run([str(a) for a in args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout)


def binds_from_env():
    """The wrapper's ``FE2DEM_ENV_BINDS``: {path: (st_dev, st_ino) seen on the host}."""
    binds = {}
    for line in os.environ.get("FE2DEM_ENV_BINDS", "").splitlines():
        ids, path = line.split(" ", 1)
        dev, ino = ids.split(":")
        binds[path] = (int(dev), int(ino))
    return binds


def child_route():
    """The route a nested call of the wrapper takes from here."""
    proc = run([WRAPPER, "sh", "-c", "echo $FE2DEM_ENV_ROUTE"], timeout=600)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout.strip()


# -- item 2: paths -------------------------------------------------------------------------

@pytest.mark.skipif(os.environ.get("FE2DEM_ENV_ROUTE") != "chroot",
                    reason="pytest does not run inside the chroot route of scripts/in-env")
def test_bound_folders_are_the_hosts_own():
    """/tmp, $HOME and the checkout's parent inside are the host's folders (same device
    and inode as the wrapper saw on the host), not a private tmpfs or the root's /root."""
    binds = binds_from_env()
    expected = {os.path.realpath("/tmp"), str(REPO.parent)}
    if not os.path.realpath(os.environ["HOME"]).startswith(("/var/", "/usr/", "/etc/", "/opt/")):
        expected.add(os.path.realpath(os.environ["HOME"]))
    assert expected <= set(binds), binds
    for path, ids in binds.items():
        st = os.stat(path)
        assert (st.st_dev, st.st_ino) == ids, path


def fake_root(tmp_path):
    """A folder shaped like the environment root for ``--print-binds``."""
    root = tmp_path / "root"
    for d in ("usr/bin", "etc", "var", "opt", "tmp", "home", "root"):
        (root / d).mkdir(parents=True)
    (root / "etc" / "hostname").write_text("fake\n")
    (root / "mnt").symlink_to(tmp_path)               # a symlink leading out of the root
    return root


def plan(tmp_path, *args, cwd=REPO):
    env = dict(os.environ, FE2DEM_ROOT=str(fake_root(tmp_path)))
    return run([WRAPPER, "--print-binds", "python3", "x.py", *args], cwd=cwd, env=env)


def bound(proc):
    return [line.split(" ", 1)[1] for line in proc.stdout.splitlines()]


def test_plan_binds_tmp_home_and_a_users_folder(tmp_path):
    proc = plan(tmp_path, "--out", str(tmp_path / "new" / "sub"), "--log=/home/nobody-fe2dem/x")
    assert proc.returncode == 0, proc.stderr
    paths = bound(proc)
    assert os.path.realpath("/tmp") in paths and str(REPO.parent) in paths
    assert "/home" in paths                         # deepest existing folder of /home/nobody...
    assert not any(p in ("/", "/usr", "/etc", "/var") for p in paths)


@pytest.mark.parametrize("arg", ["--out=/usr/nonexistent-fe2dem/x", "/nonexistent-fe2dem/out",
                                 "../" * 30 + "nonexistent-fe2dem"])
def test_plan_refuses_a_path_inside_the_roots_system_folders(tmp_path, arg):
    proc = plan(tmp_path, arg)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith("in-env: ")
    assert "would be written inside the environment root" in proc.stderr


def test_plan_keeps_the_roots_own_files_and_binds_host_only_folders(tmp_path):
    """/etc/hostname exists in the (fake) root: the root's file, nothing bound; /usr/share
    exists here but not in the fake root: the host's folder is bound, hiding nothing;
    /proc and /dev are the host's already."""
    proc = plan(tmp_path, "/etc/hostname", "/usr/share", "/proc/self/status", "/dev/null")
    assert proc.returncode == 0, proc.stderr
    assert "/etc" not in bound(proc) and "/etc/hostname" not in bound(proc)
    assert "/usr/share" in bound(proc)
    assert not any(p.startswith(("/proc", "/dev")) for p in bound(proc))


def test_plan_refuses_a_mount_point_behind_a_symlink_of_the_root(tmp_path):
    if not os.path.isdir("/mnt"):
        pytest.skip("no /mnt here")
    proc = plan(tmp_path, "/mnt/fe2dem-out")
    assert proc.returncode == 2 and "symlink" in proc.stderr


def test_plan_refuses_a_system_current_folder(tmp_path):
    proc = plan(tmp_path, cwd="/")
    assert proc.returncode == 2 and "current folder /" in proc.stderr


@pytest.fixture(scope="module")
def host_side():
    """Skip unless the wrapper takes the chroot route from here (pytest on the host)."""
    if os.environ.get("FE2DEM_ENV_ROUTE"):
        pytest.skip("pytest runs inside the environment: a nested in-env is native; "
                    "test_bound_folders_are_the_hosts_own checks the binds")
    if child_route() != "chroot":
        pytest.skip("the wrapper takes the native route on this machine")


def test_files_written_under_tmp_and_home_land_on_the_host(host_side, tmp_path):
    home_file = Path.home() / f".fe2dem-in-env-test-{os.getpid()}"
    code = (f"open({str(tmp_path / 'f')!r}, 'w').write('tmp');"
            f"open({str(home_file)!r}, 'w').write('home')")
    try:
        proc = run([WRAPPER, "python3", "-c", code])
        assert proc.returncode == 0, proc.stderr
        assert (tmp_path / "f").read_text() == "tmp" and home_file.read_text() == "home"
    finally:
        home_file.unlink(missing_ok=True)


def test_refused_path_runs_nothing(host_side, tmp_path):
    marker = tmp_path / "ran"
    proc = run([WRAPPER, "python3", "-c", f"open({str(marker)!r}, 'w')",
                "--out", "/nonexistent-fe2dem/x"])
    assert proc.returncode == 2 and proc.stderr.startswith("in-env: ")
    assert not marker.exists()


# -- item 10: the card's command -----------------------------------------------------------

def test_python_name_works_through_the_wrapper():
    proc = run([WRAPPER, "python", "-c", "import sys; print(sys.version_info[0])"])
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "3"


@pytest.mark.mpi
def test_mpirun_may_start_more_ranks_than_cores():
    proc = run([WRAPPER, "mpirun", "-n", "4", "python3", "-c",
                "import sys; from mpi4py import MPI; sys.stdout.write(f'rank{MPI.COMM_WORLD.rank}\\n')"])
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert sorted(int(r) for r in re.findall(r"rank(\d+)", proc.stdout)) == [0, 1, 2, 3]


# -- item 11: native route on a minimal Debian 13 -----------------------------------------

STUBS = {
    # python3 without DOLFINx, as on a fresh debian:trixie-slim
    "python3": "exit 1",
    "apt-config": "echo \"L='$STUB_DIR/lists/'\"",
    "apt-cache": 'if ls "$STUB_DIR"/lists/*_Packages >/dev/null 2>&1; then '
                 'echo "  Candidate: $STUB_CANDIDATE"; else echo "  Candidate: (none)"; fi',
    "apt-get": 'echo "$*" >> "$STUB_DIR/apt-get.log"; '
               'case "$*" in *update*) touch "$STUB_DIR/lists/deb_dists_trixie_main_Packages";; esac',
}


def stub_host(tmp_path, lists_empty, candidate):
    """PATH stubs of a Debian host's python3 and apt, a fake ready root; returns env."""
    stub = tmp_path / "stub"
    (stub / "bin").mkdir(parents=True)
    (stub / "lists").mkdir()
    if not lists_empty:
        (stub / "lists" / "deb_dists_main_Packages").touch()
    for name, body in STUBS.items():
        path = stub / "bin" / name
        path.write_text(f"#!/bin/sh\n{body}\n")
        path.chmod(0o755)
    stamp = run(["bash", "-c", f'eval "$(sed -n "/^PKGS=/,/^STAMP_TEXT=/p" {WRAPPER})"; '
                 'printf %s "$STAMP_TEXT"']).stdout
    root = tmp_path / "root"
    (root / "usr" / "bin").mkdir(parents=True)
    (root / ".fe2dem-complete").write_text(stamp + "\n")
    return dict(os.environ, PATH=f"{stub / 'bin'}:{os.environ['PATH']}", STUB_DIR=str(stub),
                STUB_CANDIDATE=candidate, FE2DEM_ROOT=str(root))


def apt_calls(tmp_path):
    log = tmp_path / "stub" / "apt-get.log"
    return log.read_text().splitlines() if log.exists() else []


@pytest.mark.skipif(os.geteuid() != 0, reason="apt-get update is only run as root")
def test_native_route_updates_empty_apt_lists_first(tmp_path):
    """Fresh Debian 13: no lists yet, so apt-cache knows no python3-dolfinx until
    apt-get update; the wrapper must update and install, not build a chroot."""
    env = stub_host(tmp_path, lists_empty=True, candidate="0.9.0-10")
    proc = run([WRAPPER, "--setup-only"], env=env)
    assert proc.returncode == 0, proc.stderr
    calls = apt_calls(tmp_path)
    assert calls and "update" in calls[0]
    assert any("install" in c and "python3-dolfinx" in c for c in calls), calls


def test_old_dolfinx_host_takes_the_chroot_route_without_apt(tmp_path):
    """Debian 12: lists present, candidate 0.5.2: no apt-get at all, the (fake) root."""
    env = stub_host(tmp_path, lists_empty=False, candidate="1:0.5.2-2")
    proc = run([WRAPPER, "--setup-only"], env=env)
    assert proc.returncode == 0, proc.stderr
    assert apt_calls(tmp_path) == []
    assert (Path(env["FE2DEM_ROOT"]) / "usr" / "bin" / "python").is_symlink()
