"""Command-line switches shared by the demos: Newton's stopping tests, the DEM solver
switches and pictures, with their names, defaults and help texts in one place.

    parser = argparse.ArgumentParser()
    options.add_newton(parser, stall_atol_rel=1e-2)
    options.add_dem(parser, warm_start=False)
    options.add_plots(parser)
    args = parser.parse_args()
    Scene(..., newton=options.newton_options(args, predictor=args.predictor))
"""

from __future__ import annotations

import argparse

from . import cli
from .errors import UserError
from .scene_options import NewtonOptions

#: default of ``--noise-cap`` (``NewtonOptions.noise_cap_rel``)
NOISE_CAP = NewtonOptions.noise_cap_rel
#: its default with ``--paper`` where a demo gives one (:func:`add_newton`'s
#: ``paper_noise_cap``): the paper's 5 beta0 column (CSR, step 181) and anisotropy (RVE C,
#: step 61) stop at measured noise floors of 0.06-0.2 of the internal force norm
PAPER_NOISE_CAP = 0.2


def add_newton(parser: argparse.ArgumentParser, stall_tol: float = 0.03,
               stall_atol_rel: float = 0.0, atol_rel: float = 1e-10,
               stall_committed: bool = False, noise_cut: float = 0.0,
               paper_noise_cap: float | None = None) -> None:
    """``--eps-f``, ``--stall-tol``, ``--stall-atol-rel``, ``--atol-rel``, ``--atol``,
    ``--stall-committed``, ``--noise-cut``, ``--noise-cap``, ``--max-iter``, ``--aitken``,
    ``--anderson``, ``--stabilize``, ``--settle`` (see
    :class:`fe2dem.scene_options.NewtonOptions`); 0 switches a stall test off. All are
    relative tolerances: ``--eps-f`` in (0, 1), the others in [0, 1).
    ``paper_noise_cap``: the default of ``--noise-cap`` under the demo's ``--paper``
    (put into ``args`` by :func:`parse`, so that a case's resume key holds the value
    used)."""
    parser.add_argument("--eps-f", type=cli.tolerance, default=0.01,
                        help="Newton tolerance of Eq. 22, in (0, 1)")
    parser.add_argument("--stall-tol", type=cli.tolerance_or_off, default=stall_tol,
                        help="accept Newton's best iterate once ||R|| stops falling below "
                             "this times ||R0|| (the DEM's noise floor; 0: off)")
    parser.add_argument("--stall-atol-rel", type=cli.tolerance_or_off, default=stall_atol_rel,
                        help="... or below this times the internal force norm (the noise "
                             "floor of steps whose R0 is itself at the noise level; 0: off)")
    parser.add_argument("--atol-rel", type=cli.tolerance_or_off, default=atol_rel,
                        help="absolute Newton floor relative to the internal force norm: "
                             "any iterate below it is accepted, improving or not")
    parser.add_argument("--atol", type=cli.positive_float, default=None, metavar="F",
                        help="absolute Newton floor on ||R|| [N/m in 2D, N in 3D], > 0: "
                             "any iterate below it is accepted (a column whose RVEs lost "
                             "their contacts, whose internal force is all DEM noise; "
                             "default: off, the --atol-rel floor)")
    parser.add_argument("--stall-committed", action=argparse.BooleanOptionalAction,
                        default=stall_committed,
                        help="the stall test also accepts Newton's best iterate once it is "
                             "no worse than the committed state's own residual (the DEM "
                             f"noise floor of the last step; default "
                             f"{'on' if stall_committed else 'off'})")
    parser.add_argument("--noise-cut", type=cli.tolerance_or_off, default=noise_cut,
                        help="noise-floor test: accept a stagnated attempt at its best "
                             "iterate if halving the increment did not bring its residual "
                             "below this times that of the failed attempt (RVEs that "
                             "jumped to other equilibria; 0: off; default "
                             f"{noise_cut:g})")
    paper = ("" if paper_noise_cap is None else
             f"; --paper: {paper_noise_cap:g}, the paper's 5 beta0 runs stop at floors above "
             f"{NOISE_CAP:g}")
    parser.add_argument("--noise-cap", type=cli.tolerance,
                        default=NOISE_CAP if paper_noise_cap is None else None,
                        help="... if that residual is also below this times the internal "
                             f"force norm, in (0, 1) (default {NOISE_CAP:g}{paper})")
    if paper_noise_cap is not None:
        parser.set_defaults(_paper_noise_cap=paper_noise_cap)     # read by parse()
    parser.add_argument("--max-iter", type=cli.int_at_least(1),
                        default=NewtonOptions.max_iter,
                        help="Newton iterations per attempt, >= 1, counted from the last "
                             "iterate in which RVEs jumped to other branches (a collapse "
                             f"under way; default {NewtonOptions.max_iter}; the paper's 5 "
                             "beta0 anisotropy column with RVE B needs 50)")
    parser.add_argument("--aitken", action="store_true",
                        help="Aitken relaxation of the Newton corrections (a too-stiff "
                             "tangent; breaks the two-state cycles of frictional RVEs)")
    parser.add_argument("--anderson", type=cli.nonnegative_int, default=0, metavar="DEPTH",
                        help="Anderson mixing of the last DEPTH Newton corrections (the "
                             "secant information of the iterates; 0: off, the default)")
    parser.add_argument("--stabilize", type=cli.float_in(0, 100, include_hi=True),
                        default=None, metavar="S",
                        help="a step that fails at its last cut is tried again with a "
                             "viscous stress of S times the tangent on the strain "
                             "increment, in (0, 100] (a column that softens faster than "
                             "its load; its force is reported per step; default: off)")
    parser.add_argument("--settle", type=cli.nonnegative_int, default=0, metavar="N",
                        help="with --stabilize: a damped step takes up to N more damped "
                             "sub-increments at its end loads until the damper carries "
                             "less than 1e-3 of the internal force (pseudo-transient "
                             "continuation; the step ends in balance; default 0: off)")


