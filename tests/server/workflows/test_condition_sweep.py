"""``liveline sweep``: a model's success over a grid of initial conditions, next to the straight push."""

from __future__ import annotations

import json

import numpy as np
import pytest

from learning.classes import MOTIONS
from learning.dataset import Dataset
from learning.model_file import save_model
from learning.safe_npz import read_pair
from server.cli import main
from server.errors import Invalid
from server.workflows.condition_sweep import condition_grid, run_condition_sweep
from server.workflows.figures import plot_sweep
from server.workflows.insertion import NO_CORRECTION, run_insertion
from server.workflows.training import train_model
from sim.catalog import get_line
from sim.conditions import InitialCondition
from sim.correction_table import CorrectionTable
from sim.errors import InvalidParameterError
from sim.line_type import LineType

#: A 30 mm sleeve keeps every episode a few simulated seconds.
SHORT_B = LineType.from_dict({**get_line("B").to_dict(), "name": "B-short", "sleeve_length_mm": 30.0})


@pytest.fixture(scope="module")
def model_file(tmp_path_factory):
    """A small LVQ model trained on well-separated synthetic contact states (restoring wrench signs)."""
    rng = np.random.default_rng(0)
    y = np.repeat(np.arange(1, 19), 30)
    s = MOTIONS.astype(float)[y - 1]
    X = np.stack(
        [
            -4 * s[:, 0],
            1 + 0.3 * np.abs(s).sum(axis=1),
            -4 * s[:, 1] - s[:, 2],
            0.7 * s[:, 1] + 0.2 * s[:, 2],
            -0.7 * s[:, 0],
        ],
        axis=1,
    ) + rng.normal(scale=0.2, size=(len(y), 5))
    data = Dataset.from_arrays(X, y, line="B-short", recording="synthetic", case=y, meta={"name": "synthetic"})
    trained = train_model([data], epochs=20, seed=0)
    return save_model(
        trained.model,
        tmp_path_factory.mktemp("model") / "m",
        metrics={"accuracy": trained.metrics["accuracy"], "confusion": trained.metrics["confusion"]},
    )


def test_grid_is_the_cartesian_product_in_order():
    grid = condition_grid([-2.0, 2.0], [0.0], [-1.0, 0.0, 1.0])
    assert len(grid) == 6
    assert [(c.x_offset_mm, c.sleeve_roll_deg) for c in grid[:3]] == [(-2.0, -1.0), (-2.0, 0.0), (-2.0, 1.0)]
    assert all(c.z_offset_mm == 0.0 for c in grid)


@pytest.mark.parametrize(
    "args, field", [(([], [0.0], [0.0]), "x_offset_mm"), (([0.0], [1.0, 1.0], [0.0]), "z_offset_mm")]
)
def test_grid_rejects_empty_and_repeated_axes(args, field):
    with pytest.raises(Invalid) as info:
        condition_grid(*args)
    assert info.value.field == field


def test_grid_rejects_values_beyond_the_condition_limits():
    with pytest.raises(InvalidParameterError) as info:
        condition_grid([0.0], [0.0], [45.0])
    assert "sleeve_roll_deg" in str(info.value) and "10" in str(info.value)


def test_bad_sweep_sizes_name_the_field(model_file):
    npz, manifest = read_pair(model_file)
    for kwargs, field in (
        ({"seeds": 0}, "seeds"),
        ({"seeds": 5000, "baseline": True}, "seeds"),
        ({"jitter_mm": -1.0}, "jitter_mm"),
    ):
        with pytest.raises(Invalid) as info:
            run_condition_sweep(npz, manifest, SHORT_B, [InitialCondition()], **kwargs)
        assert info.value.field == field


