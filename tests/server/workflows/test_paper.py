"""`run_paper` on reduced sizes: every row, figure and file is produced; the table is built from the runs."""

from __future__ import annotations

import json

import pytest

from server.workflows.paper import PaperReport, PaperRow, _agrees, run_paper
from sim.catalog import get_line
from sim.conditions import InitialCondition
from sim.line_type import LineType
from sim.protocol import ProbeProtocol

SHORT_A = LineType.from_dict({**get_line("A").to_dict(), "name": "A-short", "sleeve_length_mm": 40.0})
SHORT_B = LineType.from_dict({**get_line("B").to_dict(), "name": "B-short", "sleeve_length_mm": 30.0})


def test_agreement_rule():
    assert _agrees("i", 0.95) and not _agrees("i", 0.9)
    assert _agrees("iii", 0.9) and not _agrees("iii", 0.8)
    assert _agrees("ii", 0.0) and not _agrees("ii", 0.7)
    assert _agrees("none-A", 0.2) and _agrees("oracle", 1.0) is None


def test_table_says_when_the_simulation_disagrees():
    row = PaperRow(
        experiment="ii",
        label="same LVQ → insert B",
        model="LVQ(A)",
        line="B",
        condition="1",
        n=4,
        successes=4,
        success_rate=1.0,
        mean_insertion_time_s=7.5,
        max_force_N=12.0,
        events={"inserted": 4},
        paper_outcome="fails (Fig. 12)",
        agrees=_agrees("ii", 1.0),
    )
    text = PaperReport(rows=[row], models={}, audit={}).table_text()
    assert "4/4 (100 %)" in text and "fails (Fig. 12)" in text and "| NO |" in text


REDUCED = dict(
    seeds=1,
    workers=2,
    progress=False,
    line_a=SHORT_A,
    line_b=SHORT_B,
    conditions=[InitialCondition(2.0, 0.0, 2.0)],
    protocol=ProbeProtocol(duration_s=5.0, ramp_s=0.2, max_take_s=3.0),
    n_virtual=360,
)


def _without_run_facts(paper_json: str) -> dict:
    """paper.json without what differs between two runs of the same work (timings, the machine's state)."""
    data = json.loads(paper_json)
    data.pop("timings_s", None)
    data["settings"].pop("environment", None)
    return data


@pytest.mark.slow
def test_reduced_paper_run(tmp_path):
    report = run_paper(out_dir=tmp_path, **REDUCED)
    experiments = [r.experiment for r in report.rows]
    assert experiments == ["none-A", "none-B", "i", "ii", "iii", "abl", "oracle"]
    for row in report.rows:
        assert row.n == 1 and row.successes in (0, 1)
        assert sum(row.events.values()) == 1
        assert row.line == ("A-short" if row.experiment in ("none-A", "i") else "B-short")
    assert set(report.models) == {"LVQ(A)", "LVQ(A+fuzzy B)", "LVQ(A+rescaled A)", "LVQ(B oracle)"}
    for path in report.figures.values():
        assert (tmp_path / path.split("/")[-1]).stat().st_size > 1000
    assert {
        "fig8_probe_case",
        "fig8_all_cases",
        "fig11_A_on_A",
        "fig12_A_model_on_B",
        "fig15_fuzzy_on_B",
        "fig14_membership",
    } <= set(report.figures)
    saved = json.loads((tmp_path / "paper.json").read_text())
    assert len(saved["rows"]) == 7 and saved["settings"]["line_a"]["name"] == "A-short"
    assert (tmp_path / "table.md").read_text().count("\n") == 2 + 7
    assert (tmp_path / "data" / "probe_A.npz").exists()

    # Resuming: an interrupt tore the insertion log and lost two probe cases; the rerun records and inserts
    # only what is missing and writes the same report.
    cache = tmp_path / "cache"
    log = cache / "insertions.jsonl"
    lines = log.read_text().splitlines()
    assert len(lines) == 7  # one insertion per row
    log.write_text("\n".join(lines[:3]) + "\n" + lines[3][:40])
    cases = sorted((cache / "probe-cases").glob("*.json"))
    assert len(cases) == 36  # 18 cases of each line
    for manifest in cases[:2]:
        manifest.unlink()
    first = _without_run_facts((tmp_path / "paper.json").read_text())
    run_paper(out_dir=tmp_path, **REDUCED)
    assert _without_run_facts((tmp_path / "paper.json").read_text()) == first
    assert len(log.read_text().splitlines()) == 4 + 4  # the torn line stays (ignored); four appended
    assert len(list((cache / "probe-cases").glob("*.json"))) == 36
    # With everything cached nothing is recorded or inserted again.
    before = {p.name: p.stat().st_mtime_ns for p in (cache / "probe-cases").iterdir()}
    run_paper(out_dir=tmp_path, **REDUCED)
    assert {p.name: p.stat().st_mtime_ns for p in (cache / "probe-cases").iterdir()} == before
    assert len(log.read_text().splitlines()) == 8
    assert _without_run_facts((tmp_path / "paper.json").read_text()) == first
