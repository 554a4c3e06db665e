"""A human-probe take in the live cell: operator input, chunks, the recorder's samples and audit, abort."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.catalog import get_line
from sim.conditions import PAPER_CONDITIONS
from sim.episode import Episode
from sim.protocol import ProbeProtocol
from tests.wait import wait_until
from web.cell_runner import CellRunner, IdleTask
from web.probe_take import OperatorInput, ProbeTake, ScriptedFill


class ListSink:
    """Collects what a take streams (a real sink, in memory)."""

    def __init__(self) -> None:
        self.chunks: list[dict] = []
        self.finished = None
        self.aborted: str | None = None

    def append(self, chunk):
        self.chunks.append(chunk)

    def finish(self, result):
        self.finished = result

    def abort(self, reason):
        self.aborted = reason


def test_operator_toggle_and_smooth_push():
    op = OperatorInput(0.003)
    op.toggle_axis("x", 1)
    op.toggle_axis("z", -1)
    assert op.direction == (1, -1)
    first = op.advance(0.001)
    assert 0 < first[0] < 0.0003 and -0.0003 < first[1] < 0, "a key press is a ramp, not a step"
    for _ in range(3000):
        offset = op.advance(0.001)
    assert np.allclose(offset, [0.003, -0.003], atol=1e-5)
    op.toggle_axis("x", 1)
    assert op.direction == (0, -1), "pressing the same key again holds the axis"
    op.restart()
    assert np.allclose(op.advance(0.001), [0.0, -0.003 * (1 - np.exp(-0.001 / 0.25))])
    with pytest.raises(ValueError):
        op.set_axis("y", 1)


def test_operator_input_is_the_recorders_operator():
    protocol = ProbeProtocol()
    op = OperatorInput(0.003, step_s=0.001)
    op.set_axis("z", 1)
    for _ in range(100):
        op.advance(0.001)
    op.begin_take(protocol.case(11))  # a re-seat: the hand starts again from zero, directions kept
    command = op.command(0.0, None)
    expected_z = 0.003 * (1 - np.exp(-0.001 / 0.25))
    assert command.line_offset_m == (0.0, 0.0, pytest.approx(expected_z)) and command.advance
    assert command.sleeve_roll_rad == pytest.approx(np.radians(protocol.sleeve_roll_deg))


@pytest.fixture
def runner():
    runner = CellRunner(Episode(get_line("A"), PAPER_CONDITIONS[1], seed=0))
    runner.start()
    yield runner
    runner.stop()


def test_take_streams_chunks_and_yields_the_case_samples_with_the_operators_motion(runner):
    protocol = ProbeProtocol(duration_s=1.0)
    op = OperatorInput(protocol.push_amplitude_mm / 1000)
    op.set_axis("x", 1)
    sink = ListSink()
    job = ProbeTake(get_line("A"), 15, protocol=protocol, operator=op, sink=sink, countdown_s=0.1, chunk_s=0.25)
    runner.submit(job)
    wait_until(lambda: job.phase in ("done", "incomplete", "failed"), timeout_s=60, what="the take")
    assert job.phase == "done", job.error
    result = sink.finished
    assert result is job.result and result.case == 15
    assert len(result.features) == protocol.samples_per_case
    rows = sum(len(c["time_s"]) for c in sink.chunks)
    assert rows == result.n_steps and len(sink.chunks) >= 4, "rows are streamed in chunks while recording"
    offsets = np.concatenate([c["line_offset_m"] for c in sink.chunks])
    assert offsets[-1, 0] > 0.5 * protocol.push_amplitude_mm / 1000 and abs(offsets[-1, 2]) < 1e-9
    roll = np.concatenate([c["sleeve_roll_rad"] for c in sink.chunks])
    assert np.allclose(roll, np.radians(protocol.case(15).sleeve_roll_deg)), "the case sets the sleeve roll"
    # Case 15 = push +x, hold z, roll +: the operator did that, so after the ramp nothing is flagged.
    assert not result.flagged[len(result.flagged) // 2 :].any()
    assert sink.aborted is None


def test_take_against_the_case_is_flagged_by_the_audit(runner):
    protocol = ProbeProtocol(duration_s=1.0)
    op = OperatorInput(protocol.push_amplitude_mm / 1000)
    op.set_axis("x", -1)  # case 15 wants +x
    sink = ListSink()
    job = ProbeTake(get_line("A"), 15, protocol=protocol, operator=op, sink=sink, countdown_s=0.1)
    runner.submit(job)
    wait_until(lambda: job.phase in ("done", "incomplete", "failed"), timeout_s=60, what="the take")
    assert job.result.status == "flagged" and job.result.flagged.all()
    assert "case wants push +x" in next(r for r in job.result.reasons if r)


def test_a_take_stopped_mid_recording_is_aborted_never_finished(runner):
    protocol = ProbeProtocol(duration_s=30.0)
    sink = ListSink()
    job = ProbeTake(
        get_line("A"), 9, protocol=protocol, operator=OperatorInput(0.003), sink=sink, countdown_s=0.0, chunk_s=0.1
    )
    runner.submit(job)
    wait_until(lambda: len(sink.chunks) >= 2, timeout_s=60, what="two chunks")
    runner.submit(IdleTask(runner.last_observation))
    wait_until(lambda: job.phase == "incomplete", timeout_s=30, what="the abort")
    assert sink.finished is None and "stopped while recording" in sink.aborted


@settings(max_examples=40, deadline=None)
@given(
    x_mm=st.floats(-3.0, 3.0, allow_nan=False),
    z_mm=st.floats(-3.0, 3.0, allow_nan=False),
)
def test_analog_offset_is_approached_and_sets_the_direction(x_mm, z_mm):
    op = OperatorInput(0.003)
    op.set_offset_mm("x", x_mm)
    op.set_offset_mm("z", z_mm)
    assert op.target_mm == pytest.approx((x_mm, z_mm))
    # The direction is the sign of the target in metres (a push too small to be one, e.g. 5e-324 mm, has none).
    assert op.direction == (int(np.sign(x_mm / 1000.0)), int(np.sign(z_mm / 1000.0)))
    for _ in range(4000):  # 16 time constants: the hand is there
        op.advance(0.001)
    assert op.offset_mm == pytest.approx((x_mm, z_mm), abs=1e-4)


@pytest.mark.parametrize(("axis", "offset_mm"), [("x", 3.2), ("z", -3.01), ("y", 0.0), ("x", float("nan"))])
def test_analog_offset_outside_the_travel_is_refused(axis, offset_mm):
    op = OperatorInput(0.003)
    with pytest.raises(ValueError, match="offset_mm within ±3"):
        op.set_offset_mm(axis, offset_mm)
    assert op.target_mm == (0.0, 0.0)


def test_keys_and_sliders_drive_the_same_target():
    op = OperatorInput(0.003)
    op.set_offset_mm("x", 1.5)
    op.toggle_axis("x", 1)  # a key press after the slider: the key's full push
    assert op.target_mm[0] == pytest.approx(3.0)
    op.toggle_axis("x", 1)
    assert op.target_mm[0] == 0.0


def test_scripted_fill_records_each_case_with_the_scripted_operator(runner):
    protocol = ProbeProtocol(duration_s=0.5)
    sinks: dict[int, ListSink] = {}

    def sink_for(case):
        sinks[case] = ListSink()
        return sinks[case]

    fill = ScriptedFill(get_line("A"), [2, 9], protocol=protocol, sink_for=sink_for, seed=5)
    runner.submit(fill).result(timeout=120)
    assert fill.done_cases == [2, 9]
    for case in (2, 9):
        result = sinks[case].finished
        assert result is not None and result.case == case and len(result.features) == protocol.samples_per_case
        offsets = np.concatenate([c["line_offset_m"] for c in sinks[case].chunks])
        spec = protocol.case(case)
        # The script pushes in the case's directions (a held axis only jitters): the recorded command follows.
        for column, wanted in ((0, spec.dx), (2, spec.dz)):
            last_mm = 1000 * offsets[-1, column]
            assert (np.sign(last_mm) == wanted and abs(last_mm) > 1.0) if wanted else abs(last_mm) < 0.5
        assert sinks[case].aborted is None
