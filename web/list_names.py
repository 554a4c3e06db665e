"""Human names of the stored rows the studio lists: what, which line, when, how well — the id last.

Names come from stored strings (model names, line names), so each label is plain text for a dropdown
option (viser shows options as text, not markup); anything shown in markdown goes through
:func:`web.text.as_text`.
"""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sim.conditions import PAPER_CONDITIONS, InitialCondition


def _when(created_at: datetime | None) -> str:
    return created_at.strftime("%m-%d %H:%M:%S") if created_at is not None else "?"


def condition_name(condition: dict[str, Any]) -> str:
    """``"cond 2"`` for a paper condition, else ``"x 1 z 0 roll 2"`` (mm, mm, °)."""
    try:
        parsed = InitialCondition.from_dict(condition)
    except Exception:  # an unreadable stored condition still gets a label
        return "cond ?"
    for number, paper in PAPER_CONDITIONS.items():
        if paper == parsed:
            return f"cond {number}"
    return f"x {parsed.x_offset_mm:g} z {parsed.z_offset_mm:g} roll {parsed.sleeve_roll_deg:g}"


def model_label(row: Any) -> str:
    """``"pilot A · val 91.2% · 12-15 16:40:02 · mdl_…"`` for a ModelRow."""
    accuracy = row.accuracy if row.accuracy is not None else (row.metrics or {}).get("accuracy")
    score = f"val {float(accuracy):.1%}" if accuracy is not None else "val ?"
    return f"{row.name} · {score} · {_when(row.created_at)} · {row.id}"


def run_label(row: Any) -> str:
    """``"run 12-15 16:41:10 · line A · cond 1 · INSERTED 4.02 s · run_…"`` for a Run."""
    outcome = row.status if row.success is None else ("INSERTED" if row.success else (row.event or "failed").upper())
    if row.insertion_time_s is not None:
        outcome += f" {row.insertion_time_s:.2f} s"
    return (
        f"run {_when(row.created_at)} · line {row.line_name} · {condition_name(row.condition)} · {outcome} · {row.id}"
    )


def recording_label(row: Any) -> str:
    """``"recording 12-15 16:39:00 · line A · case 7 · human · rec_…"`` for a Recording."""
    return f"recording {_when(row.created_at)} · line {row.line_name} · case {row.case} · {row.operator} · {row.id}"


def dataset_label(row: Any) -> str:
    """``"pilot · line A · 5400 samples (5400 measured) · ds_…"`` for a DatasetRow."""
    return (
        f"{row.name} · line {row.line_name} · {row.n_samples} samples ({row.n_measured} measured) · "
        f"{_when(row.created_at)} · {row.id}"
    )