def newton_options(args: argparse.Namespace, **more) -> NewtonOptions:
    """The Newton options of :func:`add_newton` (0 switches a stall test off), with
    ``more`` fields of :class:`~fe2dem.scene_options.NewtonOptions` on top (e.g.
    ``tangent=``, ``predictor=args.predictor``, ``balance_initial_stress=True``)."""
    return NewtonOptions(eps_f=args.eps_f, atol_rel=args.atol_rel,
                         atol=getattr(args, "atol", None),
                         stall_tol=args.stall_tol or None,
                         stall_atol_rel=args.stall_atol_rel or None,
                         stall_committed=bool(getattr(args, "stall_committed", False)),
                         noise_cut=getattr(args, "noise_cut", 0.0) or None,
                         noise_cap_rel=getattr(args, "noise_cap", NOISE_CAP),
                         stabilize=getattr(args, "stabilize", None),
                         settle=_settle(args),
                         max_iter=getattr(args, "max_iter", NewtonOptions.max_iter),
                         unbound_fallback=getattr(args, "unbound_fallback",
                                                  NewtonOptions.unbound_fallback),
                         **_acceleration(args)).replace(**more)


def _settle(args) -> int:
    """``--settle N``, refused without ``--stabilize``."""
    n = getattr(args, "settle", 0)
    if n and getattr(args, "stabilize", None) is None:
        raise UserError(f"--settle {n} needs the damper: give --stabilize S too")
    return n


def _acceleration(args) -> dict:
    """The ``acceleration`` fields of ``--aitken`` / ``--anderson`` (not both)."""
    depth = getattr(args, "anderson", 0)
    if depth and args.aitken:
        raise UserError("--aitken and --anderson exclude each other: choose one")
    if depth:
        return {"acceleration": "anderson", "anderson_depth": depth}
    return {"acceleration": "aitken" if args.aitken else None}


def add_dem(parser: argparse.ArgumentParser, warm_start: bool,
            warm_start_why: str = "") -> None:
    """``--warm-start``, ``--predictor``, ``--relaxation``, ``--storage``, ``--balance`` (see
    :class:`fe2dem.dem_material.DEMMaterial`, ``NewtonOptions(predictor=...)`` and
    ``dem_kernel.DEMParams.relaxation``, ``RVEBatch(storage=...)`` with
    ``DEMMaterial(page_out_idle=True)``)."""
    parser.add_argument("--warm-start", action=argparse.BooleanOptionalAction,
                        default=warm_start,
                        help="Newton iterations continue each RVE from its previous trial "
                             "instead of its committed state (default "
                             f"{'on' if warm_start else 'off'}{warm_start_why})")
    parser.add_argument("--predictor", action=argparse.BooleanOptionalAction, default=True,
                        help="first Newton iterate of a step from the tangent (no DEM run "
                             "at the committed displacement; default on)")
    parser.add_argument("--relaxation", choices=("damped", "fire"), default="fire",
                        help="DEM relaxation after the load ramp: damped leapfrog or FIRE "
                             "(default fire)")
    parser.add_argument("--storage", default=None,
                        help="folder for file-backed RVE states: idle RVEs are paged out "
                             "to it and the kernel may evict any RVE not at work when "
                             "memory is short (paper §2.3.4; default: in memory)")
    add_balance(parser)


