"""DatasetService: every way a dataset is made is bounded in rows, and repeated ids are refused."""

from __future__ import annotations

import numpy as np
import pytest
from sqlalchemy import update

from learning import dataset as dataset_module
from server.db.models import FeatureSample, Recording
from server.errors import Invalid
from tests.server.api.state import stored_state
from tests.server.api_support import synthetic_dataset


@pytest.fixture
def small_limit(monkeypatch) -> int:
    """A row limit of 300, so the tests need no half-million-row datasets."""
    monkeypatch.setattr(dataset_module, "MAX_SAMPLES", 300)
    return 300


def _refused(services, call, *args, **kwargs) -> Invalid:
    before = stored_state(services)
    with pytest.raises(Invalid) as caught:
        call(*args, **kwargs)
    assert stored_state(services) == before, "a refused request changed the stored state"
    return caught.value


def _take(services, n_samples: int, case: int = 1) -> str:
    row = services.recordings.start("A", case, operator="scripted")
    samples = {
        "X": np.ones((n_samples, 5)),
        "time_s": np.arange(n_samples) / 15.0,
        "flagged": np.zeros(n_samples, bool),
    }
    services.recordings.complete(row.id, {"time_s": np.zeros(4)}, samples=samples)
    return row.id


def test_derive_refuses_a_merge_past_the_row_limit_before_loading_it(services, small_limit, monkeypatch):
    a = services.datasets.store(synthetic_dataset(per_class=10), origin="upload").id  # 180 rows
    b = services.datasets.store(synthetic_dataset(per_class=10, seed=1), origin="upload").id
    loaded = []
    real_load = services.datasets.load
    monkeypatch.setattr(services.datasets, "load", lambda i: loaded.append(i) or real_load(i))
    error = _refused(services, services.datasets.derive, a, merge_with=[b])
    assert error.field == "merge_with" and error.allowed == "1..300 samples" and "360 samples" in str(error)
    assert loaded == [a], "the merged dataset was loaded although the stored counts refuse it"


def test_derive_counts_the_rows_left_after_dropping(services, small_limit):
    a = services.datasets.store(synthetic_dataset(per_class=10), origin="upload").id
    b = services.datasets.store(synthetic_dataset(per_class=10, seed=1), origin="upload").id
    # 18 recordings of 10 samples: dropping 7 leaves 110 + 180 = 290 <= 300.
    row = services.datasets.derive(a, merge_with=[b], drop_recordings=[f"rec{k}" for k in range(1, 8)])
    assert row.n_samples == 290


@pytest.mark.parametrize("merge", ["self", "repeat"])
def test_derive_refuses_ids_that_would_duplicate_samples(services, merge):
    a = services.datasets.store(synthetic_dataset(), origin="upload").id
    b = services.datasets.store(synthetic_dataset(seed=1), origin="upload").id
    merge_with = [b, a] if merge == "self" else [b, b]
    error = _refused(services, services.datasets.derive, a, merge_with=merge_with)
    assert error.field == "merge_with"
    assert error.allowed == ("ids of other datasets" if merge == "self" else "distinct ids")


def test_from_recordings_refuses_too_many_samples_before_fetching_them(services, small_limit):
    ids = [_take(services, 200, case=1), _take(services, 200, case=2)]
    error = _refused(services, services.datasets.from_recordings, ids)
    assert error.field == "recording_ids" and error.allowed == "1..300 samples"
    assert services.datasets.from_recordings(ids[:1]).n_samples == 200


def test_from_recordings_counts_only_the_samples_it_would_keep(services, small_limit):
    a, b = _take(services, 200, case=1), _take(services, 200, case=2)
    with services.db.write() as session:  # flag most of b's samples
        session.execute(
            update(FeatureSample).where(FeatureSample.recording_id == b, FeatureSample.index < 150).values(flagged=True)
        )
    assert services.datasets.from_recordings([a, b], include_flagged=False).n_samples == 250


def test_repeated_recording_ids_are_refused_not_dropped(services):
    rid = _take(services, 20)
    error = _refused(services, services.datasets.from_recordings, [rid, rid])
    assert error.field == "recording_ids" and error.allowed == "distinct ids"


def test_repeated_training_datasets_are_refused_not_dropped(services):
    a = services.datasets.store(synthetic_dataset(), origin="upload").id
    error = _refused(services, services.start_training, [a, a])
    assert error.field == "dataset_ids" and error.allowed == "distinct ids"


def test_store_names_the_field_that_set_the_size(services, small_limit):
    # A generation job stores with field="n_samples"; the bound is the same for every origin.
    error = _refused(
        services, services.datasets.store, synthetic_dataset(per_class=17), origin="generation", field="n_samples"
    )
    assert error.field == "n_samples" and error.allowed == "1..300 samples"


def test_a_merge_of_two_lines_has_no_single_source_line(services):
    a = services.datasets.store(synthetic_dataset(line="A"), origin="upload").id
    b = services.datasets.store(synthetic_dataset(line="B", seed=1), origin="upload").id
    merged = services.datasets.derive(a, merge_with=[b])
    assert merged.line_name == "A+B" and "line" not in merged.meta
    assert set(merged.meta["lines"]) == {"A", "B"} and merged.meta["lines"]["B"]["name"] == "B"
    # Dropping every A sample leaves B alone: meta.line is then B's parameters, not the source's.
    only_b = services.datasets.derive(a, merge_with=[b], drop_recordings=[f"rec{k}" for k in range(1, 19)])
    assert only_b.line_name == "B" and only_b.meta["line"]["name"] == "B"
    same = services.datasets.derive(a)
    assert same.meta["line"]["name"] == "A" and list(same.meta["lines"]) == ["A"]


def test_recordings_of_two_lines_under_one_name_are_not_merged_into_one_provenance(services):
    """Stored before names were tied to one set of parameters, two takes may name one line but differ:
    the dataset would hold two lines under one name and give generation the wrong source line."""
    a, b = _take(services, 20, case=1), _take(services, 20, case=2)
    with services.db.write() as session:
        row = session.get_one(Recording, b)
        row.line_params = dict(row.line_params, friction=row.line_params["friction"] + 0.1)
    error = _refused(services, services.datasets.from_recordings, [a, b])
    assert error.field == "recording_ids" and b in str(error)
    assert (
        services.datasets.from_recordings([a]).meta["line"] == services.datasets.from_recordings([a]).meta["lines"]["A"]
    )
