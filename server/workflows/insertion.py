"""One autonomous insertion: the cell stepped at 1 kHz under the discrete-event controller.

The controller (``sim.discrete_event``) recognises the contact state with the given model and corrects
the line-arm offset x_d and the sleeve roll; the run ends when the episode reports an event (``inserted``
is success; ``jammed``, ``escaped``, ``diverged`` are failures), on ``stop()``, or at ``max_time_s``.
"""

from __future__ import annotations

import inspect
import math
import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np

from sim.conditions import InitialCondition
from sim.controller_config import ControllerConfig
from sim.correction_table import CorrectionTable
from sim.discrete_event import Classifier, Decision, DiscreteEventController, timeline_dicts
from sim.episode import Command, Episode, Observation
from sim.line_type import LineType

#: The discrete-event controller's defaults and the restoring table's steps, as sim defines them (the CLI's
#: option defaults and the paper's steps read them here rather than repeating the numbers).
CONTROLLER_DEFAULTS: dict[str, Any] = {f.name: f.default for f in fields(ControllerConfig)}
STEP_DEFAULTS: dict[str, float] = {
    name: parameter.default
    for name, parameter in inspect.signature(CorrectionTable.restoring).parameters.items()
    if parameter.kind is inspect.Parameter.KEYWORD_ONLY
}
#: Time allowed per sleeve length at the nominal 0.01 m/s: the reference alone needs 1×.
TIME_BUDGET_FACTOR = 2.5
NOMINAL_SPEED_M_S = 0.01
#: Extra seconds for the approach and settling before the tip enters.
TIME_BUDGET_EXTRA_S = 3.0
#: Columns of an insertion trace, one row per kept 1 kHz step: time s, tip position (3,) m, insertion depth m,
#: wrench (6,) N and N·m, line offset x_d (3,) m, sleeve roll rad, last class (0 = none), moment about the
#: sleeve entrance N·m, and whether the reference was held (1.0) on that step.
TRACE_COLUMNS = (
    "time_s",
    "tip_pos_m",
    "insertion_depth_m",
    "wrench",
    "line_offset_m",
    "sleeve_roll_rad",
    "label",
    "entrance_moment_Nm",
    "holding",
)


@dataclass(frozen=True)
class InsertionResult:
    """Outcome of one insertion.

    Attributes:
        success: the tip reached the sleeve end (event ``inserted``).
        event: the terminal event (``inserted``, ``jammed``, ``escaped``, ``diverged``, ``timeout``, ``stopped``).
        insertion_time_s: episode time at the end of the run, s (time to insert on success).
        final_depth_m: insertion depth of the tip at the end, m.
        max_force_N: largest sensed |F| (norm of Fx, Fy, Fz) during the run, N.
        timeline: state transitions and class changes, as dicts ``{time_s, kind, detail}``.
        decisions: per discrete event ``{time_s, label, line_offset_m, sleeve_roll_rad}`` (label None = deadband).
        trace: arrays sampled every ``trace_every`` steps, one per :data:`TRACE_COLUMNS` name.
        sleeve_length_m: length of the sleeve (for plots of tip vs sleeve end), m.
    """

    success: bool
    event: str
    insertion_time_s: float
    final_depth_m: float
    max_force_N: float
    timeline: list[dict[str, Any]]
    decisions: list[dict[str, Any]]
    trace: dict[str, np.ndarray] = field(default_factory=dict)
    sleeve_length_m: float = 0.0

    def summary(self) -> dict[str, Any]:
        """JSON-able result without the trace."""
        labels = [d["label"] for d in self.decisions if d["label"] is not None]
        return {
            "success": self.success,
            "event": self.event,
            "insertion_time_s": self.insertion_time_s,
            "final_depth_m": self.final_depth_m,
            "max_force_N": self.max_force_N,
            "sleeve_length_m": self.sleeve_length_m,
            "n_decisions": len(self.decisions),
            "class_counts": {str(k): labels.count(k) for k in sorted(set(labels))},
            "timeline": self.timeline,
        }

    def record(self, *, seed: int, with_trace: bool) -> dict[str, Any]:
        """:meth:`summary` plus the episode ``seed``; ``with_trace`` adds ``decisions`` and ``trace``."""
        out = self.summary()
        out["seed"] = int(seed)
        if with_trace:
            out["decisions"] = self.decisions
            out["trace"] = self.trace
        return out


#: A table that corrects nothing: the controller still classifies (its timeline shows the classes), the sleeve
#: stays at the condition's roll and x_d at 0 — the straight push that measures whether corrections are needed.
NO_CORRECTION = CorrectionTable(rows=((0.0, 0.0, 0.0),) * 18)


def straight_push_config(config: ControllerConfig) -> ControllerConfig:
    """``config`` with the roll taken from the table, so that with :data:`NO_CORRECTION` nothing is corrected
    (the default roll source, the moment about the entrance, does not read the table)."""
    return replace(config, roll_source="class")


