"""The transfer study: its table, its cache (resume without redoing work) and its argument checks."""

from __future__ import annotations

import json

import pytest

from server.workflows.study import MODEL_KINDS, in_process_map, run_study
from sim.conditions import PAPER_CONDITIONS
from sim.contact_state import N_CLASSES
from sim.errors import InvalidParameterError
from sim.line_type import LineType
from sim.protocol import ProbeProtocol
from tests.server.api_support import SHORT_LINE, TINY_PROTOCOL

TINY = ProbeProtocol(**TINY_PROTOCOL)
SHORT = LineType.from_dict(SHORT_LINE)
STIFFER = LineType.from_dict({**SHORT.to_dict(), "name": "stiffer", "bending_stiffness_Nm2": 1.0})

pytestmark = pytest.mark.slow


class CountingMap:
    """An in-process ``map_tasks`` that counts the tasks it runs and can stop after ``fail_after`` of them."""

    def __init__(self, fail_after: int | None = None) -> None:
        self.calls: list[str] = []
        self.fail_after = fail_after

    def __call__(self, fn, tasks):
        for task_id, result in in_process_map(fn, tasks):
            if self.fail_after is not None and len(self.calls) >= self.fail_after:
                raise KeyboardInterrupt
            self.calls.append(task_id)
            yield task_id, result


def _run(tmp_path, mapper, **kw):
    return run_study(
        SHORT,
        [SHORT, STIFFER],
        out_dir=tmp_path,
        seeds=1,
        conditions=[PAPER_CONDITIONS[1]],
        protocol=TINY,
        map_tasks=mapper,
        figure=kw.pop("figure", False),
        **kw,
    )


def test_study_fills_every_cell_sorted_by_stiffness_and_writes_its_files(tmp_path):
    mapper = CountingMap()
    report = _run(tmp_path, mapper, figure=True)
    # Source + its own independent probe + the stiffer target, 18 cases each; 2 targets × 4 models insertions.
    assert len(mapper.calls) == 3 * N_CLASSES + 2 * len(MODEL_KINDS)
    assert [t["name"] for t in report.targets] == ["short", "stiffer"]
    assert [t["stiffness_ratio"] for t in report.targets] == [1.0, 2.0]
    assert len(report.cells) == 2 * len(MODEL_KINDS)
    for cell in report.cells:
        assert cell.summary.n == 1 and cell.summary.successes in (0, 1) and sum(cell.summary.events.values()) == 1
    for target in ("short", "stiffer"):
        for model in MODEL_KINDS:
            assert set(report.accuracy[target][model]) == {"x", "z", "roll"}
    data = json.loads((tmp_path / "study.json").read_text())
    assert len(data["cells"]) == len(report.cells)
    assert "| short | 1.00 |" in (tmp_path / "study.md").read_text()
    assert (tmp_path / "study.png").stat().st_size > 1000


def test_an_interrupted_study_resumes_without_redoing_finished_probes_or_cells(tmp_path):
    first = CountingMap(fail_after=3 * N_CLASSES + 3)
    with pytest.raises(KeyboardInterrupt):
        _run(tmp_path, first)
    lines = (tmp_path / "cache" / "cells.jsonl").read_text().splitlines()
    assert len(lines) == 3  # one seed per cell: every finished insertion is a stored cell

    second = CountingMap()
    resumed = _run(tmp_path, second)
    assert len(second.calls) == 2 * len(MODEL_KINDS) - 3  # no probe case and no finished cell again

    third = CountingMap()
    again = _run(tmp_path, third)
    assert third.calls == []
    assert [c.to_dict() for c in again.cells] == [c.to_dict() for c in resumed.cells]


def test_a_changed_setting_does_not_reuse_cached_cells(tmp_path):
    _run(tmp_path, CountingMap())
    mapper = CountingMap()
    _run(tmp_path, mapper, jitter_offset_mm=0.25)
    assert len(mapper.calls) == 2 * len(MODEL_KINDS)  # probes reused, every insertion redone


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"seeds": 0}, "seeds"), ({"targets": []}, "targets"), ({"targets": [SHORT, SHORT]}, "targets")],
)
def test_bad_study_arguments_name_their_field(tmp_path, kwargs, field):
    args = {"seeds": 1, "targets": [SHORT], **kwargs}
    with pytest.raises(InvalidParameterError) as err:
        run_study(SHORT, args.pop("targets"), out_dir=tmp_path, protocol=TINY, **args)
    assert err.value.field == field
