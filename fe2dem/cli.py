"""The demos' command line: one-line errors, typed validators, user errors without a
traceback.

    parser = cli.DemoParser(description=...)          # adds --debug
    parser.add_argument("--n", type=cli.positive_int, default=4)
    parser.add_argument("--dt", type=cli.positive_float, default=0.01)
    args = parser.parse_args()
    cli.install_error_handler(args)

* A bad command line (an unknown switch, a value outside its range) ends in ONE line on
  stderr, ``<prog>: error: <message> (see --help)``, and exit code 2 (usage), before any
  work. The validators below name the value and its valid range:
  ``--n-radial must be an integer >= 1, got 0``.
* :func:`install_error_handler` makes a :class:`fe2dem.errors.UserError` (bad input
  found after parsing: a corrupt packing file, an output folder in use) or a
  ``fe2dem.mechanics.ConvergenceError`` (Newton failed) end in one line and exit code 1.
  Any other exception is a bug and keeps its traceback; ``--debug`` keeps the traceback
  of every error. Under MPI the rank that reports calls ``MPI.COMM_WORLD.Abort(1)`` so
  that the other ranks do not wait for it forever.

This module needs neither DOLFINx nor MPI to be imported (both are looked up only when an
error is reported).
"""

from __future__ import annotations

import argparse
import math
import re
import sys
import time
from pathlib import Path

from .errors import UserError

#: argparse's "argument --x: must be ..." is shown as "--x must be ..."
_ARGUMENT_PREFIX = re.compile(r"^argument ([^:]+): (must .*)$", re.DOTALL)


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _mpi_comm():
    """MPI.COMM_WORLD if mpi4py is already imported (the demos import it), else None."""
    mpi = sys.modules.get("mpi4py.MPI")
    return None if mpi is None else mpi.COMM_WORLD


def _rank0() -> bool:
    comm = _mpi_comm()
    return comm is None or comm.rank == 0


class DemoParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line (no usage dump), printed by rank 0
    only, with exit code 2; it adds ``--debug`` (keep the tracebacks of errors)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.add_argument("--debug", action="store_true",
                          help="show the traceback of an error instead of one line")

    def error(self, message: str):
        """Print ``<prog>: error: <message> (see --help)`` and exit with code 2."""
        m = _ARGUMENT_PREFIX.match(message)
        message = f"{m.group(1)} {m.group(2)}" if m else message
        if _rank0():
            sys.stderr.write(f"{self.prog}: error: {_one_line(message)} (see --help)\n")
            sys.stderr.flush()
        self.exit(2)


# ------------------------------------------------------------------ typed validators
def _check(parse, ok, what: str):
    """A ``type=`` callable: ``parse(text)``, then refuse values for which ``ok`` is
    false with "must be <what>, got <text>" (argparse adds the option's name)."""
    def convert(text):
        try:
            value = parse(text)
        except (TypeError, ValueError):
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}") from None
        if not ok(value):
            raise argparse.ArgumentTypeError(f"must be {what}, got {text}")
        return value
    convert.__name__ = what
    return convert


def int_at_least(lo: int):
    """``type=`` for an integer ``>= lo``."""
    return _check(int, lambda v: v >= lo, f"an integer >= {lo}")


def float_in(lo: float, hi: float, include_lo: bool = False, include_hi: bool = False):
    """``type=`` for a finite number in the interval from ``lo`` to ``hi`` (open ends
    unless ``include_lo`` / ``include_hi``; ``-inf`` / ``inf`` for no bound)."""
    def ok(v):
        return (math.isfinite(v) and (v >= lo if include_lo else v > lo)
                and (v <= hi if include_hi else v < hi))
    if math.isinf(lo) and math.isinf(hi):
        what = "a finite number"
    elif math.isinf(hi):
        what = f"a finite number {'>=' if include_lo else '>'} {lo:g}"
    elif math.isinf(lo):
        what = f"a finite number {'<=' if include_hi else '<'} {hi:g}"
    else:
        what = (f"a number in {'[' if include_lo else '('}{lo:g}, {hi:g}"
                f"{']' if include_hi else ')'}")
    return _check(float, ok, what)


positive_int = int_at_least(1)
nonnegative_int = int_at_least(0)
finite_float = float_in(-math.inf, math.inf)
positive_float = float_in(0.0, math.inf)
nonnegative_float = float_in(0.0, math.inf, include_lo=True)
#: a relative tolerance: 0 < tol < 1
tolerance = float_in(0.0, 1.0)
#: a relative tolerance where 0 switches the test off: 0 <= tol < 1
tolerance_or_off = float_in(0.0, 1.0, include_lo=True)


