"""The plumbing the demos share, so that each demo reads as the method.

    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # run from a checkout
    from fe2dem.demo import comm, rank0, say, gather

* :data:`comm`, :data:`rank0`, :func:`say` (print on rank 0), :func:`gather` (rows of
  every rank on rank 0), :func:`total` (sum over the ranks);
* :func:`packing`: an RVE packing file found and read, or one line naming it;
* :func:`tangents`: the ``--tangent`` choice as the scene's tangent and the RVEs' own;
* :func:`add_tangent`, :func:`add_cycling`: switches two demos share;
* :func:`finish`: the end of a run, on rank 0: the plot data (``plot_data.h5``), the
  pictures with ``--plots`` (:mod:`fe2dem.plots`), then ``summary.json`` with the run's
  time and memory ``"breakdown"`` (:mod:`fe2dem.timing`).
"""

from __future__ import annotations

import resource

import numpy as np
from mpi4py import MPI

from . import cli, timing

comm = MPI.COMM_WORLD
rank0 = comm.rank == 0


def say(*parts) -> None:
    """``print`` on rank 0, flushed."""
    if rank0:
        print(*parts, flush=True)


def gather(a):
    """The rows of ``a`` of every rank, concatenated in rank order, on rank 0 (None
    elsewhere)."""
    parts = comm.gather(np.asarray(a), root=0)
    return np.concatenate(parts) if rank0 else None


def total(value, op=MPI.SUM):
    """``value`` reduced over the ranks (a sum unless ``op``), on every rank."""
    return comm.allreduce(value, op=op)


def peak_rss_bytes() -> int:
    """Peak resident memory of all ranks together [bytes]."""
    return total(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024)


def packing(name: str):
    """(path, packing) of the packing file ``name`` (a path or a shipped packing); a
    missing or corrupt file is a one-line :class:`fe2dem.errors.UserError`."""
    path = cli.find_packing(name)
    return path, cli.load_packing(path)


def public(results: list[dict]) -> list[dict]:
    """The cases as ``summary.json`` holds them: without their ``_`` entries."""
    return [{k: v for k, v in r.items() if not k.startswith("_")} for r in results]


# ------------------------------------------------------------------- switches
TANGENT_CHOICES = ("element", "scaled", "material", "relaxed", "initial", "fd")


def single_step(scene):
    """Run a one-step (steady) scene and close its output: (StepInfo, the stress before
    the step, i.e. the initial or consolidation stress)."""
    stress_initial = scene.stress.copy()
    info = scene.step()
    scene.close()
    return info, stress_initial


def add_tangent(parser) -> None:
    """``--tangent``: the Newton tangent of a scene of DEM RVEs."""
    parser.add_argument("--tangent", default="element", choices=TANGENT_CHOICES,
                        help="Newton tangent: element (isotropic, from the RVE's element "
                             "tests; default), scaled (element, scaled at each point by the "
                             "share of its Eq. 18 contact stiffness the RVE has left: RVEs "
                             "that lose their contacts), material (the DEM stiffness of Eq. 18), "
                             "relaxed (each RVE's relaxed consistent tangent from its "
                             "stiffness matrix), initial (frozen) or fd (finite differences)")


def tangents(choice: str, element, packing=None, params=None):
    """(scene tangent, RVE tangent) of ``--tangent choice``: ``element`` gives the
    element-test matrix ``element`` (Mandel, 3 x 3), ``scaled`` the same matrix scaled
    by each RVE's Eq. 18 stiffness over that of ``packing`` (with DEM ``params``;
    :class:`fe2dem.tangent.ScaledTangent`), ``relaxed`` the RVEs' relaxed consistent
    tangent through ``"material"``; the RVEs' own tangent is ``"relaxed"`` for that
    choice, else ``"affine"`` (Eq. 18)."""
    if choice == "scaled":
        import dem_kernel
        from .material import tensor_to_mandel
        from .tangent import ScaledTangent
        D18 = tensor_to_mandel(dem_kernel.RVEBatch.from_packing(
            packing, 1, params).committed_response().tangent)[0]
        return ScaledTangent(element, float(np.trace(D18))), "affine"
    scene = element if choice == "element" else "material" if choice == "relaxed" else choice
    return scene, "relaxed" if choice == "relaxed" else "affine"


def add_cycling(parser, cycles: tuple, n: tuple, steps: tuple, dt_hours: tuple) -> None:
    """The square-wave column switches: ``--cycles``, ``--n``, ``--steps-per-phase``,
    ``--dt-hours``, ``--T-high``, ``--conductivity``, ``--skip-tol``, ``--verbose``; each
    tuple is (default, --paper default), the defaults being applied by the demo."""
    parser.add_argument("--cycles", type=cli.positive_int, default=None,
                        help=f"heating-cooling cycles, >= 1 (default {cycles[0]}; "
                             f"--paper: {cycles[1]})")
    parser.add_argument("--n", type=cli.positive_int, default=None,
                        help=f"cells per side, >= 1 (default {n[0]}; --paper: {n[1]})")
    parser.add_argument("--steps-per-phase", type=cli.positive_int, default=None,
                        help=f"time steps per heating (or cooling) phase, >= 1 (default "
                             f"{steps[0]}; --paper: {steps[1]})")
    parser.add_argument("--dt-hours", type=cli.positive_float, default=None,
                        help=f"time step [h], > 0 (default {dt_hours[0]:g}; --paper: "
                             f"{dt_hours[1]:g}); a phase lasts steps-per-phase x dt")
    parser.add_argument("--T-high", type=cli.finite_float, default=100.0,
                        help="heating temperature [°C] (default 100; negative: cooling)")
    parser.add_argument("--conductivity", type=cli.positive_float, default=2.4,
                        help="target bulk conductivity [W/(m K)], > 0, for the eta "
                             "calibration")
    parser.add_argument("--skip-tol", type=cli.nonnegative_float, default=1e-5,
                        help="Gauss points whose strain and thermal strain increments are "
                             "below this reuse their committed response through the "
                             "element-test tangent instead of running DEM (DEMMaterial "
                             "skip_tol; 0: never)")
    parser.add_argument("--verbose", action="store_true", help="one line per time step")


