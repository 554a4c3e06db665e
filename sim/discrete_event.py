"""The discrete-event controller of paper Section 3.1 (Fig. 5): classify the contact state, correct x_d and roll.

The cell's impedance controller tracks ``x_c = x_r + x_d`` at 1 kHz. :class:`DiscreteEventController`
sits above it: it keeps the mean of the last feature window of the sensed wrench (the 5 features and the
window length ``1 / sample_rate_hz`` of the training samples, :class:`sim.contact_state.SlidingWindow`)
and at each discrete event (``rate_hz``) asks any classifier with ``predict(X)`` (``predict_one(x)`` when
present) for the class k ∈ 1..18; the :class:`sim.correction_table.CorrectionTable` maps k to increments of
the line offset x_d (x, z, paper frame) and of the commanded sleeve roll, clamped to
:class:`sim.controller_config.ControllerConfig` limits.

Per event, in order:

- lateral-force deadband: if ``hypot(mean Fx, mean Fz) < deadband_force_N`` nothing is classified and x_d
  is left alone (label ``None``);
- ``roll_source="entrance_moment"`` (default): the roll step is ``−clip(roll_gain_deg_per_Nm · M_e,
  ±roll_step_max_deg)`` with the moment about the sleeve entrance ``M_e = Mx + e · Fz`` (N·m;
  ``e = Observation.entrance_distance_m``), once the tip is ``roll_min_depth_mm`` deep and
  ``|M_e| > roll_moment_deadband_Nm``; not gated by the deadband. While ``|M_e| > hold_moment_Nm`` (at that
  depth) the reference holds (``Command.advance = False``);
- ``roll_source="class"``: the table's roll column of the recognised class, and no hold.

``docs/FINDINGS.md`` records why (roll sign not observable in the class, the deadband, the hold).

State machine (timeline entries record every transition and every change of class)::

    approach ──|F| >= contact_force_N──► contact ──depth > 0──► insert ──event "inserted"──► done
        └───────────────┴──────────────────┴── event jammed / escaped / diverged, or fail() ──► failed
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any, Protocol

import numpy as np

from sim.contact_state import FEATURE_COLUMNS, SlidingWindow
from sim.controller_config import ControllerConfig
from sim.correction_table import CorrectionTable
from sim.episode import Command, Observation
from sim.errors import InvalidParameterError

_FEATURE_INDEX = np.array(FEATURE_COLUMNS, dtype=np.intp)
_FAIL_EVENTS = ("jammed", "escaped", "diverged")


class Classifier(Protocol):
    def predict(self, X: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class Decision:
    """One discrete event.

    Attributes:
        time_s: episode time of the decision, s.
        label: contact class 1..18, or ``None`` inside the force deadband (no correction).
        features: (5,) window mean Fx, Fy, Fz [N], Mx, Mz [N·m] that was classified.
        entrance_moment_Nm: moment about x at the sleeve entrance, ``Mx + e·Fz`` (N·m; NaN if ``e`` unknown).
        line_offset_m: (3,) x_d commanded from now on, paper frame, m.
        sleeve_roll_rad: sleeve roll commanded from now on, rad.
        state: the controller state after the decision.
    """

    time_s: float
    label: int | None
    features: np.ndarray
    entrance_moment_Nm: float
    line_offset_m: np.ndarray
    sleeve_roll_rad: float
    state: str


@dataclass(frozen=True)
class TimelineEvent:
    """A state transition (``kind="state"``), a change of the recognised class (``kind="class"``) or the
    reference starting / ending a hold on the entrance moment (``kind="hold"``, detail ``on: …`` / ``off``)."""

    time_s: float
    kind: str
    detail: str

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


class DiscreteEventController:
    """Recognise the contact class at the discrete-event rate and correct the reference (module docstring).

    Use: ``command = controller.reset(first_observation)``, then per 1 kHz step
    ``command, decision = controller.step(observation)`` and send ``command`` to ``Episode.step``.
    """

    def __init__(
        self, classifier: Classifier, *, table: CorrectionTable | None = None, config: ControllerConfig | None = None
    ) -> None:
        if not hasattr(classifier, "predict"):
            raise InvalidParameterError(
                "classifier",
                f"{type(classifier).__name__} has no predict(X)",
                allowed="any object with predict(X) -> labels",
            )
        self.classifier = classifier
        self.table = table or CorrectionTable.restoring()
        self.config = config or ControllerConfig()
        self._predict_one = getattr(classifier, "predict_one", None)
        self._window = SlidingWindow(self.config.window_steps)
        self.state = "approach"
        self.timeline: list[TimelineEvent] = []
        self.decisions: list[Decision] = []
        self._offset = np.zeros(3)
        self._roll = 0.0
        self._command = Command()
        self._holding = False
        self._steps = 0
        self._events = 0
        self._next_event_step = self.config.event_step(1)
        self._last_label: int | None = None

    def reset(self, observation: Observation) -> Command:
        """Start from the episode's first observation: hold its x_d and its measured sleeve roll."""
        self._window = SlidingWindow(self.config.window_steps)
        self.state = "approach"
        self.timeline = [TimelineEvent(float(observation.time_s), "state", "approach")]
        self.decisions = []
        self._offset = np.array(observation.line_offset_m, dtype=float).copy()
        self._roll = float(observation.sleeve_roll_rad)
        self._holding = False
        self._command = self._make_command()
        self._steps = 0
        self._events = 0
        self._next_event_step = self.config.event_step(1)
        self._last_label = None
        return self.command()

    def command(self) -> Command:
        """The command currently held (x_d and roll from the last decision; the reference advances)."""
        return self._command

    def _make_command(self) -> Command:
        # Built once per change of x_d or roll (a decision), not once per 1 kHz step.
        return Command(
            line_offset_m=(float(self._offset[0]), float(self._offset[1]), float(self._offset[2])),
            sleeve_roll_rad=self._roll,
            advance=not self._holding,
        )

    @property
    def done(self) -> bool:
        return self.state in ("done", "failed")

    def classify(self, features: np.ndarray) -> int:
        """Class of one 5-feature vector through the classifier (``predict_one`` when available)."""
        if self._predict_one is not None:
            return int(self._predict_one(features))
        return int(np.asarray(self.classifier.predict(features[None, :])).reshape(-1)[0])

    def fail(self, time_s: float, reason: str) -> None:
        """End the run as failed (a timeout or an abort decided outside the controller)."""
        if not self.done:
            self._transition(time_s, "failed", reason)

    def step(self, observation: Observation) -> tuple[Command, Decision | None]:
        """Take one control-period observation; return the command for the next step and the decision, if any."""
        if self.done:
            return self.command(), None
        time_s = float(observation.time_s)
        self._window.push(np.asarray(observation.wrench, dtype=float)[_FEATURE_INDEX])
        self._advance_state(observation, time_s)
        if self.done:
            return self.command(), None
        self._steps += 1
        decision = None
        if self._steps >= self._next_event_step:
            self._events += 1
            self._next_event_step = self.config.event_step(self._events + 1)
            if self.state != "approach" and self._window.full:
                decision = self._decide(time_s, observation)
        return self.command(), decision

    def _advance_state(self, observation: Observation, time_s: float) -> None:
        if observation.event == "inserted":
            self._transition(time_s, "done", "inserted")
            return
        if observation.event in _FAIL_EVENTS:
            self._transition(time_s, "failed", observation.event)
            return
        if self.state == "approach":
            fx, fy, fz = np.asarray(observation.wrench, dtype=float)[:3].tolist()
            force = math.sqrt(fx * fx + fy * fy + fz * fz)  # np.linalg.norm's value, without its overhead
            if force >= self.config.contact_force_N or observation.insertion_depth_m > 0.0:
                self._transition(time_s, "contact", f"|F| = {force:.2f} N")
        if self.state == "contact" and observation.insertion_depth_m > 0.0:
            self._transition(time_s, "insert", f"depth {observation.insertion_depth_m * 1000:.1f} mm")

    def _decide(self, time_s: float, obs: Observation) -> Decision:
        features = self._window.mean()
        cfg = self.config
        moment = float(features[3] + obs.entrance_distance_m * features[2])
        label: int | None = None
        droll = 0.0
        if math.hypot(features[0], features[2]) >= cfg.deadband_force_N:
            label = self.classify(features)
            dx, dz, droll = self.table.increment(label)
            limit = cfg.max_offset_mm / 1000.0
            self._offset[0] = float(np.clip(self._offset[0] + dx, -limit, limit))
            self._offset[2] = float(np.clip(self._offset[2] + dz, -limit, limit))
        holding = False
        if cfg.roll_source == "entrance_moment":
            # Not gated by the lateral-force deadband: in the two-point contact before a jam the side forces
            # cancel (|Fx, Fz| well under the deadband) while the couple about the entrance is at its clearest.
            droll = self._entrance_roll_step(moment, obs.insertion_depth_m)
            holding = (
                cfg.hold_moment_Nm > 0.0
                and obs.insertion_depth_m * 1000.0 >= cfg.roll_min_depth_mm
                and abs(moment) > cfg.hold_moment_Nm
            )
        hold_changed = holding != self._holding
        if hold_changed:
            self._holding = holding
            self.timeline.append(
                TimelineEvent(time_s, "hold", f"on: |M_e| = {abs(moment):.3f} N·m" if holding else "off")
            )
        if droll:
            roll_limit = math.radians(cfg.max_roll_deg)
            self._roll = float(np.clip(self._roll + droll, -roll_limit, roll_limit))
        if label is not None or droll or hold_changed:
            self._command = self._make_command()
        if label != self._last_label:
            self.timeline.append(TimelineEvent(time_s, "class", "free" if label is None else str(label)))
            self._last_label = label
        decision = Decision(
            time_s=time_s,
            label=label,
            features=features,
            entrance_moment_Nm=moment,
            line_offset_m=self._offset.copy(),
            sleeve_roll_rad=self._roll,
            state=self.state,
        )
        self.decisions.append(decision)
        return decision

    def _entrance_roll_step(self, moment_Nm: float, depth_m: float) -> float:
        """Roll increment (rad) against the moment about the sleeve entrance (module docstring); 0 when the
        tip is not deep enough, the moment is inside its deadband or unknown (NaN)."""
        cfg = self.config
        if not (depth_m * 1000.0 >= cfg.roll_min_depth_mm and abs(moment_Nm) > cfg.roll_moment_deadband_Nm):
            return 0.0
        step_deg = min(max(cfg.roll_gain_deg_per_Nm * moment_Nm, -cfg.roll_step_max_deg), cfg.roll_step_max_deg)
        return -math.radians(step_deg)

    def _transition(self, time_s: float, state: str, detail: str) -> None:
        self.state = state
        self.timeline.append(TimelineEvent(time_s, "state", f"{state}: {detail}"))


def timeline_dicts(events: Sequence[TimelineEvent]) -> list[dict[str, Any]]:
    """JSON-able form of a timeline."""
    return [e.to_dict() for e in events]