# ------------------------------------------------------------ errors after parsing
def user_error_types() -> tuple[type, ...]:
    """The exceptions reported as one line: UserError, and ConvergenceError if
    ``fe2dem.mechanics`` is loaded (looked up, not imported: it needs DOLFINx)."""
    mech = sys.modules.get("fe2dem.mechanics")
    return (UserError,) + ((mech.ConvergenceError,) if mech is not None else ())


def report(exc: BaseException, prog: str | None = None) -> None:
    """Print ``<prog>: error: <message>`` as one line on stderr; under MPI with several
    ranks, abort them all (rank 0 prints; another rank prints only if rank 0 has not
    aborted the job within a second, i.e. when the error is its alone)."""
    prog = prog or Path(sys.argv[0]).name
    comm = _mpi_comm()
    line = f"{prog}: error: {_one_line(exc)}\n"
    if comm is None or comm.size == 1:
        sys.stderr.write(line)
        sys.stderr.flush()
        return
    if comm.rank != 0:
        time.sleep(1.0)
        line = f"{prog}: error (rank {comm.rank}): {_one_line(exc)}\n"
    sys.stderr.write(line)
    sys.stderr.flush()
    comm.Abort(1)


def install_error_handler(args: argparse.Namespace | None = None) -> None:
    """Report user errors (:func:`user_error_types`) left uncaught by the script as one
    line with exit code 1, through ``sys.excepthook``; other exceptions (bugs) keep the
    default traceback, and so does everything under ``args.debug``."""
    if args is not None and getattr(args, "debug", False):
        return
    default = sys.excepthook

    def hook(kind, exc, tb):
        if isinstance(exc, user_error_types()):
            report(exc)
        else:
            default(kind, exc, tb)
    sys.excepthook = hook


# ------------------------------------------------------------------- packing files
def find_packing(name: str) -> Path:
    """The packing file ``name``: a path, or the name of a shipped packing
    (``dem_kernel.packing_path``); :class:`UserError` if it is neither."""
    import dem_kernel
    if Path(name).is_file():
        return Path(name)
    shipped = Path(dem_kernel.packing_path(Path(name).name))
    if shipped.is_file() and Path(name).name == name:
        return shipped
    raise UserError(f"packing file {name!r} not found (neither a file nor a shipped packing "
                    f"in {shipped.parent}; regenerate the shipped ones with "
                    "`python3 -m dem_kernel.make_packings`)")


def load_packing(path) -> "dem_kernel.Packing":  # noqa: F821
    """``dem_kernel.Packing.load(path)``, a missing or corrupt file (not HDF5, missing
    datasets) reported as a :class:`UserError` naming the file."""
    import dem_kernel
    try:
        return dem_kernel.Packing.load(str(path))
    except dem_kernel.PackingFileError as e:
        raise UserError(str(e)) from e


# ------------------------------------------------------------- physical ranges
#: largest thermal strain |beta (T - T_ref)| a demo accepts. Eqs. 26-30 and the
#: thermo-elastic law are small-strain theory (the paper's cases reach 1e-2), and a DEM
#: RVE held at its strain sees its contact overlaps grow by about beta dT of a centre
#: distance: the kernel declares it unstable at 1/4 (dem_kernel.integrate), so 5 % keeps a
#: factor 5 to that limit.
MAX_THERMAL_STRAIN = 0.05

#: ``dem_kernel.params.MAX_STRAIN_PER_STEP`` (not imported: it would load Numba)
MAX_STRAIN_PER_STEP = 1.0e-3


def check_thermal_strain(parser: argparse.ArgumentParser, option: str, values,
                         factor: float, at: str) -> None:
    """``parser.error`` unless ``|v * factor| <= MAX_THERMAL_STRAIN`` for each value ``v``
    of ``option`` (a temperature with ``factor`` = beta, or a beta with ``factor`` = the
    largest temperature); ``at`` says what ``factor`` is, e.g. ``"beta = 1e-4 1/K"``."""
    if factor == 0:
        return
    bound = MAX_THERMAL_STRAIN / abs(factor)
    for v in values:
        if not abs(v * factor) <= MAX_THERMAL_STRAIN:
            parser.error(f"{option} must satisfy |{option.lstrip('-')}| <= {bound:g} (a "
                         f"thermal strain |beta T| <= {MAX_THERMAL_STRAIN:g} at {at}), "
                         f"got {v:g}")
