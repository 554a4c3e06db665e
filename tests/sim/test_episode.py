"""Episode API: determinism, events (inserted / jammed / diverged), command limits, bad input."""

import math

import numpy as np
import pytest

from sim import (
    PAPER_CONDITIONS,
    CellConfig,
    Command,
    Episode,
    InitialCondition,
    InvalidParameterError,
    LineType,
    Observation,
    get_line,
)
from sim.episode import EVENTS


def _trace(ep, command, steps):
    obs = [ep.step(command) for _ in range(steps)]
    return np.array([o.wrench for o in obs]), np.array([o.tip_pos_m for o in obs])


def test_same_seed_same_trace_and_seed_only_changes_sensor_noise():
    cond = InitialCondition(x_offset_mm=2.0)
    a = Episode(get_line("A"), cond, seed=3)
    wa, ta = _trace(a, a.initial_command, 800)
    b = Episode(get_line("A"), cond, seed=3)
    wb, tb = _trace(b, b.initial_command, 800)
    assert np.array_equal(wa, wb) and np.array_equal(ta, tb)
    a.reset(seed=4)
    wc, tc = _trace(a, a.initial_command, 800)
    assert not np.array_equal(wa, wc)
    assert np.array_equal(ta, tc)  # noise is in the sensor only; the controller does not read it
    a.reset(seed=3)
    wd, _ = _trace(a, a.initial_command, 800)
    assert np.array_equal(wa, wd)  # reset restores everything


def test_reset_reuses_the_settled_state_bit_for_bit():
    cond = PAPER_CONDITIONS[3]
    reused = Episode(get_line("A"), cond, seed=1)
    reused.reset(seed=6)  # same line and condition: restores the settled state, replays only the sensor
    fresh = Episode(get_line("A"), cond, seed=6)
    wa, ta = _trace(reused, reused.initial_command, 400)
    wb, tb = _trace(fresh, fresh.initial_command, 400)
    assert np.array_equal(wa, wb) and np.array_equal(ta, tb)


def test_observation_contract():
    ep = Episode(get_line("B"), PAPER_CONDITIONS[3])
    obs = ep.reset()
    assert isinstance(obs, Observation) and ep.timestep_s == 0.001
    assert obs.time_s == 0.0 and obs.event is None and not obs.in_contact
    assert obs.wrench.shape == (6,) and obs.tip_pos_m.shape == (3,) and obs.line_offset_m.shape == (3,)
    assert obs.sleeve_length_m == pytest.approx(0.07)
    nxt = ep.step()
    assert nxt.time_s == pytest.approx(0.001)
    verts = ep.line_vertices_m()
    assert verts.shape == (ep.cell.disc.n_vertices, 3)
    verts[:] = 0.0  # a copy: drawing code cannot disturb the simulation
    assert np.abs(ep.line_vertices_m()).max() > 0.01
    # Vertex 0 is the tip end: within a line radius of the reported tip (sleeve entrance is at the origin).
    assert np.linalg.norm(ep.line_vertices_m()[0] - ep.data.site_xpos[ep.cell.right_site]) < 0.02
    # The clamp is one clamp-to-tip length behind the tip, which starts at the entrance: the sensor-to-entrance
    # distance along the line is that length less the depth (to the 0.1 mm the rolled plane adds).
    assert obs.entrance_distance_m == pytest.approx(ep.cell.clamp_to_tip_m - obs.insertion_depth_m, abs=1e-4)


@pytest.mark.parametrize("line", ["A", "B"])
def test_moment_about_the_entrance_has_the_sign_of_the_sleeve_roll_before_a_jam(line):
    # The premise of the controller's entrance-moment roll rule: pushed straight into a sleeve rolled ±4°, the
    # strongest moment about the entrance (window means, tip in the bore and pressed sideways) turns with the roll.
    window = 67
    for roll_deg in (4.0, -4.0):
        ep = Episode(get_line(line), InitialCondition(sleeve_roll_deg=roll_deg), seed=3)
        obs, command, rows, moments = ep.reset(), ep.initial_command, [], []
        while obs.event is None and obs.time_s < 8.0:
            obs = ep.step(command)
            rows.append(obs.wrench)
            if len(rows) == window:
                fx, _, fz, mx, _, _ = np.mean(rows, axis=0)
                rows = []
                if obs.insertion_depth_m > 0.004 and math.hypot(fx, fz) > 0.6:
                    moments.append(mx + obs.entrance_distance_m * fz)
        assert obs.event == "jammed" and moments
        strongest = max(moments, key=abs)
        assert math.copysign(1.0, strongest) == math.copysign(1.0, roll_deg) and abs(strongest) > 0.1, moments


def test_zero_offset_straight_push_inserts():
    ep = Episode(get_line("A"), InitialCondition())
    obs = ep.reset()
    while not ep.done:
        obs = ep.step(ep.initial_command)
    assert obs.event in EVENTS
    assert obs.event == "inserted"
    assert obs.insertion_depth_m >= obs.sleeve_length_m - 0.001
    assert 7.5 < obs.time_s < 9.0  # 79 mm at 0.01 m/s
    assert ep.step().event == "inserted" and ep.done  # terminal: the final observation is repeated


