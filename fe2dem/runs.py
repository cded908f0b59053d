"""A run's output folder: checked before any work, one run at a time, a summary last.

:class:`RunFolder` is created by every demo right after its command line is parsed:

* ``~`` is expanded and the folder created; a folder that cannot be created or written
  is refused with a :class:`~fe2dem.errors.UserError` naming it, before any work;
* an exclusive lock (``fcntl.flock`` on ``<folder>/.lock``, held until the process ends)
  keeps a second run out of the folder: it is refused with one line naming the folder
  and the other run's pid, and changes nothing there;
* the earlier run's ``summary.json`` is removed, with the result files it lists under
  ``"files"`` (XDMF + HDF5 pairs, Gauss-point files, pictures). Nothing else is deleted:
  inputs such as a generated packing, and files of runs that were killed before their
  summary, stay (the new summary's ``"files"`` lists exactly what this run wrote);
* :meth:`RunFolder.write_summary` writes ``summary.json`` last and atomically (a
  temporary file, then ``os.replace``), as strict JSON (:mod:`fe2dem.strict_json`), with
  ``"complete": true`` and a ``"run"`` record: the demo, every command-line argument,
  the command, the package version, the git commit (``null`` outside a git checkout),
  the MPI size, host, pid and start and end times.

What the folder says about a run:

``summary.json`` with ``"complete": true``
    the run finished; every file under ``"files"`` is its own.
``summary.json`` with ``"complete": false``
    the run ended with an exception (``"error"`` gives it) or without writing its
    summary; the files written so far are listed and readable.
no ``summary.json``
    the run is still going (``.lock`` is locked) or was killed (SIGKILL, SIGTERM):
    every step written before the kill is readable (:mod:`fe2dem.io`).
"""

from __future__ import annotations

import atexit
import fcntl
import os
import shlex
import socket
import sys
import tempfile
import time
from pathlib import Path

from . import strict_json, timing
from .errors import UserError

SUMMARY = "summary.json"
LOCK = ".lock"
RESULT_SUFFIXES = (".xdmf", ".png", ".csv", ".txt", ".json")
#: result files by name: the demos' data for their pictures (fe2dem.plots)
RESULT_NAMES = ("plot_data.h5",)


