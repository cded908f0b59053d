"""The batch-level kernels of both dimensions: a ``prange`` over the listed RVEs that
hands each one to the 2D or the 3D per-RVE kernel, chosen at compile time by the type of
the grain table (:class:`~dem_kernel.tables.GrainTable` or
:class:`~dem_kernel.tables3d.GrainTable3`).

relax_batch        explicit relaxation (:func:`dem_kernel.integrate.relax_rve`,
                   :func:`dem_kernel.integrate3d.relax_rve3`)
homogenise_batch   Eqs. 13, 17, 18 (:func:`dem_kernel.homogenise.homogenise_rve`,
                   :func:`dem_kernel.homogenise3d.homogenise_rve3`)
"""
from __future__ import annotations

from numba import njit, prange
from numba.extending import overload

from .homogenise import homogenise_rve
from .homogenise3d import homogenise_rve3
from .integrate import relax_rve
from .integrate3d import relax_rve3
from .tables import GrainTable
from .tables3d import GrainTable3


def _is(grains, table) -> bool:
    return getattr(grains, "instance_class", None) is table


def _relax_one(r, w, grains, st, load, ctl, work):
    """Relax RVE ``r`` on worker ``w``: (status, steps, pair count, ratio)."""
    raise NotImplementedError("only callable from Numba kernels")


@overload(_relax_one)
def _relax_one_impl(r, w, grains, st, load, ctl, work):
    if _is(grains, GrainTable):
        return lambda r, w, grains, st, load, ctl, work: relax_rve(r, w, grains, st, load,
                                                                   ctl, work)
    if _is(grains, GrainTable3):
        return lambda r, w, grains, st, load, ctl, work: relax_rve3(r, w, grains, st, load,
                                                                    ctl, work)
    return None


def _homogenise_one(grains, st, r, a, law, seeds, out):
    """Homogenise RVE ``r`` into row ``r`` of ``out`` (2D superellipses: normals
    started from ``seeds``, see :func:`dem_kernel.homogenise.contact_sums`)."""
    raise NotImplementedError("only callable from Numba kernels")


@overload(_homogenise_one)
def _homogenise_one_impl(grains, st, r, a, law, seeds, out):
    if _is(grains, GrainTable):
        return lambda grains, st, r, a, law, seeds, out: homogenise_rve(grains, st, r, a,
                                                                        law, seeds, out)
    if _is(grains, GrainTable3):
        return lambda grains, st, r, a, law, seeds, out: homogenise_rve3(grains, st, r, a,
                                                                         law, out)
    return None


@njit(cache=True, parallel=True, error_model="numpy")
def relax_batch(rve_list, nworkers, grains, st, load, ctl, work, out):
    """Relax the RVEs listed in ``rve_list`` over ``nworkers`` threads (cyclic split).

    Parameters
    ----------
    grains : GrainTable or GrainTable3   the batch's grains (dem_kernel.tables, tables3d)
    st : StateArrays(3)     trial state, relaxed in place (``st.h``: the final cells)
    load : LoadTable(3)     per-RVE ramp
    ctl : RelaxParams       contact law, damping, convergence, scheme
    work : Workspace(3)     scratch; worker ``w`` owns ``work.*[w]`` (also the velocities
                            of the RVE it relaxes: a relaxation starts at rest)
    out : RelaxOut          status, steps, ratio per RVE (written for the listed ones)
    """
    # unpacked before the prange: Numba 0.61 loses writes to a tuple's arrays indexed
    # in a prange body (see dem_kernel.tables)
    out_status, out_steps, out_ratio = out
    npair = st.npair
    m = rve_list.shape[0]
    for w in prange(nworkers):
        for q in range(w, m, nworkers):
            r = rve_list[q]
            status, steps, npr, ratio = _relax_one(r, w, grains, st, load, ctl, work)
            out_status[r] = status
            out_steps[r] = steps
            out_ratio[r] = ratio
            if npr >= 0:
                npair[r] = npr


@njit(cache=True, parallel=True, error_model="numpy")
def homogenise_batch(rve_list, grains, st, a, law, seeds, out):
    """Homogenise the RVEs in ``rve_list`` (prange over RVEs); ``a`` (n_rve,) grain
    length factors, ``seeds`` the warm-start normals per pair slot of ``st`` (2D
    superellipses; (0, 2): the full search), ``out``
    :class:`~dem_kernel.homogenise.Outputs` (2D) or :class:`~dem_kernel.tables3d.Outputs3`."""
    for q in prange(rve_list.shape[0]):
        r = rve_list[q]
        _homogenise_one(grains, st, r, a[r], law, seeds, out)