def test_misaligned_straight_push_jams_and_corrected_push_inserts():
    cond = PAPER_CONDITIONS[1]
    ep = Episode(get_line("A"), cond)
    while not ep.done:
        obs = ep.step(ep.initial_command)
    assert obs.event == "jammed"
    assert obs.insertion_depth_m < 0.05
    ep.reset()
    aligned = Command(line_offset_m=(-cond.x_offset_mm / 1000, 0.0, -cond.z_offset_mm / 1000))
    peak = 0.0
    while not ep.done:
        obs = ep.step(aligned)
        peak = max(peak, float(np.linalg.norm(obs.wrench[:3])))
    assert obs.event == "inserted"
    assert peak < ep.config.force_limit_N  # well clear of a jam: the aligned line slides in


def test_roll_condition_is_corrected_by_the_roll_command():
    ep = Episode(get_line("A"), PAPER_CONDITIONS[2])
    obs = ep.reset()
    assert obs.sleeve_roll_rad == pytest.approx(math.radians(5.0), abs=math.radians(0.2))
    for _ in range(1000):
        obs = ep.step(Command(advance=False))  # absolute roll 0, slewed at 10 °/s
    assert abs(obs.sleeve_roll_rad) < math.radians(0.2)


def test_offset_command_is_limited_and_reported():
    ep = Episode(get_line("A"), InitialCondition())
    obs = ep.step(Command(line_offset_m=(0.05, 0.0, -0.05), advance=False))
    assert obs.line_offset_m == pytest.approx([0.00002, 0.0, -0.00002])  # 20 mm/s slew
    for _ in range(1000):
        obs = ep.step(Command(line_offset_m=(0.05, 0.0, -0.05), advance=False))
    assert obs.line_offset_m == pytest.approx([0.008, 0.0, -0.008])


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"line_offset_m": (0.0, float("nan"), 0.0)}, "line_offset_m"),
        ({"line_offset_m": (0.0, 0.0)}, "line_offset_m"),
        ({"sleeve_roll_rad": float("inf")}, "sleeve_roll_rad"),
    ],
)
def test_malformed_command_is_refused(kwargs, field):
    with pytest.raises(InvalidParameterError) as err:
        Command(**kwargs)
    assert err.value.field == field


def test_stall_without_progress_is_jammed():
    config = CellConfig(force_limit_N=float("inf"), stall_time_s=1.0)
    ep = Episode(get_line("A"), InitialCondition(x_offset_mm=6.0), config=config)
    # Pushing on with the tip 12 mm off-axis holds it on the sleeve's end face: no progress.
    while not ep.done:
        obs = ep.step(Command(line_offset_m=(0.006, 0.0, 0.0), advance=True))
    assert obs.event == "jammed"
    assert 1.0 < obs.time_s < 3.0 and obs.insertion_depth_m < 0.005


def test_line_sliding_past_the_sleeve_is_escaped_not_inserted():
    config = CellConfig(force_limit_N=float("inf"), stall_time_s=float("inf"))
    ep = Episode(get_line("A"), InitialCondition(x_offset_mm=6.0, z_offset_mm=6.0), config=config)
    while not ep.done:
        obs = ep.step(Command(line_offset_m=(0.008, 0.0, 0.008), advance=True))
    assert obs.event == "escaped"
    assert math.hypot(obs.tip_pos_m[0], obs.tip_pos_m[2]) > get_line("A").sleeve_inner_radius_m


@pytest.mark.parametrize(("field", "index"), [("qvel", 20), ("qpos", 3), ("qpos", -1)])
def test_nan_state_is_reported_as_diverged_not_raised(field, index):
    ep = Episode(get_line("A"), InitialCondition())
    ep.step()
    getattr(ep.data, field)[index] = np.nan
    obs = ep.step()  # MuJoCo resets the data (finite again) on a NaN state; the episode notices on this step
    assert obs.event == "diverged" and ep.done
    assert ep.step().event == "diverged"


def test_unstable_controller_is_reported_as_diverged():
    from sim.impedance import ImpedanceGains

    wild = ImpedanceGains(stiffness=(1e7, 1e7, 1e7, 1e5, 1e5, 1e5))
    ep = Episode(get_line("A"), InitialCondition(), config=CellConfig(left_gains=wild))
    obs = ep.reset()
    for _ in range(200):
        obs = ep.step()
    assert obs.event == "diverged"


def test_bad_condition_and_line_json_give_clear_errors():
    with pytest.raises(InvalidParameterError) as err:
        InitialCondition.from_json('{"x_offset_mm": 99}')
    assert err.value.field == "x_offset_mm"
    with pytest.raises(InvalidParameterError) as err:
        InitialCondition.from_json("{not json")
    assert err.value.field == "json"
    bad = get_line("A").to_dict() | {"outer_diameter_mm": -3}
    with pytest.raises(InvalidParameterError) as err:
        LineType.from_dict(bad)
    assert err.value.field == "outer_diameter_mm"


def test_reset_with_new_line_rebuilds():
    ep = Episode(get_line("A"), InitialCondition())
    n_a = ep.model.nbody
    obs = ep.reset(line=get_line("OC-400sq"), condition=InitialCondition(z_offset_mm=1.0))
    assert obs.sleeve_length_m == pytest.approx(0.135)
    assert ep.model.nbody != n_a or ep.cell.line.name == "OC-400sq"
    assert obs.tip_pos_m[2] == pytest.approx(0.001, abs=0.0007)
