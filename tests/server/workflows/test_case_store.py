"""``CaseStore``: a probe case comes back exactly as recorded, and a pair it cannot trust is not returned."""

from __future__ import annotations

import numpy as np
import pytest

from server.workflows.case_store import CaseStore
from server.workflows.probe import CaseRecording


def _recording(with_trace: bool) -> CaseRecording:
    rng = np.random.default_rng(4)
    m = 12
    trace = (
        {
            "time_s": np.arange(30) / 1000.0,
            "wrench": rng.normal(size=(30, 6)),
            "take": np.repeat([0, 1], 15),
        }
        if with_trace
        else {}
    )
    return CaseRecording(
        label=7,
        X=rng.normal(size=(m, 5)),
        time_s=np.arange(1, m + 1) / 15.0,
        take=np.repeat([0, 1], m // 2),
        motion_mm=rng.normal(size=(m, 2)),
        roll_deg=np.full(m, 3.0),
        flagged=np.arange(m) % 5 == 0,
        reasons=tuple("push too weak" if i % 5 == 0 else "" for i in range(m)),
        take_ends=("depth", "complete"),
        n_steps=1234,
        trace=trace,
        line="A",
        seed=3,
    )


@pytest.mark.parametrize("with_trace", [False, True])
def test_a_case_round_trips_bit_for_bit(tmp_path, with_trace):
    store = CaseStore(tmp_path / "cases")
    recording = _recording(with_trace)
    store.save("abc123", recording)
    back = store.load(["abc123", "missing"])
    assert list(back) == ["abc123"]
    got = back["abc123"]
    for name in ("X", "time_s", "take", "motion_mm", "roll_deg", "flagged"):
        assert np.array_equal(getattr(got, name), getattr(recording, name)), name
        assert getattr(got, name).dtype == getattr(recording, name).dtype, name
    assert set(got.trace) == set(recording.trace)
    for name, value in recording.trace.items():
        assert np.array_equal(got.trace[name], value)
    assert (got.label, got.line, got.seed, got.n_steps) == (7, "A", 3, 1234)
    assert got.reasons == recording.reasons and got.take_ends == recording.take_ends


def test_a_torn_or_tampered_pair_is_not_returned(tmp_path):
    store = CaseStore(tmp_path)
    for key in ("torn", "tampered", "nojson"):
        store.save(key, _recording(True))
    torn = tmp_path / "torn.npz"
    torn.write_bytes(torn.read_bytes()[:100])
    tampered = tmp_path / "tampered.npz"
    data = bytearray(tampered.read_bytes())
    data[-30] ^= 0xFF
    tampered.write_bytes(bytes(data))
    (tmp_path / "nojson.json").unlink()
    assert store.load(["torn", "tampered", "nojson"]) == {}


def test_a_key_is_never_a_path(tmp_path):
    with pytest.raises(ValueError):
        CaseStore(tmp_path).save("../x", _recording(False))
