"""The transfer study: its table, its cache (resume without redoing work) and its argument checks."""

from __future__ import annotations

import json

import numpy as np
import pytest

from learning.lvq import LVQClassifier
from learning.model_file import save_model
from server.workflows.insertion import insertion_task
from server.workflows.study import MODEL_KINDS, RUN_FIELDS, _insert_start_task, in_process_map, run_study
from sim.conditions import PAPER_CONDITIONS
from sim.contact_state import N_CLASSES
from sim.controller_config import ControllerConfig
from sim.correction_table import CorrectionTable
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
    # Source + its own independent probe + the stiffer target, 18 cases each; one insertion task per start
    # (2 targets × 1 condition × 1 seed), each running the 4 models.
    assert len(mapper.calls) == 3 * N_CLASSES + 2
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
    assert data["settings"]["environment"]["packages"]["mujoco"]  # which build of the physics made the numbers
    assert "| short | 1.00 |" in (tmp_path / "study.md").read_text()
    assert (tmp_path / "study.png").stat().st_size > 1000


def test_an_interrupted_study_resumes_without_redoing_finished_probes_or_cells(tmp_path):
    first = CountingMap(fail_after=3 * N_CLASSES + 1)
    with pytest.raises(KeyboardInterrupt):
        _run(tmp_path, first)
    lines = (tmp_path / "cache" / "cells.jsonl").read_text().splitlines()
    assert len(lines) == len(MODEL_KINDS)  # one seed per cell: the finished start stored its 4 cells

    second = CountingMap()
    resumed = _run(tmp_path, second)
    assert len(second.calls) == 1  # no probe case and no finished cell again: only the other target's start

    third = CountingMap()
    again = _run(tmp_path, third)
    assert third.calls == []
    assert [c.to_dict() for c in again.cells] == [c.to_dict() for c in resumed.cells]


def test_a_changed_setting_does_not_reuse_cached_cells(tmp_path):
    _run(tmp_path, CountingMap())
    mapper = CountingMap()
    _run(tmp_path, mapper, jitter_offset_mm=0.25)
    assert len(mapper.calls) == 2  # probes reused, every start (2 targets) inserted again


def _model_files(tmp_path, seed):
    rng = np.random.default_rng(seed)
    model = LVQClassifier(n_prototypes=36, max_epochs=3, random_state=seed).fit(
        rng.standard_normal((360, 5)), np.repeat(np.arange(1, 19), 20)
    )
    path = save_model(model, tmp_path / f"model{seed}")
    return path.read_bytes(), path.with_suffix(".json").read_text()


def test_models_sharing_one_settled_episode_give_the_runs_of_separate_insertions(tmp_path):
    models = [_model_files(tmp_path, 0), _model_files(tmp_path, 1), _model_files(tmp_path, 0)]
    common = {
        "line": SHORT.to_dict(),
        "condition": PAPER_CONDITIONS[3].to_dict(),
        "seed": 5,
        "config": ControllerConfig().to_dict(),
        "table": CorrectionTable.restoring().to_dict(),
    }
    shared = _insert_start_task(models=models, **common)
    alone = [insertion_task(model_npz=npz, model_manifest=manifest, **common) for npz, manifest in models]
    assert shared == [{k: run[k] for k in RUN_FIELDS} for run in alone]
    assert shared[0] == shared[2]  # a later run on the reused episode is the first one again


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"seeds": 0}, "seeds"), ({"targets": []}, "targets"), ({"targets": [SHORT, SHORT]}, "targets")],
)
def test_bad_study_arguments_name_their_field(tmp_path, kwargs, field):
    args = {"seeds": 1, "targets": [SHORT], **kwargs}
    with pytest.raises(InvalidParameterError) as err:
        run_study(SHORT, args.pop("targets"), out_dir=tmp_path, protocol=TINY, **args)
    assert err.value.field == field