def default_max_time_s(line: LineType) -> float:
    """Time budget of one insertion of ``line``, s."""
    return TIME_BUDGET_FACTOR * line.sleeve_length_m / NOMINAL_SPEED_M_S + TIME_BUDGET_EXTRA_S


class _Run:
    """One model's insertion in progress: its controller, the command it sends next and what its result keeps.

    Fed one observation per 1 kHz step (:meth:`observe`); :meth:`result` once it has ended.
    """

    def __init__(
        self,
        model: Classifier,
        first: Observation,
        *,
        table: CorrectionTable | None,
        config: ControllerConfig | None,
        budget_s: float,
        trace_every: int,
    ) -> None:
        self.controller = DiscreteEventController(model, table=table, config=config)
        self.command = self.controller.reset(first)
        self.budget_s = budget_s
        self.trace_every = trace_every
        self.trace: dict[str, list[Any]] = {k: [] for k in TRACE_COLUMNS} if trace_every > 0 else {}
        self.max_force = 0.0
        self.label = 0
        self.steps = 0
        self.event = "timeout"
        self.start_time = float(first.time_s)
        self.last = first

    def observe(self, obs: Observation, force_N: float) -> Decision | None:
        """Take the observation of the step that :attr:`command` drove (``force_N`` its sensed |F|, N)."""
        command, decision = self.controller.step(obs)
        self.command, self.last = command, obs
        self.steps += 1
        if decision is not None and decision.label is not None:
            self.label = decision.label
        if self.max_force < force_N < math.inf:  # NaN and ±inf compare False
            self.max_force = force_N
        if self.trace and self.steps % self.trace_every == 0:
            moment = obs.wrench[3] + obs.entrance_distance_m * obs.wrench[2]
            for key, value in zip(
                TRACE_COLUMNS,
                (
                    obs.time_s,
                    obs.tip_pos_m,
                    obs.insertion_depth_m,
                    obs.wrench,
                    obs.line_offset_m,
                    obs.sleeve_roll_rad,
                    self.label,
                    moment,
                    not command.advance,
                ),
                strict=True,
            ):
                self.trace[key].append(np.array(value, dtype=float, copy=True))
        return decision

    def ended(self) -> bool:
        """Whether the last observation ended the run: an episode event or the controller's own end."""
        if self.last.event is not None or self.controller.done:
            self.event = self.last.event or self.controller.state
            return True
        return False

    def out_of_time(self) -> bool:
        """Whether the time budget is spent (then the run has failed)."""
        time_s = self.last.time_s
        if time_s - self.start_time >= self.budget_s:
            self.controller.fail(time_s, f"no insertion within {self.budget_s:.1f} s")
            return True
        return False

    def stop(self) -> None:
        self.event = "stopped"
        self.controller.fail(self.last.time_s, "stopped by the user")

    def result(self) -> InsertionResult:
        obs = self.last
        decisions = [
            {
                "time_s": d.time_s,
                "label": d.label,
                "line_offset_m": d.line_offset_m.tolist(),
                "sleeve_roll_rad": d.sleeve_roll_rad,
            }
            for d in self.controller.decisions
        ]
        return InsertionResult(
            success=self.event == "inserted",
            event=self.event,
            insertion_time_s=float(obs.time_s - self.start_time),
            final_depth_m=float(obs.insertion_depth_m),
            max_force_N=self.max_force,
            timeline=timeline_dicts(self.controller.timeline),
            decisions=decisions,
            trace={k: np.asarray(v) for k, v in self.trace.items()},
            sleeve_length_m=float(obs.sleeve_length_m),
        )


def run_insertion(
    model: Classifier,
    line: LineType,
    condition: InitialCondition,
    *,
    seed: int = 0,
    on_tick: Callable[[Observation, Decision | None], None] | None = None,
    stop: Callable[[], bool] | None = None,
    episode: Episode | None = None,
    table: CorrectionTable | None = None,
    config: ControllerConfig | None = None,
    max_time_s: float | None = None,
    trace_every: int = 1,
) -> InsertionResult:
    """Insert ``line`` from ``condition`` with the contact states recognised by ``model`` (any ``predict``).

    ``on_tick(observation, decision)`` runs after every 1 kHz step; ``decision`` is a
    :class:`sim.discrete_event.Decision` on discrete-event steps (attributes ``label`` — class 1..18 or
    None in the force deadband —, ``line_offset_m`` (3,) m, ``sleeve_roll_rad``, ``features``, ``time_s``)
    and None otherwise. ``episode`` reuses a viewer's episode (reset here with ``line, condition, seed``).
    ``trace_every`` > 0 keeps every n-th step in ``trace``; 0 keeps no trace.
    """
    if episode is None:
        episode = Episode(line, condition, seed=seed)
    first = episode.reset(line, condition, seed=seed)
    budget = default_max_time_s(line) if max_time_s is None else float(max_time_s)
    run = _Run(model, first, table=table, config=config, budget_s=budget, trace_every=trace_every)
    while True:
        obs = episode.step(run.command)
        decision = run.observe(obs, episode.sensed_force_N)
        if on_tick is not None:
            on_tick(obs, decision)
        if run.ended():
            break
        if stop is not None and stop():
            run.stop()
            break
        if run.out_of_time():
            break
    return run.result()


