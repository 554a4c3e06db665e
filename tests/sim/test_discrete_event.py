"""The discrete-event controller: a fixed-output classifier yields exactly the documented correction."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from sim.catalog import get_line
from sim.conditions import InitialCondition
from sim.contact_state import motion_of, window_features
from sim.controller_config import ControllerConfig
from sim.correction_table import CorrectionTable
from sim.discrete_event import DiscreteEventController
from sim.episode import Episode, Observation
from sim.errors import InvalidParameterError


class Fixed:
    """Always answers ``label``; counts calls and records what it was shown."""

    def __init__(self, label: int) -> None:
        self.label = label
        self.seen: list[np.ndarray] = []

    def predict(self, X):
        X = np.atleast_2d(X)
        self.seen.extend(X)
        return np.full(len(X), self.label)


class FixedOne(Fixed):
    def __init__(self, label: int) -> None:
        super().__init__(label)
        self.one_calls = 0

    def predict_one(self, x):
        self.one_calls += 1
        return self.label


def obs(t, wrench=(3.0, 1.0, -2.0, 0.0, 0.0, 0.0), depth=0.01, event=None, roll=0.0, entrance=math.nan):
    return Observation(
        time_s=t,
        wrench=np.asarray(wrench, dtype=float),
        tip_pos_m=np.array([0.0, -depth, 0.0]),
        insertion_depth_m=depth,
        sleeve_length_m=0.08,
        sleeve_roll_rad=roll,
        line_offset_m=np.zeros(3),
        in_contact=True,
        event=event,
        entrance_distance_m=entrance,
    )


#: The paper's literal roll rule (the class's roll sign through the table's roll column).
CLASS_ROLL = {"roll_source": "class"}


def run(controller, n_steps, **kw):
    decisions = []
    for i in range(1, n_steps + 1):
        _, d = controller.step(obs(i * 0.001, **kw))
        if d is not None:
            decisions.append(d)
    return decisions


@pytest.mark.parametrize("label", [1, 9, 13, 18])
def test_fixed_class_gives_the_documented_restoring_correction(label):
    steps = dict(step_x_mm=0.3, step_z_mm=0.2, step_roll_deg=0.1)
    roll0 = math.radians(2.0)
    ctrl = DiscreteEventController(
        Fixed(label),
        table=CorrectionTable.restoring(**steps),
        config=ControllerConfig(rate_hz=10.0, max_offset_mm=50.0 / 10, max_roll_deg=10, **CLASS_ROLL),
    )
    first = ctrl.reset(obs(0.0, roll=roll0))
    assert first.sleeve_roll_rad == pytest.approx(roll0)  # holds the measured roll, does not snap to 0
    decisions = run(ctrl, 1000, roll=roll0)
    assert len(decisions) == 10  # 1 s at 10 Hz
    dx, dz, dphi = motion_of(label)
    n = len(decisions)
    last = decisions[-1]
    np.testing.assert_allclose(last.line_offset_m, [-dx * n * 0.3e-3, 0.0, -dz * n * 0.2e-3], atol=1e-12)
    assert last.sleeve_roll_rad == pytest.approx(roll0 - dphi * n * math.radians(0.1))
    assert all(d.label == label for d in decisions)
    command = ctrl.command()
    np.testing.assert_allclose(command.line_offset_m, last.line_offset_m)
    assert command.advance


def test_corrections_are_clamped():
    ctrl = DiscreteEventController(
        Fixed(17),
        table=CorrectionTable.restoring(step_x_mm=1.0, step_z_mm=1.0),
        config=ControllerConfig(rate_hz=50.0, max_offset_mm=2.0, max_roll_deg=1.0, **CLASS_ROLL),
    )
    ctrl.reset(obs(0.0))
    last = run(ctrl, 2000)[-1]
    np.testing.assert_allclose(last.line_offset_m, [-2e-3, 0.0, -2e-3])
    assert last.sleeve_roll_rad == pytest.approx(-math.radians(1.0))


def test_custom_table_row_is_applied_verbatim():
    rows = [(0.0, 0.0, 0.0)] * 18
    rows[4] = (0.5, -0.25, 0.75)  # class 5
    ctrl = DiscreteEventController(
        Fixed(5), table=CorrectionTable(rows=tuple(rows)), config=ControllerConfig(rate_hz=15.0, **CLASS_ROLL)
    )
    ctrl.reset(obs(0.0))
    d = run(ctrl, 67)  # one window
    assert len(d) == 1
    np.testing.assert_allclose(d[0].line_offset_m, [0.5e-3, 0.0, -0.25e-3])
    assert d[0].sleeve_roll_rad == pytest.approx(math.radians(0.75))
    assert CorrectionTable.from_dict(ctrl.table.to_dict()) == ctrl.table


def test_window_is_the_training_feature_window_and_predict_one_is_used():
    rng = np.random.default_rng(0)
    wrench = rng.normal(size=(200, 6)) + np.array([4, 1, 0, 0, 0, 0])
    clf = FixedOne(9)
    ctrl = DiscreteEventController(clf, config=ControllerConfig(rate_hz=15.0))
    ctrl.reset(obs(0.0))
    for i, w in enumerate(wrench[:66], start=1):
        _, d = ctrl.step(obs(i * 0.001, wrench=w))
    assert d is not None and clf.one_calls == 1 and not clf.seen
    np.testing.assert_allclose(d.features, window_features(wrench[:66], sample_rate_hz=1000 / 66)[0])


def test_deadband_means_no_class_and_no_correction():
    # A large axial (friction) force with little lateral force: the line slides freely, nothing to correct.
    ctrl = DiscreteEventController(Fixed(1), config=ControllerConfig(deadband_force_N=1.0, contact_force_N=0.0))
    ctrl.reset(obs(0.0))
    decisions = run(ctrl, 500, wrench=(0.6, 8.0, -0.7, 0.0, 0.0, 0.0))
    assert decisions and all(d.label is None for d in decisions)
    np.testing.assert_array_equal(ctrl.command().line_offset_m, (0.0, 0.0, 0.0))


def test_state_machine_and_timeline():
    ctrl = DiscreteEventController(Fixed(13))
    ctrl.reset(obs(0.0, wrench=np.zeros(6), depth=-0.001))
    ctrl.step(obs(0.001, wrench=np.zeros(6), depth=-0.001))
    assert ctrl.state == "approach"
    ctrl.step(obs(0.002, depth=-0.001))
    assert ctrl.state == "contact"
    ctrl.step(obs(0.003, depth=0.002))
    assert ctrl.state == "insert"
    run(ctrl, 200)
    ctrl.step(obs(0.5, event="inserted"))
    assert ctrl.state == "done" and ctrl.done
    kinds = [(e.kind, e.detail.split(":")[0]) for e in ctrl.timeline]
    assert kinds[:4] == [("state", "approach"), ("state", "contact"), ("state", "insert"), ("class", "13")]
    assert kinds[-1] == ("state", "done")

    failing = DiscreteEventController(Fixed(13))
    failing.reset(obs(0.0))
    failing.step(obs(0.001, event="jammed"))
    assert failing.state == "failed" and "jammed" in failing.timeline[-1].detail


def test_rejects_objects_without_predict():
    with pytest.raises(InvalidParameterError) as err:
        DiscreteEventController(object())
    assert err.value.field == "classifier"


def entrance_roll_decisions(label, wrench, *, depth=0.01, entrance=0.18, **config):
    ctrl = DiscreteEventController(
        Fixed(label),
        table=CorrectionTable.restoring(step_x_mm=0.3, step_z_mm=0.3),
        config=ControllerConfig(rate_hz=10.0, max_roll_deg=10.0, **config),
    )
    ctrl.reset(obs(0.0, wrench=wrench, depth=depth, entrance=entrance))
    return run(ctrl, 300, wrench=wrench, depth=depth, entrance=entrance)


@settings(max_examples=40, deadline=None)
@given(
    fz=st.floats(-8.0, 8.0),
    mx=st.floats(-1.5, 1.5),
    entrance=st.floats(0.05, 0.3),
    gain=st.floats(0.5, 20.0),
    cap=st.floats(0.05, 1.0),
)
def test_entrance_moment_turns_the_roll_against_the_moment_about_the_entrance(fz, mx, entrance, gain, cap):
    # Class 17 asks for x−, z− and roll −: x and z follow it, the roll follows the moment about the entrance.
    wrench = (2.0, 0.5, fz, mx, 0.0, 0.0)
    decisions = entrance_roll_decisions(
        17,
        wrench,
        entrance=entrance,
        roll_gain_deg_per_Nm=gain,
        roll_step_max_deg=cap,
        roll_moment_deadband_Nm=0.01,
        hold_moment_Nm=0.0,
    )
    moment = mx + entrance * fz
    # At the deadband's edge the controller's window mean and this sum may round to opposite sides.
    assume(abs(abs(moment) - 0.01) > 1e-9)
    step_deg = 0.0 if abs(moment) <= 0.01 else -float(np.clip(gain * moment, -cap, cap))
    assert len(decisions) == 3
    for k, d in enumerate(decisions, start=1):
        assert d.entrance_moment_Nm == pytest.approx(moment, abs=1e-9)
        assert d.sleeve_roll_rad == pytest.approx(math.radians(k * step_deg), abs=1e-9)
        np.testing.assert_allclose(d.line_offset_m, [-k * 0.3e-3, 0.0, -k * 0.3e-3], atol=1e-12)


def test_entrance_moment_leaves_the_roll_alone_at_the_mouth_inside_its_deadband_or_without_geometry():
    pressed = (2.0, 0.5, -3.0, 0.0, 0.0, 0.0)  # tip pressed down 10 mm in: M_e = 0 + 0.18·(−3) = −0.54 N·m
    assert entrance_roll_decisions(9, pressed)[-1].sleeve_roll_rad > 0.0
    assert entrance_roll_decisions(9, pressed, depth=0.002)[-1].sleeve_roll_rad == 0.0  # not 4 mm in yet
    assert entrance_roll_decisions(9, pressed, roll_moment_deadband_Nm=0.6)[-1].sleeve_roll_rad == 0.0
    unknown = entrance_roll_decisions(9, pressed, entrance=math.nan)[-1]
    assert unknown.sleeve_roll_rad == 0.0 and math.isnan(unknown.entrance_moment_Nm)
    # The class rule on the same windows rolls by the class's roll sign (class 9: roll + → step −0.1°).
    assert entrance_roll_decisions(9, pressed, **CLASS_ROLL)[-1].sleeve_roll_rad == pytest.approx(-math.radians(0.3))


def test_entrance_moment_rolls_inside_the_lateral_deadband_and_holds_the_push_while_the_couple_lasts():
    # Two-point contact before a jam: axial force, side forces cancelled (under the 0.6 N deadband), a couple.
    couple = (0.1, 6.0, 0.2, 0.08, 0.0, 0.0)  # M_e = 0.08 + 0.18 · 0.2 = 0.116 N·m
    ctrl = DiscreteEventController(Fixed(9), config=ControllerConfig(rate_hz=10.0, hold_moment_Nm=0.05))
    ctrl.reset(obs(0.0, wrench=couple, entrance=0.18))
    decisions = run(ctrl, 300, wrench=couple, entrance=0.18)
    assert all(d.label is None for d in decisions)  # inside the deadband: no class, no x/z correction
    assert decisions[-1].sleeve_roll_rad == pytest.approx(-3 * math.radians(0.45))  # 4°/N·m · 0.116 > 0.45° cap
    assert not ctrl.command().advance and [e.kind for e in ctrl.timeline].count("hold") == 1
    # The couple relieved: the push resumes.
    free = (0.0, 0.2, 0.0, 0.0, 0.0, 0.0)
    for i in range(301, 401):
        ctrl.step(obs(i * 0.001, wrench=free, entrance=0.18))
    assert ctrl.command().advance and ctrl.timeline[-1].kind == "hold" and ctrl.timeline[-1].detail == "off"
    # The paper's class rule never holds and never rolls without a class.
    literal = DiscreteEventController(
        Fixed(9), config=ControllerConfig(rate_hz=10.0, hold_moment_Nm=0.05, **CLASS_ROLL)
    )
    literal.reset(obs(0.0, wrench=couple, entrance=0.18))
    assert run(literal, 300, wrench=couple, entrance=0.18)[-1].sleeve_roll_rad == 0.0
    assert literal.command().advance


@pytest.mark.parametrize("roll_deg", [5.0, -5.0])
def test_entrance_moment_undoes_either_roll_of_the_stiff_line_in_the_cell(roll_deg):
    # One constant "centred" class (no x/z correction, roll sign +) for both signs of the sleeve roll: the
    # stiff Type A line jams on a straight push at ±5° (test_episode), so inserting both ways means the roll
    # came from the wrench, not from the class.
    episode = Episode(get_line("A"), InitialCondition(sleeve_roll_deg=roll_deg), seed=0)
    ctrl = DiscreteEventController(Fixed(9))
    command = ctrl.reset(episode.reset())
    observation = episode.step(command)
    while not ctrl.done and observation.event is None and observation.time_s < 20.0:
        command, _ = ctrl.step(observation)
        observation = episode.step(command)
    assert observation.event == "inserted", ctrl.timeline[-3:]
    assert abs(math.degrees(observation.sleeve_roll_rad)) < 1.0
    assert any(e.kind == "hold" for e in ctrl.timeline)
