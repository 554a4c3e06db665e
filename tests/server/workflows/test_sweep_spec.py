"""The one sweep spec (server/workflows/sweep_spec.py): validation once, one cap, runs in grid order."""

from __future__ import annotations

import pytest

from server.errors import Invalid
from server.workflows.seeds import MAX_SEED, start_pose
from server.workflows.sweep_spec import MAX_SWEEP_RUNS, SweepSpec, task_arguments
from sim.catalog import get_line
from sim.conditions import PAPER_CONDITIONS
from sim.controller_config import ControllerConfig
from sim.errors import InvalidParameterError

LINE = get_line("A").to_dict()
CONDITIONS = (PAPER_CONDITIONS[1].to_dict(), PAPER_CONDITIONS[3].to_dict())


def spec(**changes):
    fields = {"model_ids": ("m",), "lines": (LINE,), "conditions": CONDITIONS, "seeds": (0, 1, 2)}
    return SweepSpec(**{**fields, **changes})


@pytest.mark.parametrize(
    "changes, field",
    [
        ({"model_ids": ()}, "model_ids"),
        ({"conditions": []}, "conditions"),
        ({"seeds": (-1,)}, "seeds"),
        ({"seeds": (MAX_SEED + 1,)}, "seeds"),
        ({"seeds": (0, 0)}, "lines"),
        ({"jitter_mm": 5.5}, "jitter_mm"),
        ({"jitter_deg": float("nan")}, "jitter_deg"),
        ({"seeds": tuple(range(MAX_SWEEP_RUNS // 4 + 1)), "baseline": True}, "seeds"),
    ],
)
def test_bad_specs_name_the_field_and_the_range(changes, field):
    with pytest.raises(Invalid) as err:
        spec(**changes)
    assert err.value.field == field and err.value.allowed


def test_a_bad_line_raises_the_cores_error_naming_its_field():
    with pytest.raises(InvalidParameterError) as err:
        spec(lines=(dict(LINE, clearance_mm=0.0),))
    assert err.value.field == "clearance_mm"


def test_the_baseline_row_repeats_the_grid_from_the_same_starts_without_corrections():
    sweep = spec(baseline=True, jitter_mm=0.5, jitter_deg=0.5, jitter_key=7, episode_seed_base=1000)
    runs = sweep.runs()
    assert len(runs) == sweep.n_runs == 2 * 2 * 3
    lvq, none = runs[:6], runs[6:]
    assert [r.row for r in lvq] == ["lvq"] * 6 and [r.row for r in none] == ["none"] * 6
    assert [r.start for r in lvq] == [r.start for r in none]
    assert len({r.task_id for r in runs}) == len(runs)
    assert (
        runs[4].start
        == start_pose(PAPER_CONDITIONS[3], key=7, condition_index=1, seed=1, offset_mm=0.5, roll_deg=0.5).to_dict()
    )
    assert runs[4].episode_seed == 1001 and runs[3].start == runs[3].condition
    config = ControllerConfig()
    straight = task_arguments(none[0], config=config)
    assert straight["config"]["roll_source"] == "class" and not any(any(row) for row in straight["table"]["rows"])
    assert task_arguments(lvq[0]) == {"line": LINE, "condition": lvq[0].start, "seed": 1000}


def test_the_rest_grid_runs_exact_conditions_with_the_seed_as_episode_seed():
    runs = spec(seeds=(4, 9)).runs()
    assert [(r.seed, r.episode_seed) for r in runs] == [(4, 4), (9, 9)] * 2
    assert all(r.start == r.condition for r in runs)
    assert spec().grid_params() == {
        "model_ids": ["m"],
        "lines": [LINE],
        "conditions": list(CONDITIONS),
        "seeds": [0, 1, 2],
    }