# ------------------------------------------------------------------ the end of a run
def finish(folder, demo: str, summary: dict, results: list[dict], plots: bool,
           constants: dict | None = None) -> None:
    """On rank 0: write every case's ``_plot`` data and ``constants`` to
    ``plot_data.h5``, draw the pictures if ``plots`` (:func:`fe2dem.plots.draw`, from
    that file, as ``python -m fe2dem.plots OUT`` does), then write ``summary.json``
    (last, atomic, ``"complete": true``) with the ``"breakdown"`` of the run's wall time
    and memory (:meth:`fe2dem.timing.Timers.summary`; the other ranks' parts as of their
    last ``Scene.close``)."""
    if not rank0:
        return
    from . import plots as post
    with timing.RUN("output"):
        post.write_data(folder.path, [r.get("_plot", {}) for r in results], constants or {})
        if plots:
            post.draw(folder.path, {**summary, "run": {"demo": demo}})
    folder.write_summary({**summary, "breakdown": timing.RUN.summary()})


# ------------------------------------------------------------------ column histories
def boundary_history(scene, sides: dict, corner) -> dict:
    """The history of a column case at its start: time [h], the mean normal stress on
    each of ``sides`` (name -> facet tag; compression positive), the displacement at
    ``corner`` (1, 2), and the (empty) Newton iterations, stall flags and noise floors
    (``NewtonResult.noise_floor``) per step."""
    hist = {"t_h": [0.0]}
    hist.update({name: [-scene.mean_normal_stress(tag)] for name, tag in sides.items()})
    hist.update(corner=[scene.displacement_at(corner)[0].tolist()], newton=[], stalled=[],
                noise_floor=[])
    return hist


def record_boundary(hist: dict, scene, info, sides: dict, corner) -> None:
    """Append the state after a step (``info``: its StepInfo) to ``hist``
    (:func:`boundary_history`); collective."""
    hist["t_h"].append(scene.t / 3600.0)
    for name, tag in sides.items():
        hist[name].append(-scene.mean_normal_stress(tag))
    hist["corner"].append(scene.displacement_at(corner)[0].tolist())
    hist["newton"].append(info.newton.iterations)
    hist["stalled"].append(bool(info.newton.stalled))
    n = len(hist["stalled"]) - 1        # steps before this one (lists older checkpoints lack)
    # ||R|| accepted by the noise-floor test (0: none)
    hist.setdefault("noise_floor", [0.0] * n).append(float(info.newton.noise_floor))
    # damper force / internal force of a stabilised step (0: none; NewtonOptions.stabilize)
    hist.setdefault("stabilization", [0.0] * n).append(
        float(info.newton.stabilization if info.newton.stabilized else 0.0))
    # ... and what it left at the end of the step (settle), with its sub-increments
    hist.setdefault("imbalance", [0.0] * n).append(
        float(info.newton.imbalance if info.newton.stabilized else 0.0))
    hist.setdefault("settled", [0] * n).append(int(info.newton.settled))
    # steps that needed the unbounded fallback (NewtonOptions.unbound_fallback)
    hist.setdefault("unbounded", [False] * n).append(bool(info.newton.unbounded))


# ------------------------------------------------------------------ resumable cases
def open_case(out, name: str, args, every: int, progress, n_steps: int, **case):
    """(checkpoints, result): the :class:`fe2dem.resume.CaseCheckpoints` of the case
    ``name`` (identified by ``args`` and ``case``, :func:`fe2dem.resume.case_key`) and, if
    ``--resume`` finds it finished in an earlier run, its result (its steps counted as
    done in ``progress``); else None."""
    from .resume import CaseCheckpoints, case_key
    checkpoints = CaseCheckpoints(out, name, case_key(args, **case), comm,
                                  resume=args.resume, every=every, say=say)
    done = checkpoints.result()
    if done is not None:
        progress.done(n_steps)
    return checkpoints, done


def start_case(scene, checkpoints, hist: dict, progress, stem, every: int) -> dict:
    """Go on from the case's last checkpoint (``--resume``) or start it: the history to
    continue, the XDMF output ``stem`` (``_from_step<k>`` for a resumed case) written
    every ``every`` steps, the initial state written."""
    from .io import Output
    k0, hist = checkpoints.start(scene, hist)
    progress.done(k0)
    scene.output = Output(f"{stem}_from_step{k0}" if k0 else stem, scene.spaces)
    scene.output_every = every
    scene.write()
    return hist
