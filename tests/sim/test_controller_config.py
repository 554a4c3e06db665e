"""Controller parameters: ranges name the field, event steps fall on the window boundaries, round trip."""

from __future__ import annotations

import pytest

from sim.contact_state import window_bounds
from sim.controller_config import CONFIG_RANGES, ControllerConfig
from sim.errors import InvalidParameterError


def test_events_at_the_sample_rate_fall_on_the_feature_window_boundaries():
    config = ControllerConfig()
    assert [config.event_step(k) for k in range(1, 301)] == window_bounds(20_000)[:, 1].tolist()
    assert config.window_steps == 66


def test_round_trip_through_a_dict():
    config = ControllerConfig(rate_hz=10.0, roll_source="class")
    assert ControllerConfig.from_dict(config.to_dict()) == config
    assert set(CONFIG_RANGES) < set(config.to_dict())


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"rate_hz": 0}, "rate_hz"),
        ({"roll_gain_deg_per_Nm": -1.0}, "roll_gain_deg_per_Nm"),
        ({"roll_source": "guess"}, "roll_source"),
    ],
)
def test_bad_parameters_name_the_field_and_range(kwargs, field):
    with pytest.raises(InvalidParameterError) as err:
        ControllerConfig(**kwargs)
    assert err.value.field == field and err.value.allowed


def test_unknown_keys_are_refused():
    with pytest.raises(InvalidParameterError) as err:
        ControllerConfig.from_dict({"speed": 1.0})
    assert err.value.field == "speed"