def run_insertions(
    models: Sequence[Classifier],
    line: LineType,
    condition: InitialCondition,
    *,
    seed: int = 0,
    episode: Episode | None = None,
    table: CorrectionTable | None = None,
    config: ControllerConfig | None = None,
    max_time_s: float | None = None,
    trace_every: int = 1,
) -> list[InsertionResult]:
    """:func:`run_insertion` of each model from one start, equal to the last bit to running them one by one.

    The models' runs share one episode for as long as they send the same commands (they see the same
    observations until then: from the same start, the physics depends only on the commands); where their
    commands part, the episode is snapshotted and each group goes on from that state in turn
    (:meth:`sim.episode.Episode.snapshot`). So the approach and every stretch where the models agree are
    simulated once. Results in the order of ``models``.
    """
    if episode is None:
        episode = Episode(line, condition, seed=seed)
    first = episode.reset(line, condition, seed=seed)
    budget = default_max_time_s(line) if max_time_s is None else float(max_time_s)
    runs = [
        _Run(model, first, table=table, config=config, budget_s=budget, trace_every=trace_every) for model in models
    ]
    _run_together(episode, runs)
    return [run.result() for run in runs]


def _command_key(command: Command) -> bytes:
    """The command's exact bits (so that 0.0 and −0.0, equal as floats, still count as two commands)."""
    x, y, z = command.line_offset_m
    return struct.pack("<4d?", x, y, z, command.sleeve_roll_rad, command.advance)


def _run_together(episode: Episode, runs: list[_Run]) -> None:
    """Step ``runs`` (all at the episode's current state) until each has ended, forking where commands part."""
    while runs:
        groups: dict[bytes, list[_Run]] = {}
        for run in runs:
            groups.setdefault(_command_key(run.command), []).append(run)
        if len(groups) > 1:
            fork = episode.snapshot()
            for i, group in enumerate(groups.values()):
                if i:
                    episode.restore(fork)
                _run_together(episode, group)
            return
        obs = episode.step(runs[0].command)
        force = episode.sensed_force_N
        for run in runs:
            run.observe(obs, force)
        runs = [run for run in runs if not (run.ended() or run.out_of_time())]


def insertion_task(
    *,
    model_npz: bytes,
    model_manifest: str,
    line: dict[str, Any],
    condition: dict[str, Any],
    seed: int,
    config: dict[str, Any] | None = None,
    table: dict[str, Any] | None = None,
    trace_every: int = 0,
) -> dict[str, Any]:
    """One insertion from plain data: :func:`insertions_from_one_start` with one model."""
    (record,) = insertions_from_one_start(
        models=[(model_npz, model_manifest)],
        line=line,
        condition=condition,
        seed=seed,
        config=config,
        table=table,
        trace_every=trace_every,
    )
    return record


def insertions_from_one_start(
    *,
    models: Sequence[tuple[bytes, str]],
    line: dict[str, Any],
    condition: dict[str, Any],
    seed: int,
    config: dict[str, Any] | None = None,
    table: dict[str, Any] | None = None,
    trace_every: int = 0,
) -> list[dict[str, Any]]:
    """The one insertion runner of every fan-out (CLI process pool, Dask worker, job thread).

    Rebuilds each model (``.npz`` bytes + JSON manifest, loaded without pickle), the line (``LineType``
    dict) and the condition (``InitialCondition`` dict) from plain data, and runs one headless insertion per
    model with episode ``seed``, through :func:`run_insertions`: one settle, and the steps where the models send
    the same commands simulated once. ``config`` /
    ``table`` are :class:`ControllerConfig` / :class:`CorrectionTable` dicts (None: defaults). Returns
    :meth:`InsertionResult.record` per model, in order: the summary and ``seed``, plus ``decisions`` and
    ``trace`` when ``trace_every`` > 0. Raises the cores' parameter errors for bad dicts.
    """
    from learning.model_file import load_model_bytes

    line_type = LineType.from_dict(line)
    start = InitialCondition.from_dict(condition)
    controller = None if config is None else ControllerConfig.from_dict(config)
    corrections = None if table is None else CorrectionTable.from_dict(table)
    loaded = [load_model_bytes(npz, manifest)[0] for npz, manifest in models]
    results = run_insertions(
        loaded, line_type, start, seed=int(seed), config=controller, table=corrections, trace_every=trace_every
    )
    return [result.record(seed=seed, with_trace=trace_every > 0) for result in results]
