"""A short end-to-end run on reduced sizes: probe → dataset → train → generate → insert, and the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from learning.classes import MOTIONS
from learning.dataset import Dataset
from learning.errors import InvalidInputError, LearningError
from learning.model_file import load_model, save_model
from server.cli import main
from server.workflows.generation import generate_for_line, rescale_for_line
from server.workflows.insertion import run_insertion
from server.workflows.probe import record_case, record_probe
from server.workflows.training import evaluate, train_model
from sim.catalog import get_line
from sim.conditions import InitialCondition
from sim.errors import InvalidParameterError
from sim.line_type import LineType
from sim.protocol import ProbeProtocol

#: A short sleeve keeps every episode a few simulated seconds.
SHORT_A = LineType.from_dict({**get_line("A").to_dict(), "name": "A-short", "sleeve_length_mm": 40.0})
SHORT_B = LineType.from_dict({**get_line("B").to_dict(), "name": "B-short", "sleeve_length_mm": 30.0})
TINY = ProbeProtocol(duration_s=1.0, ramp_s=0.2, max_take_s=2.0)

pytestmark = pytest.mark.slow  # ~40 s of simulation in all


@pytest.fixture(scope="module")
def probe():
    return record_probe(SHORT_A, seed=3, protocol=TINY)


def test_probe_counts_labels_and_provenance(probe):
    data = probe.dataset
    assert len(data) == 18 * TINY.samples_per_case == 18 * 15
    assert data.class_counts() == {k: 15 for k in range(1, 19)}
    np.testing.assert_array_equal(data.y, data.case)
    assert set(data.source.tolist()) == {"measured"}
    assert data.meta["line"] == SHORT_A.to_dict() and data.meta["protocol"] == TINY.to_dict()
    assert probe.audit["n_samples"] == len(data)
    # The operator's ramp-in falls inside every take's settling: a correct scripted probe passes the audit.
    assert probe.audit["n_flagged"] == 0 and set(probe.audit["flagged_per_case"].values()) == {0}
    assert not data.flagged.any()
    times = data.time_s[data.case == 1]
    assert np.all(np.diff(times) > 0)


def test_probe_is_seeded():
    a = record_case(SHORT_A, 14, seed=5, protocol=TINY)
    b = record_case(SHORT_A, 14, seed=5, protocol=TINY)
    c = record_case(SHORT_A, 14, seed=6, protocol=TINY)
    np.testing.assert_array_equal(a.X, b.X)
    assert not np.array_equal(a.X, c.X)


def test_long_case_reseats_at_the_entrance():
    protocol = ProbeProtocol(duration_s=3.0, reseat_depth_fraction=0.3)
    rec = record_case(SHORT_A, 9, seed=0, protocol=protocol, keep_trace=True)
    assert len(rec.X) == 45 and len(rec.take_ends) >= 2
    assert rec.take_ends[0] in ("depth", "jammed", "escaped", "inserted")
    depth = rec.trace["insertion_depth_m"]
    assert depth.max() <= 0.3 * SHORT_A.sleeve_length_m + 0.002  # never runs on to the sleeve end
    np.testing.assert_array_equal(np.unique(rec.take), np.arange(len(rec.take_ends)))


def test_train_generate_insert(probe, tmp_path):
    trained = train_model([probe.dataset], epochs=20, seed=1)
    assert 0.0 <= trained.metrics["accuracy"] <= 1.0
    assert np.asarray(trained.metrics["confusion"]).shape == (18, 18)
    assert trained.metrics["n_excluded_flagged"] == probe.audit["n_flagged"]
    rescaled = rescale_for_line(probe.dataset, SHORT_B)
    assert len(rescaled) == len(probe.dataset) - probe.audit["n_flagged"]
    both = train_model([probe.dataset, rescaled], epochs=20, seed=1)
    assert both.metrics["n_samples"] == 2 * len(rescaled)
    assert 0.0 <= evaluate(both.model, probe.dataset)["accuracy"] <= 1.0

    ticks = []
    result = run_insertion(
        trained.model,
        SHORT_A,
        InitialCondition(2.0, 0.0, 2.0),
        seed=0,
        trace_every=5,
        on_tick=lambda obs, d: ticks.append(d),
    )
    assert result.event in ("inserted", "jammed", "escaped", "diverged", "timeout")
    assert result.success == (result.event == "inserted")
    assert result.timeline[0]["detail"] == "approach"
    decisions = [d for d in ticks if d is not None]
    assert len(decisions) == len(result.decisions) > 0
    assert all(d.label is None or 1 <= d.label <= 18 for d in decisions)
    n = len(result.trace["time_s"])
    assert result.trace["wrench"].shape == (n, 6) and result.trace["line_offset_m"].shape == (n, 3)
    # The trace carries the moment about the sleeve entrance and whether the push was held (0/1).
    moment = result.trace["entrance_moment_Nm"]
    assert moment.shape == (n,) and np.all(np.isfinite(moment))
    assert set(np.unique(result.trace["holding"])) <= {0.0, 1.0}
    assert result.max_force_N > 0
    json.dumps(result.summary())

    # The same model through its file round trip decides identically.
    path = save_model(trained.model, tmp_path / "m")
    loaded, _ = load_model(path)
    again = run_insertion(loaded, SHORT_A, InitialCondition(2.0, 0.0, 2.0), seed=0, trace_every=0)
    assert [d["label"] for d in again.decisions] == [d["label"] for d in result.decisions]
    assert again.event == result.event


def _separable_probe(line: LineType, n_per_class: int = 40) -> Dataset:
    """A probe-like dataset whose classes are well apart (the fuzzy generator needs that; the tiny probe
    above is too short for the wrench to develop)."""
    rng = np.random.default_rng(0)
    signs = MOTIONS.astype(float)
    y = np.repeat(np.arange(1, 19), n_per_class)
    s = signs[y - 1]
    X = np.stack(
        [
            -6 * s[:, 0],
            2 + 0.5 * np.abs(s).sum(axis=1),
            -6 * s[:, 1] - 1.5 * s[:, 2],
            s[:, 1] + 0.4 * s[:, 2],
            -s[:, 0],
        ],
        axis=1,
    ) + rng.normal(scale=0.2, size=(len(y), 5))
    return Dataset.from_arrays(
        X, y, line=line.name, recording="synthetic", case=y, meta={"name": "synthetic", "line": line.to_dict()}
    )


def test_generation_and_rescaling_use_the_line_physics():
    source = _separable_probe(SHORT_A)
    virtual = generate_for_line(source, SHORT_B, n_samples=360, seed=2)
    assert len(virtual) == 360 and set(virtual.source.tolist()) == {"virtual"}
    assert set(np.unique(virtual.y).tolist()) == set(range(1, 19))
    assert set(virtual.line.tolist()) == {"B-short"} and virtual.meta["line"] == SHORT_B.to_dict()
    assert 0 < virtual.meta["scale"] < 1  # B is thinner and much less stiff: smaller contact forces
    rescaled = rescale_for_line(source, SHORT_B)
    np.testing.assert_allclose(rescaled.X, source.X * virtual.meta["scale"])
    np.testing.assert_array_equal(rescaled.y, source.y)
    # A recording of B whose forces happen to be A's: the calibration overrides the physics, scale ≈ 1.
    on_b = Dataset.from_arrays(source.X, source.y, line="B-short", recording="cal", meta={"line": SHORT_B.to_dict()})
    calibrated = generate_for_line(source, SHORT_B, n_samples=360, seed=2, calibration=on_b)
    assert calibrated.meta["calibrated"] and calibrated.meta["scale"] == pytest.approx(1.0, rel=0.05)
    # Neither virtual data nor a recording of another line can calibrate B.
    for calibration, says in ((virtual, "no unflagged measured samples"), (source, "recorded on line 'A-short'")):
        with pytest.raises(InvalidInputError) as refused:
            generate_for_line(source, SHORT_B, n_samples=360, calibration=calibration)
        assert refused.value.field == "calibration" and says in str(refused.value)
    with pytest.raises(LearningError):
        generate_for_line(Dataset.from_arrays(source.X, source.y, line="A", recording="r"), SHORT_B)


def test_stop_aborts_an_insertion(probe):
    model = train_model([probe.dataset], epochs=5, validation_fraction=0.0).model
    result = run_insertion(model, SHORT_A, InitialCondition(), stop=lambda: True, trace_every=0)
    assert result.event == "stopped" and not result.success
    assert result.timeline[-1]["detail"].startswith("failed")


def test_cli_train_and_insert(probe, tmp_path, capsys):
    data = probe.dataset.save(tmp_path / "probe")
    line = tmp_path / "line.json"
    line.write_text(SHORT_A.to_json())
    cond = tmp_path / "cond.json"
    cond.write_text('{"x_offset_mm": 1.0, "sleeve_roll_deg": 1.0}')
    assert (
        main(
            ["train", "--data", str(data), "--out", str(tmp_path / "model"), "--epochs", "10", "--seed", "2", "--json"]
        )
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert 0.0 <= out["accuracy"] <= 1.0
    code = main(
        ["insert", "--model", str(tmp_path / "model.npz"), "--line", str(line), "--condition", str(cond), "--json"]
    )
    result = json.loads(capsys.readouterr().out)
    assert code == (0 if result["success"] else 1)
    assert result["timeline"][0]["detail"] == "approach"
    assert Dataset.load(data).meta["line"]["name"] == "A-short"


def test_cli_generate_prints_a_json_summary_and_names_a_bad_calibration(tmp_path, capsys):
    source = _separable_probe(SHORT_A).save(tmp_path / "a")
    argv = ["generate", "--source", str(source), "--target", "B", "--out", str(tmp_path / "v"), "--n", "360"]
    assert main([*argv, "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    virtual = Dataset.load(tmp_path / "v.npz")
    assert summary["n_samples"] == len(virtual) == 360 and summary["line"] == "B"
    assert summary["scale"] == virtual.meta["scale"] and not summary["calibrated"]
    assert sum(summary["counts_per_class"].values()) == 360 and summary["classes_missing"] == []
    assert main([*argv[:-4], "--out", str(tmp_path / "w"), "--calibration", str(source)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("liveline generate: error: --calibration: was recorded on line 'A-short'"), err
    assert not (tmp_path / "w.npz").exists()


def test_cli_reports_bad_input(tmp_path, capsys):
    assert main(["insert", "--model", str(tmp_path / "none.npz"), "--line", "A", "--condition", "7"]) == 2
    assert "error" in capsys.readouterr().err
    with pytest.raises(InvalidParameterError):
        record_case(SHORT_A, 19, seed=0, protocol=TINY)