@pytest.mark.slow
def test_rows_are_paired_and_match_single_insertions(model_file, tmp_path):
    npz, manifest = read_pair(model_file)
    grid = condition_grid([0.0, 5.0], [0.0], [0.0])
    report = run_condition_sweep(npz, manifest, SHORT_B, grid, seeds=2, baseline=True, workers=2)
    assert report.varied == ("x_offset_mm",) and report.seeds == 2
    assert [(c.row, c.condition["x_offset_mm"]) for c in report.cells] == [
        ("lvq", 0.0),
        ("lvq", 5.0),
        ("none", 0.0),
        ("none", 5.0),
    ]
    for cell in report.cells:
        assert cell.n == 2 and 0 <= cell.successes <= 2 and cell.success_rate == cell.successes / 2
        assert sum(cell.events.values()) == 2 == len(cell.outcomes) and cell.max_force_N > 0
        assert (cell.mean_insertion_time_s is None) == (cell.successes == 0)

    # Seed 0 of each row is the exact grid point: the same run as one insertion with that row's table.
    from learning.model_file import load_model

    model, _ = load_model(model_file)
    for cell in report.cells:
        table = NO_CORRECTION if cell.row == "none" else CorrectionTable.restoring()
        single = run_insertion(
            model, SHORT_B, InitialCondition(**cell.condition), seed=1000, table=table, trace_every=0
        )
        assert cell.outcomes[0] == single.event
    # The straight push off-axis jams where the aligned one inserts: the grid measures something.
    none = {c.condition["x_offset_mm"]: c for c in report.cells if c.row == "none"}
    assert none[0.0].successes > none[5.0].successes

    text = report.table_text()
    assert "| 5 | 0 | 0 |" in text and "straight push success" in text
    assert plot_sweep(report, tmp_path / "one.png").stat().st_size > 10_000


def test_plot_draws_a_heatmap_for_two_axes_and_nothing_for_none(tmp_path):
    from server.workflows.condition_sweep import SweepCell, SweepReport

    cells = [
        SweepCell(
            row="lvq",
            condition=c.to_dict(),
            n=2,
            successes=i % 3,
            success_rate=(i % 3) / 2,
            mean_insertion_time_s=None,
            max_force_N=1.0,
        )
        for i, c in enumerate(condition_grid([0.0, 2.0], [0.0], [-1.0, 1.0]))
    ]
    two = SweepReport(line="B", seeds=2, varied=("x_offset_mm", "sleeve_roll_deg"), cells=cells)
    assert plot_sweep(two, tmp_path / "two.png").stat().st_size > 10_000
    assert plot_sweep(SweepReport(line="B", seeds=2, varied=(), cells=cells[:1]), tmp_path / "none.png") is None
    assert not (tmp_path / "none.png").exists()


@pytest.mark.slow
def test_cli_sweep_writes_table_json_and_figure(model_file, tmp_path, capsys):
    out = tmp_path / "sweep"
    line_file = tmp_path / "b-short.json"
    line_file.write_text(SHORT_B.to_json())
    argv = ["sweep", "--model", str(model_file), "--line", str(line_file), "--roll-deg", "-1", "1", "--seeds", "1"]
    argv += ["--workers", "2", "--out", str(out), "--step-roll-deg", "0.2"]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "| 0 | 0 | -1 |" in printed and "| 0 | 0 | 1 |" in printed
    assert "2 insertions (0 from the log of an earlier run)" in printed
    data = json.loads((out / "sweep.json").read_text())
    assert data["line"] == "B-short" and data["varied"] == ["sleeve_roll_deg"] and len(data["cells"]) == 2
    assert (out / "sweep.md").read_text().startswith("| x offset mm")
    assert (out / "sweep.png").stat().st_size > 10_000

    # An interrupt after the first insertion, in the middle of writing the second: the rerun runs only the
    # second again and writes the same report.
    log = out / "cache" / "insertions.jsonl"
    first, second = log.read_text().splitlines()
    log.write_text(first + "\n" + second[: len(second) // 2])
    assert main(argv) == 0
    assert "2 insertions (1 from the log of an earlier run)" in capsys.readouterr().out
    assert json.loads((out / "sweep.json").read_text()) == data
    assert len(log.read_text().splitlines()) == 3  # the torn line stays, ignored; one entry appended


def test_cli_sweep_errors_name_the_problem(tmp_path, capsys):
    assert main(["sweep", "--model", str(tmp_path / "missing"), "--line", "B"]) == 2
    assert "does not exist" in capsys.readouterr().err
