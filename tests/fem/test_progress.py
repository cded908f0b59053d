"""Progress lines (fe2dem.progress): the time-left estimate is the mean step time times
the steps left, resumed steps count as done but not in the rate."""

import pytest

from fe2dem.progress import Progress, duration


def test_duration_formats():
    assert duration(12.4) == "12 s"
    assert duration(145) == "2 min 25 s"
    assert duration(3 * 3600 + 300) == "3 h 05 min"


def test_estimate_from_the_computed_steps(monkeypatch):
    clock = iter([0.0, 2.0, 4.0, 6.0])
    monkeypatch.setattr("fe2dem.progress.time.perf_counter", lambda: next(clock))
    lines = []
    p = Progress(10, every_s=0.0, printer=lines.append, timers=False)      # t = 0
    p.done(4)                                                # t = 2: resumed, not timed
    p.step("A", 5, 6)                                        # t = 4: 2 s for one step
    assert p.rate() == pytest.approx(2.0)
    assert lines[-1] == "[A] step 5/6; 2 s/step; case left ~ 2 s, run left ~ 10 s"
    p.step("A", 6, 6)
    assert p.finished == 6 and p.computed == 2
    assert lines[-1].endswith("case left ~ 0 s, run left ~ 8 s")


def test_lines_are_rate_limited_but_a_case_end_always_prints(monkeypatch):
    t = [0.0]
    monkeypatch.setattr("fe2dem.progress.time.perf_counter", lambda: t[0])
    lines = []
    p = Progress(5, every_s=100.0, printer=lines.append, timers=False)
    for k in range(1, 6):
        t[0] += 1.0
        p.step("B", k, 5)
    assert [line.split()[2].rstrip(";") for line in lines] == ["1/5", "5/5"]


def test_a_damped_step_says_how_it_settled_and_what_it_left(monkeypatch):
    from types import SimpleNamespace
    from fe2dem.newton import NewtonResult
    clock = iter([0.0, 1.0, 2.0])
    monkeypatch.setattr("fe2dem.progress.time.perf_counter", lambda: next(clock))
    lines = []
    p = Progress(2, every_s=0.0, printer=lines.append, timers=False)
    damped = NewtonResult(iterations=7, stabilized=True, settled=3, imbalance=4e-4)
    p.step("C", 1, 2, SimpleNamespace(t=3600.0, newton=damped))
    assert "Newton 7 its (stabilized, settled in 3, imbalance 4.0e-04);" in lines[-1]
    p.step("C", 2, 2, SimpleNamespace(t=7200.0, newton=NewtonResult(iterations=2)))
    assert "Newton 2 its;" in lines[-1]
