"""Materials by region (fe2dem.regions): each cell tag's material serves its own points.

Closed form: a bar of two thermo-elastic materials in series (x < L1: material 1,
x > L1: material 2), held at both ends (u_x = 0) and on top and bottom (u_y = 0), heated
uniformly by dT. Both parts are in uniaxial strain; the axial stress is one value and
the lengths' changes cancel:

    sigma_x = M_i eps_i - 2 K_i beta_i dT   (M = K + G, the 2D law),   L1 eps_1 + L2 eps_2 = 0,

so eps_1 = (a_1 - a_2) / (M_1 + M_2 L1 / L2) with a_i = 2 K_i beta_i dT. The solution is
piecewise linear, hence exact on a mesh whose cells do not straddle x = L1.
"""
import numpy as np
import pytest
import ufl
from dolfinx import mesh as dmesh
from mpi4py import MPI

from fe2dem import (BOTTOM, LEFT, RIGHT, TOP, HeatOptions, Roller, Scene, Temperature,
                    ThermoElastic, TimeStepping, UserError, by_region, rectangle)

L1, L2, DT = 0.6, 0.4, 30.0
MATS = ((10e6, 0.25, 1e-4), (40e6, 0.3, 2e-5))      # (E, nu, beta) of regions 1 and 2


def _bar(nx=10, ny=2):
    mesh, _, facets = rectangle.build(nx, ny, L1 + L2, 0.2, comm=MPI.COMM_WORLD)
    tdim = mesh.topology.dim
    n = mesh.topology.index_map(tdim).size_local + mesh.topology.index_map(tdim).num_ghosts
    left = dmesh.locate_entities(mesh, tdim, lambda x: x[0] <= L1 + 1e-9)
    values = np.full(n, 2, dtype=np.int32)
    values[left] = 1
    cells = dmesh.meshtags(mesh, tdim, np.arange(n, dtype=np.int32), values)
    return mesh, cells, facets


def _scene(materials, cells, mesh, facets):
    return Scene(mesh, facets, by_region(cells, materials),
                 heat_options=HeatOptions(mode="steady"),
                 thermal_bcs=[Temperature(s, DT) for s in (LEFT, RIGHT)],
                 mechanical_bcs=[Roller(LEFT, 0), Roller(RIGHT, 0), Roller(BOTTOM, 1),
                                 Roller(TOP, 1)],
                 stepping=TimeStepping(verbose=False))


def test_bimaterial_bar_in_series_is_exact():
    mesh, cells, facets = _bar()
    mats = {t: ThermoElastic(E, nu, b, conductivity=2.0) for t, (E, nu, b) in
            zip((1, 2), MATS)}
    scene = _scene(mats, cells, mesh, facets)
    scene.step()
    K = [E / (2 * (1 - nu)) for E, nu, _ in MATS]
    G = [E / (2 * (1 + nu)) for E, nu, _ in MATS]
    a = [2 * K[i] * MATS[i][2] * DT for i in range(2)]
    M = [K[i] + G[i] for i in range(2)]
    eps1 = (a[0] - a[1]) / (M[0] + M[1] * L1 / L2)
    sigma = M[0] * eps1 - a[0]
    x = scene.gauss_points()
    one = x[:, 0] < L1
    np.testing.assert_allclose(scene.stress[:, 0, 0], sigma, rtol=1e-9)
    eps = scene.spaces.evaluate(ufl.sym(ufl.grad(scene.u)))
    np.testing.assert_allclose(eps[one, 0, 0], eps1, rtol=1e-9)
    np.testing.assert_allclose(eps[~one, 0, 0], -eps1 * L1 / L2, rtol=1e-9)
    # each region's own lateral stress (uniaxial strain of its own law)
    lat = np.where(one, (K[0] - G[0]) * eps1 - a[0], (K[1] - G[1]) * (-eps1 * L1 / L2) - a[1])
    np.testing.assert_allclose(scene.stress[:, 1, 1], lat, rtol=1e-9)
    # outputs join; checkpoints see both regions' states
    out = scene.material.outputs()["volumetric_strain"]
    np.testing.assert_allclose(out[one], eps1, rtol=1e-9)
    state = scene.material.state()
    assert {k.split("/")[0] for k in state} == {"1", "2"}


def test_untagged_region_is_refused_in_one_line():
    mesh, cells, facets = _bar(5, 1)
    with pytest.raises(UserError, match=r"cells tagged \[2\] have no material"):
        _scene({1: ThermoElastic(*MATS[0])}, cells, mesh, facets)


def test_a_callable_builds_each_region_for_its_points():
    mesh, cells, facets = _bar(5, 1)
    sizes = {}

    def make(tag):
        def f(n):
            sizes[tag] = n
            return ThermoElastic(*MATS[tag - 1], n_points=n)
        return f
    scene = _scene({1: make(1), 2: make(2)}, cells, mesh, facets)
    assert sum(sizes.values()) == scene.spaces.n_points
    assert sizes[1] == int((scene.gauss_points()[:, 0] < L1).sum())


class _Marked(ThermoElastic):
    """ThermoElastic with the door's attempt marks (None: cannot be repeated, as a
    warm-started DEMMaterial's)."""
    mark = 0

    def attempt_mark(self):
        return self.mark

    def rewind(self, mark):
        self.rewound = mark


def test_attempt_marks_join_and_none_in_one_region_is_none_for_all():
    """The stall test may go back to an iterate only if every region can repeat its
    update: the joined mark is None as soon as one region's is."""
    mesh, cells, facets = _bar(5, 1)
    scene = _scene({t: _Marked(*MATS[t - 1]) for t in (1, 2)}, cells, mesh, facets)
    m = scene.material
    assert m.attempt_mark() == {1: 0, 2: 0}
    m.rewind({1: 0, 2: 0})
    assert [r.rewound for r in m.materials.values()] == [0, 0]
    m.materials[2].mark = None
    assert m.attempt_mark() is None


class _Copied(ThermoElastic):
    """ThermoElastic with the door's trial copies (None: nothing to copy; restore_trial
    answers ``ok``)."""
    snap, ok, moved = "trial", True, 0

    def rearranged(self):
        return self.moved

    def trial_snapshot(self):
        return self.snap

    def restore_trial(self, snap):
        self.restored = snap
        return self.ok


def test_trial_snapshots_join_and_one_region_without_a_copy_or_a_restore_fails_all():
    """Going back to a best iterate through trial copies needs one from every region;
    the joined restore succeeds only if every region's does. The points that went over
    to other branches (``rearranged``) add up over the regions."""
    mesh, cells, facets = _bar(5, 1)
    scene = _scene({t: _Copied(*MATS[t - 1]) for t in (1, 2)}, cells, mesh, facets)
    m = scene.material
    assert m.trial_snapshot() == {1: "trial", 2: "trial"}
    assert m.restore_trial({1: "a", 2: "b"})
    assert [r.restored for r in m.materials.values()] == ["a", "b"]
    m.materials[1].ok = False
    assert not m.restore_trial({1: "a", 2: "b"})
    m.materials[2].snap = None
    assert m.trial_snapshot() is None
    m.materials[1].moved, m.materials[2].moved = 3, 4     # rearranged: the regions' sum
    assert m.rearranged() == 7
