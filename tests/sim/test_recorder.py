"""The probe recorder on a scripted fake cell: takes, re-seats, windows per take, chunks, stop, divergence."""

from __future__ import annotations

import numpy as np
import pytest

from sim.contact_state import window_bounds
from sim.episode import Command, Observation
from sim.protocol import ProbeProtocol
from sim.recorder import TRACE_FIELDS, RecordingIncomplete, record_loop
from sim.scripted_operator import ScriptedOperator

SLEEVE_M = 0.08


class FakeEpisode:
    """A cell whose tip advances 1 mm per 10 steps and whose Fx is the seed of the take (1000 Hz)."""

    timestep_s = 0.001

    def __init__(self, *, diverge_seeds: tuple[int, ...] = ()) -> None:
        self.diverge_seeds = diverge_seeds
        self.seeds: list[int] = []
        self.steps = 0

    def reset(self, line=None, condition=None, seed=None) -> Observation:
        self.seeds.append(int(seed))
        self.steps = 0
        return self._observation(None)

    def step(self, command: Command) -> Observation:
        self.steps += 1
        diverged = self.seeds[-1] in self.diverge_seeds and self.steps == 30
        return self._observation("diverged" if diverged else None)

    def _observation(self, event: str | None) -> Observation:
        wrench = np.array([float(self.seeds[-1]), 0.0, 1.0, 0.0, 0.0, 0.0])
        return Observation(
            time_s=self.steps * self.timestep_s,
            wrench=wrench,
            tip_pos_m=np.zeros(3),
            insertion_depth_m=self.steps * 1e-4,
            sleeve_length_m=SLEEVE_M,
            sleeve_roll_rad=0.0,
            line_offset_m=np.zeros(3),
            in_contact=True,
            event=event,
        )


class Recorder:
    """Operator that records what the loop asks of it."""

    def __init__(self) -> None:
        self.takes: list[int] = []
        self.times: list[float] = []

    def begin_take(self, case) -> None:
        self.takes.append(case.number)

    def command(self, take_time_s, observation) -> Command:
        self.times.append(take_time_s)
        return Command(line_offset_m=(0.001, 0.0, 0.0), sleeve_roll_rad=0.05, advance=True)


# 1 s per case at 15 Hz = 15 windows; a take ends at 0.5 · 80 mm = 400 steps, of which the first 100 settle:
# 4 windows per take (266 steps, 34 spare).
PROTOCOL = ProbeProtocol(duration_s=1.0, reseat_depth_fraction=0.5, settle_s=0.1)
SETTLE = 100


def record(episode, operator=None, **hooks):
    operator = operator or Recorder()
    case = PROTOCOL.case(15)
    result = record_loop(episode, None, case, operator, protocol=PROTOCOL, take_seed=lambda take: 100 + take, **hooks)
    return result, operator


def test_takes_are_reseated_and_no_window_straddles_a_reseat():
    episode = FakeEpisode()
    result, operator = record(episode, keep_trace=True)
    assert len(result.X) == PROTOCOL.samples_per_case == 15
    assert result.take_ends == ("depth", "depth", "depth", "complete")
    assert episode.seeds == [100, 101, 102, 103] and operator.takes == [15, 15, 15, 15]
    # Fx is the seed of the take: a straddling window would average two seeds.
    np.testing.assert_array_equal(result.X[:, 0], 100 + result.take)
    np.testing.assert_array_equal(np.bincount(result.take), [4, 4, 4, 3])
    assert operator.times[0] == 0.0, "every take starts the operator's clock at zero"
    per_take = SETTLE + window_bounds(400 - SETTLE)[:, 1]
    np.testing.assert_allclose(result.time_s[:4], per_take * 1e-3)
    np.testing.assert_allclose(result.time_s[4:8], (400 + per_take) * 1e-3)
    assert result.n_steps == 3 * 400 + SETTLE + window_bounds(400 - SETTLE)[2, 1], "the last take stops when full"
    np.testing.assert_allclose(result.motion_mm, np.tile([1.0, 0.0], (15, 1)))
    np.testing.assert_allclose(result.roll_deg, np.degrees(0.05))
    assert set(result.trace) == set(TRACE_FIELDS) and len(result.trace["time_s"]) == result.n_steps
    np.testing.assert_allclose(np.diff(result.trace["time_s"]), 1e-3)


def test_the_audit_flags_what_the_operator_did_against_the_case():
    result, _ = record(FakeEpisode())
    # Class 15 is +x, hold z, roll +3°: 1 mm is below 0.35 · 3 mm and 2.9° is above 1.5°, so x is flagged.
    assert result.flagged.all() and all("x:" in r and "roll" not in r for r in result.reasons)


def test_chunks_carry_every_step_and_its_take():
    chunks: list[dict] = []
    result, _ = record(FakeEpisode(), on_chunk=chunks.append, chunk_steps=128)
    assert max(len(c["time_s"]) for c in chunks) == 128
    steps = np.concatenate([c["time_s"] for c in chunks])
    assert len(steps) == result.n_steps and np.all(np.diff(steps) > 0)
    takes = np.concatenate([c["take"] for c in chunks])
    assert takes.tolist() == sorted(takes.tolist()) and set(takes.tolist()) == {0, 1, 2, 3}


def test_a_diverged_take_gives_no_samples_but_keeps_the_clock():
    result, _ = record(FakeEpisode(diverge_seeds=(101,)), keep_trace=True)
    assert result.take_ends[1] == "diverged" and 1 not in result.take
    assert len(result.X) == 15 and len(result.trace["time_s"]) == result.n_steps - 30
    assert result.time_s[4] == pytest.approx((400 + 30 + SETTLE + 66) * 1e-3)


def test_tick_stops_the_recording():
    seen = []

    def tick(observation):
        seen.append(observation)
        return len(seen) < 50

    with pytest.raises(RecordingIncomplete, match="stopped while recording"):
        record(FakeEpisode(), tick=tick)
    assert len(seen) == 50


def test_a_cell_that_never_fills_the_case_is_an_error():
    with pytest.raises(RecordingIncomplete, match="only 0 of 15 samples"):
        record(FakeEpisode(diverge_seeds=tuple(range(100, 400))))


def test_the_scripted_operator_is_an_operator():
    result, operator = record(FakeEpisode(), ScriptedOperator(PROTOCOL, rng=0))
    assert len(result.X) == 15
    x, z = result.motion_mm[:4, 0], result.motion_mm[:, 1]
    assert np.all(np.diff(x) > 0) and x[0] > 0, "each take ramps the push in along +x"
    assert np.all(np.abs(z) <= PROTOCOL.hold_jitter_mm)
