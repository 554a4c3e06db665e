"""The probe protocol: counts, case descriptions, take conditions, parameter ranges."""

from __future__ import annotations

import pytest

from sim.contact_state import CLASSES, motion_of
from sim.errors import InvalidParameterError
from sim.protocol import PROTOCOL_RANGES, ProbeProtocol


def test_paper_counts():
    p = ProbeProtocol()
    assert p.samples_per_case == 300
    assert p.total_samples == 5400


def test_cases_give_instructions_and_roll_signs():
    p = ProbeProtocol(sleeve_roll_deg=2.5, push_amplitude_mm=2.0)
    cases = [p.case(k) for k in CLASSES]
    assert [c.number for c in cases] == list(CLASSES)
    assert all((c.dx, c.dz, c.dphi) == motion_of(c.number) for c in cases)
    c = p.case(14)  # + x, − z, roll −
    assert (c.dx, c.dz, c.dphi) == (1, -1, -1)
    assert c.sleeve_roll_deg == -2.5 and c.push_mm == (2.0, -2.0)
    assert c.text == "push +x, push −z, sleeve roll −"
    assert p.take_condition(14).sleeve_roll_deg == -2.5


def test_take_ends_on_depth_time_or_event():
    p = ProbeProtocol(reseat_depth_fraction=0.5, max_take_s=2.0)
    kwargs = {"take_time_s": 1.0, "insertion_depth_m": 0.01, "sleeve_length_m": 0.08, "event": None}
    assert not p.take_should_end(**kwargs)
    assert p.take_should_end(**{**kwargs, "insertion_depth_m": 0.04})
    assert p.take_should_end(**{**kwargs, "take_time_s": 2.0})
    assert p.take_should_end(**{**kwargs, "event": "jammed"})


def test_bad_parameters_name_the_field_and_range():
    with pytest.raises(InvalidParameterError) as err:
        ProbeProtocol(duration_s=-1)
    assert err.value.field == "duration_s" and err.value.allowed == "[0.1, 600]"
    with pytest.raises(InvalidParameterError) as err:
        ProbeProtocol.from_dict({"speed": 1})
    assert err.value.field == "speed"
    with pytest.raises(InvalidParameterError) as err:
        ProbeProtocol().case(19)
    assert err.value.field == "label" and err.value.allowed == "integers 1..18"
    with pytest.raises(InvalidParameterError) as err:
        ProbeProtocol(settle_s=2.0, max_take_s=2.0)  # no window fits after the settling
    assert err.value.field == "settle_s" and "max_take_s" in err.value.allowed


def test_settling_is_whole_stream_steps():
    assert ProbeProtocol().settle_steps == 1000
    assert ProbeProtocol(settle_s=0.0).settle_steps == 0
    assert ProbeProtocol(settle_s=0.25, stream_rate_hz=500.0).settle_steps == 125


def test_round_trip_through_a_dict():
    p = ProbeProtocol(duration_s=3.0, push_amplitude_mm=2.0)
    assert ProbeProtocol.from_dict(p.to_dict()) == p
    assert set(PROTOCOL_RANGES) == set(p.to_dict())
