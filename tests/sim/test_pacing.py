"""RealtimePacer: sleeps when the simulation runs ahead of the wall clock, never when it is behind."""

import pytest

from sim import pacing
from sim.errors import InvalidParameterError


class _Clock:
    def __init__(self):
        self.now = 100.0
        self.slept = []

    def perf_counter(self):
        return self.now

    def sleep(self, s):
        self.slept.append(s)
        self.now += s


@pytest.fixture
def clock(monkeypatch):
    c = _Clock()
    monkeypatch.setattr(pacing.time, "perf_counter", c.perf_counter)
    monkeypatch.setattr(pacing.time, "sleep", c.sleep)
    return c


def test_sleeps_until_sim_time_is_due(clock):
    pacer = pacing.RealtimePacer(2.0)
    assert pacer.wait(0.0) == 0.0
    assert pacer.wait(1.0) == pytest.approx(0.5)  # twice real time: 1 s of sim takes 0.5 s
    clock.now += 0.7
    assert pacer.wait(1.1) == 0.0  # behind: no sleep


def test_reanchors_after_a_long_stall(clock):
    pacer = pacing.RealtimePacer(1.0, max_lag_s=0.25)
    pacer.wait(0.0)
    clock.now += 5.0
    assert pacer.wait(0.1) == 0.0
    assert pacer.wait(0.2) == pytest.approx(0.1)  # paced from the new anchor, not racing 4.9 s
    assert pacer.dropped_s == pytest.approx(4.9), "the lag given up is counted"


def test_a_lag_within_the_limit_is_caught_up_and_not_dropped(clock):
    pacer = pacing.RealtimePacer(1.0, max_lag_s=0.25)
    pacer.wait(0.0)
    clock.now += 0.2  # 0.1 s of sim took 0.2 s: 0.1 s behind
    assert pacer.wait(0.1) == 0.0
    assert pacer.wait(0.35) == pytest.approx(0.15), "due at the original anchor: the lag is made up"
    assert pacer.dropped_s == 0.0


@pytest.mark.parametrize("rate", [0.0, -1.0, float("nan"), float("inf")])
def test_rejects_bad_rate(rate):
    with pytest.raises(InvalidParameterError):
        pacing.RealtimePacer(rate)
