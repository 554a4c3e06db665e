"""Simulated dual-arm live-line cell (pure: numpy + mujoco).

Public API::

    from sim import Episode, Command, get_line, get_condition
    ep = Episode(get_line("A"), get_condition(1), seed=0)
    obs = ep.reset()
    while not ep.done:
        obs = ep.step(ep.initial_command)      # or Command(line_offset_m=..., sleeve_roll_rad=...)

Frames: paper frame, y = insertion axis (the line moves in −y), x lateral, z up; roll φ about x.
"""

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
