"""The discrete-event controller of paper Section 3.1 (Fig. 5): classify the contact state, correct x_d and roll.

The continuous loop (the cell's impedance controller at 1 kHz) tracks ``x_c = x_r + x_d``. This controller
sits above it: it averages the sensed wrench over a feature window (the same 5 features and window as
the training samples: Fx, Fy, Fz, Mx, Mz, window mean over ``1/sample_rate_hz``), and at each discrete
event (``rate_hz``) asks any classifier with ``predict(X)`` (``predict_one(x)`` is used when present)
for the contact state k ∈ 1..18. The correction table maps k to an increment of the line-arm offset x_d
(x and z, paper frame) and of the commanded sleeve roll; offsets and roll are clamped to stated limits.

Plain correction (``CorrectionTable.restoring``): class k means "the contact looks like the line centre
pushed (Dx, Dz) against a sleeve rolled Dφ" (that is how the probe labelled it), so the controller moves
the other way::

    Δx_d = −Dx · step_x_mm,   Δz_d = −Dz · step_z_mm,   Δroll = −Dφ · step_roll_deg

``CorrectionTable.from_confusion`` takes the same rule in expectation over the classifier's validation
confusion: where the classifier mixes up the roll sign of a class (the roll is weakly observable in the
wrench while the line is pushed in z) that class's roll step shrinks to the net evidence, instead of
rolling the sleeve the wrong way at full speed.

Roll source. The sign of the sleeve roll is not observable in the class (a sleeve rolled +φ and a line
pushed +z press the tip against the same wall with the same wrench; measured on the probe data, see the
README), so by default (``roll_source="entrance_moment"``) the roll step comes from the moment about the
sleeve entrance instead of the class's Dφ. The sensed moment is about the clamp; moved to the entrance
plane, ``e = Observation.entrance_distance_m`` ahead along the line (known from the arms' kinematics, as
the paper assumes the tip position known), it is::

    M_e = Mx + e · Fz        (window means, sensor frame; N·m)

A contact at the entrance (a line offset in x or z meeting the mouth) has no moment about it; a line
entering a rolled bore presses its tip against the wall the bore turns towards, at a lever that grows
with depth, and in the two-point contact that precedes a jam the couple keeps that sign. So, once the tip
is ``roll_min_depth_mm`` inside and ``|M_e|`` exceeds ``roll_moment_deadband_Nm``, the roll is turned
against the moment in proportion to it::

    Δroll = −clip(roll_gain_deg_per_Nm · M_e, ±roll_step_max_deg)

while x_d still follows the class (the table's x and z columns). This roll step is not gated by the
lateral-force deadband below: in the two-point contact the side forces cancel while the couple is
clearest. And while ``|M_e|`` exceeds ``hold_moment_Nm`` (tip that deep) the reference holds — the line is
not pushed on — so that the roll can relieve the couple before the wedge becomes a jam (a stiff line
jams within ~0.1 s of the two-point contact at the insertion speed, faster than 15 Hz corrections).
``roll_source="class"`` is the paper's literal rule: the table's roll column of the recognised class,
and no hold.

Before a window is classified, a lateral-force deadband applies: if the window's lateral force (norm of
the mean Fx and Fz) is below ``deadband_force_N``, the line slides freely along the bore and nothing is
corrected. The 18 classes have no "free" state: every class asks for a roll step, so without the
deadband a line sliding freely (axial friction Fy only) keeps being "corrected" and the roll drifts
until the line wedges — measured, not assumed: on Type A, condition 2, the roll ran from +4° to −5° and
jammed with a deadband on |F| that included the axial friction.

State machine (timeline entries record every transition and every change of class)::

    approach ──|F| >= contact_force_N──► contact ──depth > 0──► insert ──event "inserted"──► done
        └───────────────┴──────────────────┴── event jammed / escaped / diverged, or fail() ──► failed
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any, Protocol

import numpy as np

from sim.episode import Command, Observation
from sim.errors import InvalidParameterError
from sim.protocol import CASE_SIGNS, N_CASES

#: Wrench columns of the 5 features (Fx, Fy, Fz, Mx, Mz) — My is left out (paper Section 3.3).
FEATURE_COLUMNS = (0, 1, 2, 3, 5)
_FEATURE_INDEX = np.array(FEATURE_COLUMNS, dtype=np.intp)
_FAIL_EVENTS = ("jammed", "escaped", "diverged")


class Classifier(Protocol):
    def predict(self, X: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class CorrectionTable:
    """Class → increment (Δx_d mm, Δz_d mm, Δroll deg) applied at one discrete event.

    ``rows[k - 1]`` is the increment of class k; 18 rows, paper frame, x lateral, z vertical, roll about x.
    """

    rows: tuple[tuple[float, float, float], ...]

    def __post_init__(self) -> None:
        rows = tuple(tuple(float(v) for v in row) for row in self.rows)
        if len(rows) != N_CASES or any(len(r) != 3 for r in rows):
            raise InvalidParameterError(
                "rows", f"need {N_CASES} rows of (dx_mm, dz_mm, droll_deg)", allowed="18 × 3 finite numbers"
            )
        if not all(math.isfinite(v) and abs(v) <= 5.0 for r in rows for v in r):
            raise InvalidParameterError(
                "rows", "an increment is not finite or exceeds 5 mm / 5° per event", allowed="finite, |value| <= 5"
            )
        object.__setattr__(self, "rows", rows)

    @classmethod
    def restoring(
        cls, *, step_x_mm: float = 0.5, step_z_mm: float = 0.3, step_roll_deg: float = 0.1
    ) -> CorrectionTable:
        """The default table: move opposite to the recognised state (module docstring).

        Default steps: x 0.5 mm (a 4 mm lateral offset has to be taken out while the tip crosses the mouth's
        lead-in), z 0.3 mm (in a rolled bore larger z steps swing the tip from wall to wall), roll 0.1°
        (the class rule only). Chosen on seeds 0–29 of the paper's conditions, checked on seeds 30–59.
        """
        steps = np.array([step_x_mm, step_z_mm, step_roll_deg], dtype=float)
        return cls(rows=tuple(tuple(row) for row in (-CASE_SIGNS * steps).tolist()))

    @classmethod
    def from_confusion(
        cls, confusion: np.ndarray, *, step_x_mm: float = 0.5, step_z_mm: float = 0.3, step_roll_deg: float = 0.1
    ) -> CorrectionTable:
        """The restoring correction in expectation over what the classifier confuses.

        ``confusion`` is an (18, 18) count matrix, rows = true class, columns = predicted (a validation
        confusion of the classifier). Row k of the table is ``−steps ⊙ Σ_j P(true j | predicted k)·signs(j)``
        with ``P(true j | predicted k) = C[j, k] / Σ_i C[i, k]``: an axis the classifier gets right for
        class k keeps its full step, an axis it confuses (the sleeve-roll sign, typically) is corrected
        only by the net evidence. A class never predicted keeps its plain restoring row.
        """
        counts = np.asarray(confusion, dtype=float)
        if counts.shape != (N_CASES, N_CASES) or not np.all(np.isfinite(counts)) or np.any(counts < 0):
            raise InvalidParameterError(
                "confusion",
                f"needs an (18, 18) matrix of counts, got {counts.shape}",
                allowed="finite counts >= 0, rows = true class",
            )
        steps = np.array([step_x_mm, step_z_mm, step_roll_deg], dtype=float)
        signs = CASE_SIGNS.astype(float)
        totals = counts.sum(axis=0)
        expected = np.where(totals[:, None] > 0, counts.T @ signs / np.maximum(totals, 1e-12)[:, None], signs)
        return cls(rows=tuple(tuple(row) for row in (-expected * steps).tolist()))

    def increment(self, label: int) -> tuple[float, float, float]:
        """(Δx_d m, Δz_d m, Δroll rad) of class ``label``."""
        if isinstance(label, bool) or not isinstance(label, (int, np.integer)) or not 1 <= label <= N_CASES:
            raise InvalidParameterError("label", f"{label!r} is not a contact class", allowed="integers 1..18")
        dx_mm, dz_mm, droll_deg = self.rows[int(label) - 1]
        return dx_mm / 1000.0, dz_mm / 1000.0, math.radians(droll_deg)

    def to_dict(self) -> dict[str, Any]:
        return {"rows": [list(r) for r in self.rows]}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> CorrectionTable:
        if not isinstance(data, Mapping) or set(data) != {"rows"}:
            raise InvalidParameterError(
                "correction_table",
                "must be an object with exactly the key 'rows'",
                allowed='{"rows": 18 × [dx_mm, dz_mm, droll_deg]}',
            )
        return cls(rows=tuple(tuple(r) for r in data["rows"]))


#: Ranges of :class:`ControllerConfig` fields: (low, high), inclusive.
CONFIG_RANGES: dict[str, tuple[float, float]] = {
    "rate_hz": (0.5, 500.0),
    "sample_rate_hz": (1.0, 500.0),
    "stream_rate_hz": (100.0, 10000.0),
    "contact_force_N": (0.0, 200.0),
    "deadband_force_N": (0.0, 200.0),
    "max_offset_mm": (0.0, 20.0),
    "max_roll_deg": (0.0, 20.0),
    "roll_gain_deg_per_Nm": (0.0, 100.0),
    "roll_step_max_deg": (0.0, 5.0),
    "roll_moment_deadband_Nm": (0.0, 10.0),
    "roll_min_depth_mm": (0.0, 1000.0),
    "hold_moment_Nm": (0.0, 10.0),
}
#: Where the roll step comes from (module docstring).
ROLL_SOURCES = ("entrance_moment", "class")


@dataclass(frozen=True)
class ControllerConfig:
    """Parameters of the discrete-event controller.

    Attributes:
        rate_hz: discrete events per second (default 15: one decision per feature window, as trained).
        sample_rate_hz: feature window length is ``1 / sample_rate_hz`` s — must match the training data.
        stream_rate_hz: control rate of the observations, Hz.
        contact_force_N: |F| that declares contact (approach → contact), N.
        deadband_force_N: below this window lateral force sqrt(Fx² + Fz²) nothing is corrected, N.
        max_offset_mm: clamp of |x_d| per axis (x, z), mm.
        max_roll_deg: clamp of |commanded sleeve roll|, degrees.
        roll_source: ``"entrance_moment"`` (roll from the moment about the sleeve entrance) or ``"class"``
            (the correction table's roll column, the paper's rule); see the module docstring.
        roll_gain_deg_per_Nm: roll step per unit moment about the entrance, degrees per N·m.
        roll_step_max_deg: largest roll step of one event from the entrance moment, degrees.
        roll_moment_deadband_Nm: below this |moment about the entrance| the roll is left alone, N·m.
        roll_min_depth_mm: the entrance moment steers the roll only once the tip is this deep, mm.
        hold_moment_Nm: the reference holds while |moment about the entrance| exceeds this, N·m (0: never).
    """

    rate_hz: float = 15.0
    sample_rate_hz: float = 15.0
    stream_rate_hz: float = 1000.0
    contact_force_N: float = 0.5
    deadband_force_N: float = 0.6
    max_offset_mm: float = 6.0
    max_roll_deg: float = 8.0
    roll_source: str = "entrance_moment"
    roll_gain_deg_per_Nm: float = 4.0
    roll_step_max_deg: float = 0.45
    roll_moment_deadband_Nm: float = 0.01
    roll_min_depth_mm: float = 4.0
    hold_moment_Nm: float = 0.03

    def __post_init__(self) -> None:
        for name, (low, high) in CONFIG_RANGES.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not low <= value <= high:
                raise InvalidParameterError(name, f"{value!r} is out of range", allowed=f"[{low:g}, {high:g}]")
            object.__setattr__(self, name, float(value))
        if self.roll_source not in ROLL_SOURCES:
            raise InvalidParameterError(
                "roll_source", f"{self.roll_source!r} is not a roll source", allowed=", ".join(ROLL_SOURCES)
            )

    @property
    def window_steps(self) -> int:
        return max(1, int(self.stream_rate_hz // self.sample_rate_hz))

    def event_step(self, k: int) -> int:
        """Step count of the k-th discrete event, ``floor(k · stream_rate_hz / rate_hz)`` (k >= 1): at equal
        rates the events fall exactly on the feature-window boundaries of the training data."""
        return max(k, int(math.floor(k * self.stream_rate_hz / self.rate_hz + 1e-9)))

    def to_dict(self) -> dict[str, float]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ControllerConfig:
        names = set(cls.__dataclass_fields__)
        unknown = sorted(set(data) - names)
        if unknown:
            raise InvalidParameterError(unknown[0], "is not a controller parameter", allowed=", ".join(sorted(names)))
        return cls(**dict(data))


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


class _Window:
    """Ring buffer of the last ``size`` feature rows; the mean is summed once per event (no drift)."""

    def __init__(self, size: int) -> None:
        self.size = size
        self.buf = np.zeros((size, len(FEATURE_COLUMNS)))
        self.count = 0
        self.head = 0

    def push(self, row: np.ndarray) -> None:
        self.buf[self.head] = row
        self.head = (self.head + 1) % self.size
        self.count = min(self.count + 1, self.size)

    def mean(self) -> np.ndarray:
        return self.buf[: self.count].sum(axis=0) / max(self.count, 1)


class DiscreteEventController:
    """Recognise the contact state at the discrete-event rate and correct the reference (module docstring).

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
        self._window = _Window(self.config.window_steps)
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
        self._observation: Observation | None = None

    def reset(self, observation: Observation) -> Command:
        """Start from the episode's first observation: hold its x_d and its measured sleeve roll."""
        self._window = _Window(self.config.window_steps)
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
        self._observation = observation
        return self.command()

    def command(self) -> Command:
        """The command currently held (x_d and roll from the last decision; the reference advances)."""
        return self._command

    def _make_command(self) -> Command:
        # Built once per change of x_d or roll (a decision), not once per 1 kHz step.
        return Command(
            line_offset_m=tuple(float(v) for v in self._offset), sleeve_roll_rad=self._roll, advance=not self._holding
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
        self._observation = observation
        self._window.push(np.asarray(observation.wrench, dtype=float)[_FEATURE_INDEX])
        self._advance_state(observation, time_s)
        if self.done:
            return self.command(), None
        self._steps += 1
        decision = None
        if self._steps >= self._next_event_step:
            self._events += 1
            self._next_event_step = self.config.event_step(self._events + 1)
            if self.state != "approach" and self._window.count == self._window.size:
                decision = self._decide(time_s)
        return self.command(), decision

    def _advance_state(self, observation: Observation, time_s: float) -> None:
        if observation.event == "inserted":
            self._transition(time_s, "done", "inserted")
            return
        if observation.event in _FAIL_EVENTS:
            self._transition(time_s, "failed", observation.event)
            return
        if self.state == "approach":
            force = float(np.linalg.norm(np.asarray(observation.wrench, dtype=float)[:3]))
            if force >= self.config.contact_force_N or observation.insertion_depth_m > 0.0:
                self._transition(time_s, "contact", f"|F| = {force:.2f} N")
        if self.state == "contact" and observation.insertion_depth_m > 0.0:
            self._transition(time_s, "insert", f"depth {observation.insertion_depth_m * 1000:.1f} mm")

    def _decide(self, time_s: float) -> Decision:
        features = self._window.mean()
        cfg, obs = self.config, self._observation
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