class RunFolder:
    """The output folder of one run (collective: every rank creates it).

    Parameters
    ----------
    path : str or Path
        The folder (``~`` allowed); created if missing.
    args : argparse.Namespace, optional
        Recorded in full in the summary.
    comm : mpi4py communicator, optional
        Rank 0 does the file work; its verdict is broadcast so that every rank raises
        the same :class:`UserError` (no rank is left waiting). ``None``: serial.
    demo : str, optional
        The demo's name, recorded in the summary.
    keep_results : bool
        Keep the result files the earlier summary lists (only the summary goes): for a
        run that resumes an earlier one (``--resume``) and reads back its finished
        cases instead of writing them again.

    Raises
    ------
    UserError
        The folder cannot be created or written, or another run holds it.
    """

    def __init__(self, path, args=None, comm=None, demo: str | None = None,
                 keep_results: bool = False):
        self.path = Path(os.path.expanduser(os.fspath(path)))
        self.args, self.comm, self.demo = args, comm, demo
        self.keep_results = bool(keep_results)
        self.rank = 0 if comm is None else comm.rank
        self.started = time.time()
        self.complete = False
        self._lock_fd = None
        self._before: dict[str, int] = {}
        error = None
        if self.rank == 0:
            try:
                self._prepare()
            except UserError as e:
                error = str(e)
        if comm is not None:
            error = comm.bcast(error, root=0)
        if error is not None:
            raise UserError(error)
        timing.RUN.restart()            # the summary's breakdown is this run's
        if self.rank == 0:
            atexit.register(self._at_exit)

    # -- start ---------------------------------------------------------------------
    def _prepare(self) -> None:
        self._create()
        self._lock()
        self._check_writable()
        self._remove_earlier_summary()
        self._before = self._snapshot()

    def _create(self) -> None:
        if self.path.exists() and not self.path.is_dir():
            raise UserError(f"output folder {self.path}: exists and is not a folder")
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise UserError(f"output folder {self.path}: cannot be created "
                            f"({e.strerror or e})") from None

    def _lock(self) -> None:
        lock = self.path / LOCK
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as e:
            raise UserError(f"output folder {self.path}: not writable "
                            f"({e.strerror or e})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.pread(fd, 200, 0).decode(errors="replace").strip() or "pid unknown"
            os.close(fd)
            raise UserError(f"output folder {self.path} is in use by another run "
                            f"({holder}); wait for it to end or choose another --out") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"pid {os.getpid()} on {socket.gethostname()}\n".encode(), 0)
        self._lock_fd = fd                     # held (open) until the process ends

    def _check_writable(self) -> None:
        try:
            fd, name = tempfile.mkstemp(dir=self.path, prefix=".write-test-")
            os.close(fd)
            os.unlink(name)
        except OSError as e:
            raise UserError(f"output folder {self.path}: not writable "
                            f"({e.strerror or e})") from None

    def _remove_earlier_summary(self) -> None:
        """Remove the earlier summary and the result files it lists as its own."""
        summary = self.path / SUMMARY
        if not summary.exists():
            return
        try:
            files = strict_json.loads(summary.read_text()).get("files", [])
        except (OSError, ValueError, AttributeError):
            files = []
        if self.keep_results or not isinstance(files, list):
            files = []
        for name in files:
            p = self.path / str(name)
            if (str(name) == p.name and p.name not in (SUMMARY, LOCK)
                    and p.is_file() and not p.is_symlink()):
                p.unlink()
        summary.unlink()

    def _snapshot(self) -> dict[str, int]:
        return {p.name: p.stat().st_mtime_ns for p in self.path.iterdir() if p.is_file()}

    # -- end -----------------------------------------------------------------------
    def result_files(self) -> list[str]:
        """Result files written or rewritten by this run (XDMF with their HDF5 data,
        Gauss-point HDF5, pictures, tables), sorted."""
        now = {p.name: p.stat().st_mtime_ns for p in self.path.iterdir()
               if p.is_file() and not p.name.startswith(".")}
        changed = {n for n, m in now.items() if self._before.get(n) != m and n != SUMMARY}
        stems = {n[:-len(".xdmf")] for n in changed if n.endswith(".xdmf")}
        return sorted(n for n in changed
                      if n.endswith(RESULT_SUFFIXES) or n in RESULT_NAMES
                      or (n.endswith(".h5") and (n[:-3] in stems
                                                 or n[:-len("_gauss.h5")] in stems)))

    def record(self) -> dict:
        """The run's provenance: demo, arguments, command, version, commit, MPI size."""
        from .provenance import git_commit, package_version
        return {"demo": self.demo,
                "args": dict(vars(self.args)) if self.args is not None else None,
                "command": shlex.join([sys.executable, *sys.argv]),
                "version": package_version(), "git_commit": git_commit(),
                "mpi_size": 1 if self.comm is None else self.comm.size,
                "host": socket.gethostname(), "pid": os.getpid(),
                "started": time.strftime("%Y-%m-%dT%H:%M:%S%z", time.localtime(self.started)),
                "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                "wall_s": time.time() - self.started}

    def write_summary(self, summary: dict) -> Path:
        """Write ``summary.json`` (rank 0; other ranks return at once): the demo's
        ``summary`` with ``"complete": true``, the ``"run"`` record and ``"files"``.
        Returns its path."""
        if self.rank == 0:
            self._write({"complete": True, **summary, "run": self.record(),
                         "files": self.result_files()})
            self.complete = True
        return self.path / SUMMARY

    def _write(self, data: dict) -> None:
        text = strict_json.dumps(data)
        fd, tmp = tempfile.mkstemp(dir=self.path, prefix=f".{SUMMARY}.", suffix=".tmp")
        umask = os.umask(0)
        os.umask(umask)
        try:
            os.fchmod(fd, 0o666 & ~umask)           # as an ordinary file, not mkstemp's 0600
            with os.fdopen(fd, "w") as f:
                f.write(text + "\n")
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, self.path / SUMMARY)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise

    def close(self) -> None:
        """Release the lock now (it is otherwise held until the process ends) and write
        no failure summary at exit. For scripts and tests that outlive their run."""
        if self.rank == 0:
            atexit.unregister(self._at_exit)
            if self._lock_fd is not None:
                os.close(self._lock_fd)
                self._lock_fd = None

    def _at_exit(self) -> None:
        """At interpreter exit without a summary: ``"complete": false`` and the error."""
        if self.complete:
            return
        exc = getattr(sys, "last_exc", None) or getattr(sys, "last_value", None)
        error = (f"{type(exc).__name__}: {exc}" if exc is not None
                 else "the run ended before writing its summary")
        try:
            self._write({"complete": False, "error": error, "run": self.record(),
                         "files": self.result_files()})
        except OSError as e:
            print(f"could not record the failed run in {self.path / SUMMARY}: {e}",
                  file=sys.stderr)
