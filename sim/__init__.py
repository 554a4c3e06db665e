"""Simulated dual-arm live-line cell (pure: numpy + mujoco).

Public API::

    from sim import Episode, Command, get_line, get_condition
    ep = Episode(get_line("A"), get_condition(1), seed=0)
    obs = ep.reset()
    while not ep.done:
        obs = ep.step(ep.initial_command)      # or Command(line_offset_m=..., sleeve_roll_rad=...)

Frames: paper frame, y = insertion axis (the line moves in −y), x lateral, z up; roll φ about x.

The names load on first use, so that ``import sim.contact_state`` (the numpy-only contact-state kernel that
:mod:`learning` shares) does not load MuJoCo.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from sim.catalog import builtin_lines, get_line
    from sim.cell import CellConfig, build_cell
    from sim.conditions import PAPER_CONDITIONS, InitialCondition, get_condition
    from sim.episode import EVENTS, Command, Episode, Observation
    from sim.errors import InvalidParameterError, SimError
    from sim.ft_sensor import FTSensorConfig
    from sim.impedance import ImpedanceGains
    from sim.line_model import young_modulus_pa
    from sim.line_type import LineType
    from sim.pacing import RealtimePacer

_MODULE_OF = {
    "builtin_lines": "sim.catalog",
    "get_line": "sim.catalog",
    "CellConfig": "sim.cell",
    "build_cell": "sim.cell",
    "PAPER_CONDITIONS": "sim.conditions",
    "InitialCondition": "sim.conditions",
    "get_condition": "sim.conditions",
    "EVENTS": "sim.episode",
    "Command": "sim.episode",
    "Episode": "sim.episode",
    "Observation": "sim.episode",
    "InvalidParameterError": "sim.errors",
    "SimError": "sim.errors",
    "FTSensorConfig": "sim.ft_sensor",
    "ImpedanceGains": "sim.impedance",
    "young_modulus_pa": "sim.line_model",
    "LineType": "sim.line_type",
    "RealtimePacer": "sim.pacing",
}

__all__ = [
    "EVENTS",
    "PAPER_CONDITIONS",
    "CellConfig",
    "Command",
    "Episode",
    "FTSensorConfig",
    "ImpedanceGains",
    "InitialCondition",
    "InvalidParameterError",
    "LineType",
    "Observation",
    "RealtimePacer",
    "SimError",
    "build_cell",
    "builtin_lines",
    "get_condition",
    "get_line",
    "young_modulus_pa",
]


def __getattr__(name: str) -> Any:
    module = _MODULE_OF.get(name)
    if module is None:
        raise AttributeError(f"module 'sim' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_MODULE_OF))
