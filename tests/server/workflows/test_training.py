"""train_model: hold-out of whole takes, asked vs chosen epochs, per-axis accuracy."""

import numpy as np
import pytest

from learning.classes import MOTIONS
from learning.dataset import NO_TAKE, Dataset
from server.workflows.training import FALLBACK_TAKE_SAMPLES, _holdout, _take_groups, train_model

TAKES_PER_CASE = 5
SAMPLES_PER_TAKE = 20


def probe_dataset(seed=0, takes=True):
    """18 recordings (one per case) of 5 takes × 20 windows; each take has its own contact amplitude and a
    quarter of its windows at the zero wrench (no contact yet), so classes overlap as in a real probe."""
    rng = np.random.default_rng(seed)
    m = MOTIONS.astype(float)
    direction = np.stack(
        [-8 * m[:, 0], 3 + 2 * abs(m[:, 0]) + 2 * abs(m[:, 1]), 8 * m[:, 1], -0.5 * m[:, 2], 0 * m[:, 0]], 1
    )
    rows, y, rec, take, time_s = [], [], [], [], []
    for case in range(1, 19):
        for t in range(TAKES_PER_CASE):
            amplitude = rng.uniform(0.3, 1.5)
            ramp = np.minimum(np.arange(SAMPLES_PER_TAKE) / 5.0, 1.0)[:, None]  # ramp-in: zero wrench first
            rows.append(direction[case - 1] * amplitude * ramp + rng.normal(0, 0.1, (SAMPLES_PER_TAKE, 5)))
            y += [case] * SAMPLES_PER_TAKE
            rec += [f"probe-c{case:02d}"] * SAMPLES_PER_TAKE
            take += [t] * SAMPLES_PER_TAKE
            time_s += list((t * SAMPLES_PER_TAKE + np.arange(SAMPLES_PER_TAKE)) / 15.0)
    return Dataset.from_arrays(
        np.concatenate(rows),
        np.array(y),
        line="A",
        recording=rec,
        case=np.array(y),
        time_s=np.array(time_s),
        take=np.array(take) if takes else NO_TAKE,
    )


def test_holdout_keeps_whole_takes_and_every_class_in_both_splits():
    data = probe_dataset()
    groups, kind = _take_groups(data)
    assert kind == "take" and np.unique(groups).size == 18 * TAKES_PER_CASE
    val = _holdout(data.y, groups, 0.2, np.random.default_rng(0))
    assert not set(groups[val]) & set(groups[~val])  # no take on both sides
    for c in range(1, 19):
        held = np.unique(groups[val & (data.y == c)]).size
        assert held == 1  # round(0.2 · 5 takes)
        assert np.any(~val & (data.y == c))


def test_without_takes_blocks_of_consecutive_samples_are_held_out():
    data = probe_dataset(takes=False)
    groups, kind = _take_groups(data)
    assert kind == "time_block"
    for g in np.unique(groups):
        rows = np.flatnonzero(groups == g)
        assert rows.size == min(FALLBACK_TAKE_SAMPLES, TAKES_PER_CASE * SAMPLES_PER_TAKE // 5)
        assert np.unique(data.recording[rows]).size == 1
        assert np.all(np.diff(data.time_s[rows]) > 0)  # one contiguous stretch in time


def test_default_trains_the_asked_epochs_and_reports_per_axis_accuracy():
    result = train_model([probe_dataset()], epochs=30, seed=1, select_epochs=True)
    m = result.metrics
    assert result.epochs_asked == 30 and m["params"]["epochs"] == 30
    assert m["validation_split"] == "take" and m["n_validation_takes"] == 18
    scores = m["epoch_scores"]
    assert scores["30"] >= max(scores.values()) - 0.02, scores  # more epochs do not hurt
    assert set(m["axis_accuracy"]) == {"x", "z", "roll"}
    assert all(m["accuracy"] <= a <= 1 for a in m["axis_accuracy"].values())
    plain = train_model([probe_dataset()], epochs=30, seed=1)
    assert plain.epochs_chosen == plain.epochs_asked == 30 and "epoch_scores" not in plain.metrics


def test_matlab_lvq1_needs_epoch_selection_and_the_result_says_so():
    result = train_model(
        [probe_dataset()], epochs=100, seed=1, algorithm="lvq1", lr_schedule="constant", select_epochs=True
    )
    assert result.epochs_asked == 100 and result.epochs_chosen < 100
    assert result.metrics["params"]["epochs_selected"] == result.epochs_chosen
    assert max(result.metrics["epoch_scores"].values()) == result.metrics["accuracy"]


def test_short_recordings_without_takes_still_hold_out_blocks():
    data = probe_dataset(takes=False).subset(np.arange(18 * 100) % 100 < 12)  # 12 windows per case
    result = train_model([data], epochs=5)
    assert result.metrics["validation_split"] == "time_block" and result.metrics["n_validation"] > 0
    one_take = probe_dataset().subset(probe_dataset().take == 0)  # nothing to spare: train-set metrics
    assert train_model([one_take], epochs=5).metrics["validation_split"] == "none"


@pytest.mark.parametrize("bad", [-0.1, 1.0])
def test_bad_validation_fraction_names_the_field(bad):
    from learning.errors import InvalidInputError

    with pytest.raises(InvalidInputError) as info:
        train_model([probe_dataset()], validation_fraction=bad)
    assert info.value.field == "validation_fraction"
