"""fe2dem.timing: exclusive nested sections that add up to the wall time, the DEM time
split by step counts, absorbing sections, the progress line's split and the memory
split of a DEM scene (its DEM state is the batch's arrays, every one counted once)."""

from __future__ import annotations

import numpy as np
import pytest

from fe2dem import timing
from fe2dem.progress import Progress


class Clock:
    """A clock the test advances by hand."""

    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t

    def tick(self, dt):
        self.t += dt


def test_nested_sections_are_exclusive_and_add_up():
    """A section inside another is not counted in the outer one; the parts and the rest
    add up to the wall time exactly."""
    c = Clock()
    t = timing.Timers(clock=c)
    c.tick(1.0)                                    # rest
    with t("data"):
        c.tick(2.0)
        with t("dem"):
            c.tick(5.0)
            with t("homogenisation"):
                c.tick(0.5)
            c.tick(1.0)
        c.tick(0.25)
    with t("linear"):
        c.tick(3.0)
    c.tick(0.75)                                   # rest
    p = t.parts()
    assert p["data"] == pytest.approx(2.25)
    assert p["dem_ramp"] + p["dem_relaxation"] == pytest.approx(6.0)
    assert p["homogenisation"] == pytest.approx(0.5)
    assert p["linear"] == pytest.approx(3.0)
    assert p["rest"] == pytest.approx(1.75)
    assert sum(p.values()) == pytest.approx(t.wall()) == pytest.approx(13.5)
    assert list(p) == list(timing.PARTS)


def test_open_section_counts_up_to_now_and_exceptions_close_it():
    c = Clock()
    t = timing.Timers(clock=c)
    with pytest.raises(ZeroDivisionError):
        with t("heat"):
            c.tick(2.0)
            1 / 0
    with t("output"):
        c.tick(1.0)
        p = t.parts()
    assert p["heat"] == 2.0 and p["output"] == 1.0 and p["rest"] == 0.0
    assert t._stack == []


def test_dem_time_split_by_ramp_and_relaxation_steps():
    """One Numba call runs both: its time is shared in proportion to the steps."""
    c = Clock()
    t = timing.Timers(clock=c)
    with t("dem"):
        c.tick(8.0)
    t.count("dem_ramp_steps", 10)
    t.count("dem_relaxation_steps", 30)
    p = t.parts()
    assert p["dem_ramp"] == pytest.approx(2.0) and p["dem_relaxation"] == pytest.approx(6.0)


def test_absorbing_section_keeps_nested_time_and_steps():
    """The DEM steps of element tests are the tangent's: neither time nor steps go to
    the DEM."""
    c = Clock()
    t = timing.Timers(clock=c)
    with t("tangent", absorb=True):
        c.tick(1.0)
        with t("dem"):
            c.tick(4.0)
            t.count("dem_relaxation_steps", 99)
            with t("homogenisation"):
                c.tick(1.0)
    with t("dem"):
        c.tick(2.0)
    p = t.parts()
    assert p["tangent"] == 6.0 and p["homogenisation"] == 0.0
    assert p["dem_ramp"] + p["dem_relaxation"] == 2.0
    assert t.counts["dem_relaxation_steps"] == 0


def test_summary_serial_adds_up():
    c = Clock()
    t = timing.Timers(clock=c)
    with t("assembly"):
        c.tick(1.5)
    c.tick(0.5)
    s = t.summary()
    assert s["ranks"] == 1 and s["wall_s"] == pytest.approx(2.0)
    assert sum(s["time_s"].values()) == pytest.approx(s["wall_s"])
    assert s["memory_bytes"]["peak_rss"] > 0


def test_progress_line_gives_the_split():
    c = Clock()
    t = timing.Timers(clock=c)
    with t("dem"):
        c.tick(3.0)
    c.tick(1.0)
    lines = []
    Progress(1, printer=lines.append, timers=t).step("case", 1, 1)
    assert lines[0].endswith("dem 75% (ramp 0) homog 0% tangent 0% data 0% asm 0% lin 0% "
                             "heat 0% out 0% rest 25%")
    lines.clear()
    Progress(1, printer=lines.append, timers=False).step("case", 1, 1)
    assert "dem" not in lines[0]


def _arrays_nbytes(obj, seen) -> None:
    """nbytes of every distinct ndarray reachable from ``obj`` (attributes, dicts)."""
    if isinstance(obj, np.ndarray):
        seen[id(obj)] = obj.nbytes
    elif isinstance(obj, dict):
        for v in obj.values():
            _arrays_nbytes(v, seen)
    elif hasattr(obj, "__dict__") and type(obj).__module__.startswith("dem_kernel"):
        _arrays_nbytes(vars(obj), seen)


def test_dem_scene_memory_split():
    """A scene of DEM RVEs: at close its DEM state is the nbytes of the batch's arrays
    (each once), its FE data at least its quadrature Functions' arrays; a DEM update is
    timed in the DEM part with its steps counted."""
    dem_kernel = pytest.importorskip("dem_kernel")
    from fe2dem import Displacement, Roller, Scene, rectangle, LEFT, RIGHT, BOTTOM
    from fe2dem.dem_material import DEMMaterial
    from fe2dem.scene_options import NewtonOptions
    from fe2dem.tangent import isotropic_mandel
    pk = dem_kernel.Packing.load(dem_kernel.packing_path("disks_random_100_20kPa.h5"))
    mesh, _, tags = rectangle.build(1, 1)
    t = timing.Timers()
    scene = Scene(mesh, tags, lambda s: DEMMaterial(dem_kernel.RVEBatch.from_packing(
                      pk, s.n_points, dem_kernel.DEMParams())),
                  mechanical_bcs=[Roller(LEFT, 0), Roller(BOTTOM, 1),
                                  Displacement(RIGHT, lambda time: -1e-4 * time, 0)],
                  newton=NewtonOptions(tangent=isotropic_mandel(4e6, 1e6), eps_f=0.05,
                                       balance_initial_stress=True))
    scene.use_timers(t)
    scene.step()
    scene.close()
    seen: dict = {}
    _arrays_nbytes(scene.material.batch, seen)
    assert t.memory["dem_state"] == sum(seen.values()) == scene.material.batch.memory_bytes()
    q = scene.mechanics.sigma.x.array.nbytes + scene.mechanics.D.x.array.nbytes
    assert t.memory["fe_data"] >= q
    steps = t.counts["dem_ramp_steps"] + t.counts["dem_relaxation_steps"]
    assert steps == scene.material.total_steps > 0
    p = t.parts()
    assert p["dem_ramp"] + p["dem_relaxation"] > 0 and p["assembly"] > 0 and p["linear"] > 0
    s = t.summary()
    assert s["memory_bytes"]["dem_state"] == t.memory["dem_state"]
    assert len(s["scenes"]) == 1 and s["scenes"][0]["dem_steps"] == steps
