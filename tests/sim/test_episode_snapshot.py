"""Episode.snapshot / restore: after a restore the same commands give the same observations, to the last bit."""

import dataclasses

import mujoco
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sim import Command, Episode, InitialCondition, InvalidParameterError, get_line


@pytest.fixture(scope="module")
def episode():
    return Episode(get_line("A"), InitialCondition(x_offset_mm=1.5, sleeve_roll_deg=2.0), seed=7)


def _commands(seed: int, n: int) -> list[Command]:
    """Piecewise-constant commands (offsets, rolls, holds) as a controller sends them, 50 steps each."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        x, z = (float(v) for v in rng.uniform(-0.004, 0.004, 2))
        command = Command((x, 0.0, z), float(rng.uniform(-0.1, 0.1)), bool(rng.random() < 0.8))
        out.extend([command] * 50)
    return out[:n]


def _fields(obs):
    return [np.asarray(v) for v in dataclasses.astuple(obs)]


def _same(a, b) -> bool:
    return all(np.array_equal(x, y, equal_nan=x.dtype.kind == "f") for x, y in zip(_fields(a), _fields(b), strict=True))


def _run(ep, commands):
    return [ep.step(c) for c in commands]


def _state(ep) -> dict:
    """Every attribute of the episode and of the parts it steps (arrays by value, other objects by identity),
    and the physics' full state: what a restore must bring back, whatever the snapshot lists by name."""
    out = {}
    for owner in (ep, ep.controller, ep._reference, ep._sensor):
        for name, value in vars(owner).items():
            key = f"{type(owner).__name__}.{name}"
            if isinstance(value, np.ndarray):
                out[key] = value.copy()
            elif isinstance(value, np.random.Generator):
                out[key] = (id(value), repr(value.bit_generator.state))
            elif isinstance(value, (bool, int, float, str, type(None))) or (
                isinstance(value, tuple) and not any(isinstance(v, np.ndarray) for v in value)
            ):
                out[key] = value
            else:  # models, bound argument tuples, observations: the same objects
                out[key] = ("id", id(value)) if not isinstance(value, tuple) else tuple(id(v) for v in value)
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    physics = np.empty(mujoco.mj_stateSize(ep.model, spec))
    mujoco.mj_getState(ep.model, ep.data, physics, spec)
    out["data"] = np.concatenate([physics, ep.data.qacc_warmstart, ep.data.warning.number])
    return out


def _equal_states(a: dict, b: dict) -> list[str]:
    """Names of the entries that differ (NaN equal to NaN)."""
    assert a.keys() == b.keys()
    return [
        k
        for k in a
        if not (
            np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f")
            if isinstance(a[k], np.ndarray)
            else a[k] == b[k] or (a[k] != a[k] and b[k] != b[k])
        )
    ]


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    seed=st.integers(0, 2**16),
    at=st.integers(0, 1200),
    detour=st.integers(1, 1500),
    rest=st.integers(1, 800),
)
def test_a_restored_episode_continues_as_if_the_detour_never_happened(episode, seed, at, detour, rest):
    commands = _commands(seed, at + rest)
    episode.reset(seed=11)
    straight = _run(episode, commands)
    episode.reset(seed=11)
    _run(episode, commands[:at])
    snapshot, before = episode.snapshot(), _state(episode)
    _run(episode, _commands(seed + 1, detour))  # other commands: other physics, noise and event clocks
    episode.restore(snapshot)
    assert _equal_states(before, _state(episode)) == []
    resumed = _run(episode, commands[at:])
    assert all(_same(a, b) for a, b in zip(straight[at:], resumed, strict=True))
    assert episode.sensed_force_N == float(np.linalg.norm(resumed[-1].wrench[:3]))


def test_a_snapshot_restores_twice_and_across_a_noise_block_and_an_event(episode):
    commands = _commands(3, 900)
    episode.reset(seed=2)
    _run(episode, commands[:300])
    snapshot, before = episode.snapshot(), _state(episode)
    first = _run(episode, commands[300:])
    # A long detour that draws more than one block of sensor noise (a hold: no event), then ends the episode
    # (a 6 mm offset slides the tip off the mouth); then a reset with another seed: the snapshot still brings
    # back the same episode.
    _run(episode, [Command((0.0, 0.0, 0.0), 0.0, False)] * 4500)
    assert not episode.done
    far = _run(episode, [Command((0.006, 0.0, 0.006), 0.0, True)] * 5000)
    assert far[-1].event is not None and episode.done
    episode.reset(seed=9)
    for _ in range(2):
        episode.restore(snapshot)
        assert not episode.done and episode.last_event is None
        assert _equal_states(before, _state(episode)) == []
        again = _run(episode, commands[300:])
        assert all(_same(a, b) for a, b in zip(first, again, strict=True))


def test_a_snapshot_of_another_model_is_refused(episode):
    other = Episode(get_line("B"), InitialCondition())
    with pytest.raises(InvalidParameterError) as err:
        episode.restore(other.snapshot())
    assert err.value.field == "snapshot"
