"""``liveline bench sim``: runs the cell benchmark in its own process and prints the documented JSON.

No timing asserts: the JSON's shape and the invariants of the measurement (same steps replayed exactly).
"""

import json
import sys
from dataclasses import replace

import pytest

from server.cli import main
from server.cli.bench import run_benchmark
from sim.catalog import get_line


@pytest.mark.slow
def test_bench_sim_prints_json(capsys, tmp_path, monkeypatch):
    # A short sleeve keeps the episode at ~3 s simulated; the benchmark itself defaults to Type A.
    short = get_line("OE-22sq").to_dict() | {"name": "short", "sleeve_length_mm": 25.0}
    (tmp_path / "short.json").write_text(json.dumps(short), encoding="utf-8")
    monkeypatch.chdir(tmp_path)  # the line file is named relative to the caller's directory
    path_before = list(sys.path)
    assert main(["bench", "sim", "--repeats", "1", "--line", "short.json", "--json"]) == 0
    assert sys.path == path_before, "the benchmark runs in its own process, this one's path is untouched"
    result = json.loads(capsys.readouterr().out)
    assert result["line"] == "short" and result["events"] == ["inserted"]
    assert result["n_steps"] > 2000 and result["replay_max_qpos_error"] == 0.0
    for key in ("episode_steps_per_s", "real_time_factor", "bare_steps_per_s", "overhead"):
        assert result[key] > 0 or key == "overhead"
    assert set(result["meets_targets"]) == {"real_time_factor", "overhead"}


def test_bench_sim_rejects_bad_repeats(capsys):
    assert main(["bench", "sim", "--repeats", "0"]) == 2
    assert "--repeats" in capsys.readouterr().err


def test_a_benchmark_missing_from_the_checkout_is_an_error(capsys):
    assert run_benchmark("bench_nothing", []) == 2
    assert "benchmarks/bench_nothing.py not found" in capsys.readouterr().err


@pytest.mark.parametrize("content", [None, b"\x89PNG\r\n\x1a\n\x00\x00"])
def test_a_bad_line_is_one_error_line_before_any_child_runs(capsys, tmp_path, monkeypatch, content):
    def no_child(*args, **kwargs):
        raise AssertionError("the benchmark's process must not start for a bad --line")

    monkeypatch.setattr("server.cli.bench.subprocess.run", no_child)
    line = "nope"
    if content is not None:
        line = str(tmp_path / "png.json")
        (tmp_path / "png.json").write_bytes(content)
    assert main(["bench", "sim", "--repeats", "1", "--line", line]) == 2
    err = capsys.readouterr().err
    assert err.startswith("liveline bench: error:") and len(err.strip().splitlines()) == 1


def test_an_episode_that_ends_before_its_first_step_is_reported_not_divided_by(monkeypatch, capsys):
    from benchmarks import bench_sim

    record = bench_sim._record

    def ended_at_once(ep):
        state, ctrls, _, qpos = record(ep)
        ep.last_event = "escaped"  # what a heavy, soft line does during the settling hold
        return state, ctrls[:0], 0, qpos

    # A short sleeve keeps the one recorded episode brief; the benchmark then sees it as zero steps long.
    monkeypatch.setattr(bench_sim, "_record", ended_at_once)
    monkeypatch.setattr(bench_sim, "get_line", lambda name: replace(get_line("OE-22sq"), sleeve_length_mm=25.0))
    assert bench_sim.main(["--repeats", "1", "--line", "x"]) == 2
    err = capsys.readouterr().err
    assert "line:" in err and "(escaped)" in err and "settling hold" in err and "Traceback" not in err


def test_a_line_the_cell_cannot_hold_is_refused_before_any_child_runs(capsys, tmp_path, monkeypatch):
    def no_child(*args, **kwargs):
        raise AssertionError("the benchmark's process must not start for a line the cell cannot build")

    monkeypatch.setattr("server.cli.bench.subprocess.run", no_child)
    heavy_soft = get_line("A").to_dict() | {"name": "thick_soft", "outer_diameter_mm": 40.0}
    heavy_soft |= {"bending_stiffness_Nm2": 0.05, "linear_density_kg_m": 5.0, "sleeve_length_mm": 80.0}
    (tmp_path / "thick_soft.json").write_text(json.dumps(heavy_soft), encoding="utf-8")
    assert main(["bench", "sim", "--repeats", "1", "--line", str(tmp_path / "thick_soft.json")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("liveline bench: error:") and "sags" in err
