"""``liveline bench sim``: runs the cell benchmark in its own process and prints the documented JSON.

No timing asserts: the JSON's shape and the invariants of the measurement (same steps replayed exactly).
"""

import json
import sys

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