def add_rve_solver(parser: argparse.ArgumentParser) -> None:
    """``--rve-solver`` (``dem_kernel.DEMParams.solver``, disk RVEs)."""
    parser.add_argument("--rve-solver", choices=("explicit", "polish", "implicit"),
                        default="explicit",
                        help="RVE update: explicit ramp and relaxation (default), the same "
                             "then polished to an exact equilibrium by Newton on the RVE's "
                             "stiffness matrix (polish), or that Newton on the whole "
                             "increment, explicit where it fails (implicit)")


def add_jump_tol(parser: argparse.ArgumentParser, default: float = 0.0) -> None:
    """``--jump-tol`` and ``--jump-reach`` (``DEMMaterial(jump_tol=..., jump_reach=...)``:
    RVEs that jump to another equilibrium between Newton iterates continue from their
    trial while the iterates stay near)."""
    parser.add_argument("--jump-tol", type=cli.nonnegative_float, default=default,
                        help="an RVE whose stress jumps between two Newton iterates by more "
                             "than this times its stress (an avalanche) continues from its "
                             f"trial for the rest of the attempt, >= 0 (default {default:g}; "
                             "0: off)")
    parser.add_argument("--jump-reach", type=cli.positive_float, default=0.6,
                        help="such an RVE continues only while an iterate changes its "
                             "strain increment by at most this times the increment; "
                             "moved further, it restarts from its commit, > 0 (default "
                             "0.6; a large value: unbounded)")
    parser.add_argument("--unbound-fallback", action=argparse.BooleanOptionalAction,
                        default=True,
                        help="a step that fails with the --jump-reach bound after all its "
                             "cuts is tried again without it, before --stabilize or "
                             "giving up (default on)")


def add_balance(parser: argparse.ArgumentParser) -> None:
    """``--balance`` (``DEMMaterial(balance=...)``, :mod:`fe2dem.balance`)."""
    parser.add_argument("--balance", choices=("cost", "mesh"), default="cost",
                        help="under MPI, spread the RVE updates over the ranks by their "
                             "measured DEM cost (cost, default) or let each rank compute "
                             "the Gauss points of its own cells (mesh); same results")


def add_plots(parser: argparse.ArgumentParser) -> None:
    """``--plots`` / ``--no-plots``: PNG pictures, off unless asked."""
    parser.add_argument("--plots", action=argparse.BooleanOptionalAction, default=False,
                        help="write the PNG pictures (a run makes none unless asked)")


def add_output(parser: argparse.ArgumentParser, default: str) -> None:
    """``--out`` (the run folder, ``default`` unless given) and ``--plots``."""
    parser.add_argument("--out", default=default, help="output folder")
    add_plots(parser)


def parse(parser: argparse.ArgumentParser) -> argparse.Namespace:
    """Parse the command line; from then on a user error ends in one line
    (:func:`fe2dem.cli.install_error_handler`; ``--debug``: tracebacks). Switches of
    :func:`add_newton` that exclude each other are refused here, before any work."""
    args = parser.parse_args()
    cli.install_error_handler(args)
    paper_defaults(args)
    if hasattr(args, "eps_f"):
        newton_options(args)
    return args


def paper_defaults(args: argparse.Namespace) -> argparse.Namespace:
    """Put the defaults that depend on ``--paper`` into ``args`` (``--noise-cap`` of a
    demo whose :func:`add_newton` gave ``paper_noise_cap``), so that a case's resume key
    (:func:`fe2dem.resume.case_key`) holds the values used."""
    paper_cap = vars(args).pop("_paper_noise_cap", None)
    if getattr(args, "noise_cap", NOISE_CAP) is None:         # not given
        args.noise_cap = paper_cap if getattr(args, "paper", False) else NOISE_CAP
    return args


def add_resume(parser: argparse.ArgumentParser, every_default_text: str) -> None:
    """``--resume`` and ``--checkpoint-every`` (see :mod:`fe2dem.resume`)."""
    parser.add_argument("--resume", action="store_true",
                        help="go on from what an interrupted run with the same arguments "
                             "left in --out: finished cases are read back, a started one "
                             "continues from its last checkpoint (bit for bit)")
    parser.add_argument("--checkpoint-every", type=cli.nonnegative_int, default=None,
                        help=f"checkpoint every this many steps, >= 0 (0: never; default "
                             f"{every_default_text})")
