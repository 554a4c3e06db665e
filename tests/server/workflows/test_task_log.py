"""``TaskLog`` and ``task_key``: finished work is found again by what determined it, and a torn line is harmless."""

from __future__ import annotations

import json
import math

from hypothesis import given
from hypothesis import strategies as st

from server.workflows.task_log import TaskLog, task_key


def square(x: int) -> int:
    return x * x


def cube(x: int) -> int:
    return x**3


def test_a_key_changes_with_the_function_the_arguments_and_the_bytes_content():
    base = task_key(square, {"x": 1, "model": b"abc"})
    assert base == task_key(square, {"model": b"abc", "x": 1})  # argument order does not matter
    assert base != task_key(cube, {"x": 1, "model": b"abc"})
    assert base != task_key(square, {"x": 2, "model": b"abc"})
    assert base != task_key(square, {"x": 1, "model": b"abd"})  # same size, other content


json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(), inner, max_size=4),
    max_leaves=20,
)


@given(result=json_values)
def test_results_round_trip_exactly(tmp_path_factory, result):
    log = TaskLog(tmp_path_factory.mktemp("log") / "runs.jsonl")
    log.append({"key": "k", "result": result})
    assert log.entries()["k"]["result"] == result


def test_floats_keep_every_bit_and_nan_survives(tmp_path):
    log = TaskLog(tmp_path / "runs.jsonl")
    values = [0.1 + 0.2, 1e-300, -0.0, math.pi]
    log.append({"key": "a", "result": values + [math.nan]})
    back = log.entries()["a"]["result"]
    assert [v.hex() for v in back[:4]] == [v.hex() for v in values] and math.isnan(back[4])


def test_a_torn_last_line_is_ignored_and_the_next_entry_starts_a_new_line(tmp_path):
    path = tmp_path / "sub" / "runs.jsonl"
    log = TaskLog(path)
    assert log.entries() == {}
    log.append({"key": "a", "result": 1})
    with path.open("a") as f:
        f.write('{"key": "b", "res')  # an interrupted append
    assert set(log.entries()) == {"a"}
    log.append({"key": "c", "result": 3})
    assert {k: e["result"] for k, e in log.entries().items()} == {"a": 1, "c": 3}
    assert json.loads(path.read_text().splitlines()[-1]) == {"key": "c", "result": 3}


def test_lines_that_are_not_entries_are_skipped(tmp_path):
    path = tmp_path / "runs.jsonl"
    path.write_text('[1, 2]\n{"no_key": 1}\n{"key": 5}\n{"key": "ok", "result": null}\n')
    assert list(TaskLog(path).entries()) == ["ok"]


def test_numpy_results_are_stored_as_plain_lists_and_numbers(tmp_path):
    import numpy as np

    log = TaskLog(tmp_path / "runs.jsonl")
    log.save("k", {"trace": np.arange(6.0).reshape(3, 2) / 3, "n": np.int64(4), "ok": np.bool_(True)})
    assert log.load(["k", "other"]) == {
        "k": {"trace": [[0.0, 1 / 3], [2 / 3, 1.0], [4 / 3, 5 / 3]], "n": 4, "ok": True}
    }
