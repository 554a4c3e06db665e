"""``liveline bench sim``: runs the cell benchmark and prints the documented JSON (no timing asserts)."""

import json

import pytest

from server.cli import main
from sim.catalog import get_line


@pytest.mark.slow
def test_bench_sim_prints_json(capsys, tmp_path):
    # A short sleeve keeps the episode at ~3 s simulated; the benchmark itself defaults to Type A.
    short = get_line("OE-22sq").to_dict() | {"name": "short", "sleeve_length_mm": 25.0}
    path = tmp_path / "short.json"
    path.write_text(json.dumps(short), encoding="utf-8")
    assert main(["bench", "sim", "--repeats", "1", "--line", str(path), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["line"] == "short" and result["events"] == ["inserted"]
    assert result["n_steps"] > 2000 and result["replay_max_qpos_error"] == 0.0
    for key in ("episode_steps_per_s", "real_time_factor", "bare_steps_per_s", "overhead"):
        assert result[key] > 0 or key == "overhead"
    assert set(result["meets_targets"]) == {"real_time_factor", "overhead"}


def test_bench_sim_rejects_bad_repeats(capsys):
    assert main(["bench", "sim", "--repeats", "0"]) == 2
    assert "--repeats" in capsys.readouterr().err
