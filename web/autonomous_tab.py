"""Autonomous tab: a discrete-event insertion live in the cell, and replay of stored runs and recordings.

Pick a model, a line type and an initial condition (paper 1-3 or custom offsets) and a speed; "Run"
hands the live episode to ``services.runs.insert_live`` in the physics thread, paced to
real time (or a multiple, or as fast as possible). The LVQ class and the correction it chose are shown
as they happen (from the same frame as the 3D overlay: one clock), with the F/T plot, the tip depth
against the sleeve end and a magnified bore section (:mod:`web.bore_view`); a banner gives the result
and the run is stored through ``services.runs.store_live`` with the joint positions at the trace rate
(``qpos``), so replay re-poses the arms and the line. Replay loads any stored run or recording's trace and
scrubs it with a timeline slider (plots, the cell's pose when the trace has ``qpos``, tip and force arrow).
"""

from __future__ import annotations

import functools
import math
import threading
from collections.abc import Callable
from concurrent.futures import Future
from typing import Any

import mujoco
import numpy as np
import viser
import viser.uplot

from sim.catalog import builtin_lines
from sim.cell import Cell, build_cell
from sim.conditions import CONDITION_LIMITS, PAPER_CONDITIONS, InitialCondition
from sim.contact_state import FEATURE_COLUMNS, instruction
from sim.discrete_event import Decision
from sim.line_type import LineType
from web.bore_view import bore_svg
from web.cell_runner import CellContext
from web.context import StudioContext
from web.list_names import model_label, recording_label, run_label
from web.live_plot import LivePlot, force_plot_series
from web.scene import ARROW_SCALE_TEXT, CellFrame, CellScene, arrow_vector_m
from web.services_port import MAX_SEED, InsertionResult, RunsPort
from web.text import as_text
from web.text_rate import FRAME_TEXT_SLOTS, RateLimitedText

#: Speed choices: label → rate factor (None = as fast as possible).
SPEEDS: dict[str, float | None] = {
    "real time": 1.0,
    "2× real time": 2.0,
    "5× real time": 5.0,
    "as fast as possible": None,
}
#: Trace decimation of stored live runs (every 10th 1 kHz step → 100 Hz).
TRACE_EVERY = 10
#: Trace key of the joint positions (MuJoCo ``qpos``, one row per trace row) that replay re-poses the cell from.
QPOS_KEY = "qpos"
_CONDITION_FIELDS = (("x_offset_mm", "x", "mm"), ("z_offset_mm", "z", "mm"), ("sleeve_roll_deg", "roll", "°"))


def condition_text(condition: InitialCondition) -> str:
    """``"x offset 4 mm, z offset 0 mm, sleeve roll 0°"``: what a condition sets, in the panel's units."""
    return (
        f"x offset {condition.x_offset_mm:g} mm, z offset {condition.z_offset_mm:g} mm, "
        f"sleeve roll {condition.sleeve_roll_deg:g}°"
    )


def conditions_help() -> str:
    """Markdown explaining paper conditions 1-3 and the custom ranges, read from :mod:`sim.conditions`."""
    rows = [f"**{n}**: {condition_text(c)}" for n, c in PAPER_CONDITIONS.items()]
    ranges = ", ".join(f"{name} ±{CONDITION_LIMITS[field]:g} {unit}" for field, name, unit in _CONDITION_FIELDS)
    return "  \n".join(rows) + f"  \n**custom**: {ranges}"


def custom_label() -> str:
    """Label of the custom-condition field: each component's unit and allowed range."""
    return "Custom " + ", ".join(
        f"{name} [{unit}] ±{CONDITION_LIMITS[field]:g}" for field, name, unit in _CONDITION_FIELDS
    )


def peak_force_text(result: InsertionResult) -> str:
    """The banner's force figures: the 1 ms peak the result reports and the peak of the stored 100 Hz trace."""
    text = f"peak |F| {result.max_force_N:.1f} N (largest 1 ms sample)"
    wrench = np.asarray(result.trace.get("wrench", np.zeros((0, 6))), dtype=float)
    if wrench.ndim == 2 and len(wrench):
        text += f", {float(np.max(np.linalg.norm(wrench[:, :3], axis=1))):.1f} N in the {1000 // TRACE_EVERY} Hz trace"
    return text


def describe_class(label: int | None) -> str:
    """``"7 (push 0x …)"``; class numbers equal probe case numbers (one codec, ``sim.contact_state``)."""
    return "— (force deadband)" if label is None else f"{label}: {instruction(int(label))}"


class InsertionTask:
    """A :class:`web.cell_runner.CellTask` running one discrete-event insertion on the live episode."""

    name = "autonomous"

    def __init__(
        self,
        runs: RunsPort,
        model_id: str,
        model: Any,
        line: LineType,
        condition: InitialCondition,
        *,
        seed: int,
        rate_factor: float | None,
        on_done: Callable[[InsertionTask], None],
        max_time_s: float | None = None,
    ) -> None:
        self._runs = runs
        self.model_id = model_id
        self.model, self.line, self.condition, self.seed = model, line, condition, int(seed)
        self.max_time_s = max_time_s
        self.rate_factor = rate_factor
        self._on_done = on_done
        self.decision: Decision | None = None
        self.depth_m = 0.0
        self.sleeve_length_m = line.sleeve_length_m
        self.result: InsertionResult | None = None
        self.error: str | None = None
        self._qpos: list[np.ndarray] = []

    def run(self, cell: CellContext) -> None:
        last: list[Any] = [None]
        steps = [0]
        self._qpos = []

        def on_tick(observation: Any, decision: Decision | None) -> None:
            last[0] = observation
            steps[0] += 1
            if steps[0] % TRACE_EVERY == 0:  # the same steps the workflow keeps in its trace
                # Read through the episode each time: its reset to another line or condition builds a new
                # MjData, and a reference taken before the run would record the old cell's frozen pose.
                self._qpos.append(cell.episode.data.qpos.copy())
            self.depth_m = float(observation.insertion_depth_m)
            if decision is not None:
                self.decision = decision
                cell.decision = decision
                cell.contact_label = f"LVQ class {describe_class(decision.label)}"
            cell.tick(observation)

        try:
            self.result = self._runs.insert_live(
                self.model,
                self.line,
                self.condition,
                seed=self.seed,
                on_tick=on_tick,
                stop=cell.should_stop,
                episode=cell.episode,
                trace_every=TRACE_EVERY,
                max_time_s=self.max_time_s,
            )
            rows = len(self.result.trace.get("time_s", ()))
            if rows and rows == len(self._qpos):
                self.result.trace[QPOS_KEY] = np.stack(self._qpos)
        except Exception as exc:
            self.error = f"{type(exc).__name__}: {exc}"
        finally:
            if last[0] is not None:
                cell.remember(last[0])
                cell.publish(last[0])  # the run's last state, so overlay and panel end on the result's time
            self._on_done(self)


class AutonomousTab:
    """GUI and state of the autonomous tab."""

    def __init__(self, context: StudioContext, tab: viser.GuiTabHandle, *, max_time_s: float | None = None) -> None:
        self.context = context
        self.max_time_s = max_time_s
        self.task: InsertionTask | None = None
        #: Completes when the last started run's task has ended: banner shown, run stored (or not).
        self.run_done: Future[None] | None = None
        self.last_run_id: str | None = None
        self._replay: dict[str, np.ndarray] | None = None
        self._replay_scene: CellScene | None = None
        self._replay_data: mujoco.MjData | None = None
        self._replay_cell: Cell | None = None
        self._replay_sleeve_length_m = math.nan
        #: Held while a replay frame is computed and drawn (re-entrant: drawing computes the frame).
        self._replay_lock = threading.RLock()
        self._models: dict[str, str] = {}
        self._replay_items: dict[str, tuple[str, str]] = {}
        gui = context.server.gui
        x_mm, z_mm, roll_deg = (CONDITION_LIMITS[field] for field, _, _ in _CONDITION_FIELDS)
        with tab:
            self.model_dropdown = gui.add_dropdown("Model", ["(no model yet)"])
            self.refresh_button = gui.add_button("Refresh models and runs")
            self.line_dropdown = gui.add_dropdown("Line type", list(builtin_lines()), initial_value="A")
            self.condition_dropdown = gui.add_dropdown(
                "Condition", [str(n) for n in PAPER_CONDITIONS] + ["custom"], initial_value="1"
            )
            self.condition_help = gui.add_markdown(conditions_help())
            self.custom = gui.add_vector3(
                custom_label(),
                (0.0, 0.0, 0.0),
                min=(-x_mm, -z_mm, -roll_deg),
                max=(x_mm, z_mm, roll_deg),
                step=0.1,
                visible=False,
                hint="x: lateral tip offset (+ right), z: vertical tip offset (+ up), roll: sleeve roll about x",
            )
            self.speed_dropdown = gui.add_dropdown("Speed", list(SPEEDS), initial_value="real time")
            self.seed = gui.add_number("Seed", 0, min=0, max=MAX_SEED, step=1)
            self.run_button = gui.add_button("Run insertion", color="green")
            self.stop_button = gui.add_button("Stop run", color="red", visible=False)
            self.banner = gui.add_markdown("")
            self.live, self.bore = gui.add_markdown(""), gui.add_html("")
            self._live_text, self._bore_text = (
                RateLimitedText(functools.partial(setattr, handle, "content"), slots=FRAME_TEXT_SLOTS)
                for handle in (self.live, self.bore)
            )
            self.arrow_scale = gui.add_markdown(f"<small>{ARROW_SCALE_TEXT}; green sphere: commanded tip</small>")
            self.force_plot = LivePlot(
                gui.add_uplot(
                    data=tuple(np.zeros(2) for _ in range(6)),
                    series=force_plot_series(),
                    title="F/T",
                    height=180,
                    scales={"x": viser.uplot.Scale(time=False)},
                )
            )
            self.depth_plot = LivePlot(
                gui.add_uplot(
                    data=tuple(np.zeros(2) for _ in range(3)),
                    series=(
                        viser.uplot.Series(label="t [s]"),
                        viser.uplot.Series(label="tip depth [mm]", stroke="#1f77b4", width=1.5),
                        viser.uplot.Series(label="sleeve end [mm]", stroke="#444", width=1, dash=(4.0, 4.0)),
                    ),
                    title="Depth vs sleeve end",
                    height=150,
                    scales={"x": viser.uplot.Scale(time=False)},
                ),
                columns=3,
            )
            with gui.add_folder("Replay", expand_by_default=False):
                self.replay_dropdown = gui.add_dropdown("Stored run or recording", ["(none)"])
                self.replay_load = gui.add_button("Load for replay")
                self.replay_close = gui.add_button("Back to the live cell", visible=False)
                self.scrubber = gui.add_slider(
                    "Timeline [s]", min=0.0, max=1.0, step=0.01, initial_value=0.0, disabled=True
                )
                self.replay_text = gui.add_markdown("")
                self.replay_plot = gui.add_uplot(
                    data=tuple(np.zeros(2) for _ in range(6)),
                    series=force_plot_series(),
                    title="Replay F/T",
                    height=160,
                    scales={"x": viser.uplot.Scale(time=False)},
                )
        self._tip = context.server.scene.add_icosphere("/replay/tip", radius=0.004, color=(250, 200, 0), visible=False)
        self._arrow = context.server.scene.add_arrows(
            "/replay/force",
            np.zeros((1, 2, 3)),
            (250, 120, 0),
            shaft_radius=0.002,
            head_radius=0.005,
            head_length=0.01,
            visible=False,
        )
        context.operator_only(
            self.model_dropdown,
            self.line_dropdown,
            self.condition_dropdown,
            self.custom,
            self.speed_dropdown,
            self.seed,
        )
        self.condition_dropdown.on_update(
            lambda _e: setattr(self.custom, "visible", self.condition_dropdown.value == "custom")
        )
        self.refresh_button.on_click(lambda _e: self.refresh())
        self.run_button.on_click(context.guarded(lambda _e: self.start_run()))
        self.stop_button.on_click(context.guarded(lambda _e: self.context.back_to_idle()))
        self.replay_load.on_click(lambda e: self._load_replay_clicked(e.client))
        self.replay_close.on_click(lambda _e: self.close_replay())
        self.scrubber.on_update(lambda _e: self._scrubbed())
        self.refresh()

    # ---- lists -----------------------------------------------------------------------------------
    def refresh(self) -> None:
        """Reload the model, line-type and replay lists from Services (human names; ids at the end)."""
        services = self.context.services
        models = services.models.list(limit=100).items
        self._models = {model_label(m): m.id for m in models}
        self.model_dropdown.options = list(self._models) or ["(no model yet)"]
        custom = [v.name for v in services.line_types.list(limit=100, builtin=False).items]
        self.line_dropdown.options = list(builtin_lines()) + [n for n in custom if n not in builtin_lines()]
        items: dict[str, tuple[str, str]] = {}
        for run in services.runs.list(limit=50).items:
            if run.trace_artifact_id:
                items[run_label(run)] = ("run", run.id)
        for rec in services.recordings.list(limit=50, status="complete").items:
            items[recording_label(rec)] = ("recording", rec.id)
        self._replay_items = items
        self.replay_dropdown.options = list(items) or ["(none)"]

    def replay_choice(self, kind: str, item_id: str) -> str:
        """The replay dropdown's option for a stored ``"run"`` or ``"recording"`` id (raises KeyError)."""
        return next(label for label, item in self._replay_items.items() if item == (kind, item_id))

    def condition(self) -> InitialCondition:
        if self.condition_dropdown.value == "custom":
            x, z, roll = self.custom.value
            return InitialCondition(x_offset_mm=x, z_offset_mm=z, sleeve_roll_deg=roll)
        return PAPER_CONDITIONS[int(self.condition_dropdown.value)]

    # ---- live run --------------------------------------------------------------------------------
    def start_run(self, *, model_id: str | None = None, max_time_s: float | None = None) -> InsertionTask:
        """Start the insertion with the panel's choices (``model_id`` overrides the dropdown).

        :attr:`run_done` completes once the run has ended and its banner and :attr:`last_run_id` are set.

        ``max_time_s`` caps the run's simulated time (default: the workflow's budget for the line).
        """
        if self.task is not None and self.task.result is None and self.task.error is None:
            raise RuntimeError("a run is in progress")
        model_id = model_id or self._models.get(self.model_dropdown.value)
        if model_id is None:
            raise RuntimeError("no model: train one in the Train tab (or upload one through the API)")
        model = self.context.services.models.load(model_id)
        line = self.context.services.line_types.resolve(self.line_dropdown.value)
        task = InsertionTask(
            self.context.services.runs,
            model_id,
            model,
            line,
            self.condition(),
            seed=int(self.seed.value),
            rate_factor=SPEEDS[self.speed_dropdown.value],
            on_done=self._run_done,
            max_time_s=max_time_s if max_time_s is not None else self.max_time_s,
        )
        self.task = task
        self.force_plot.clear()
        self.depth_plot.clear()
        self.banner.content = "### Running…"
        self.run_button.visible, self.stop_button.visible = False, True
        self.run_done = self.context.runner.submit(task)
        return task

    def _run_done(self, task: InsertionTask) -> None:
        self.run_button.visible, self.stop_button.visible = True, False
        if task.error is not None or task.result is None:
            self.banner.content = f"### Run failed: {as_text(task.error)}"
            return
        result = task.result
        run_id = None
        try:
            run_id = self.context.services.runs.store_live(
                task.model_id, task.line.to_dict(), task.condition.to_dict(), task.seed, result
            ).id
            stored = f"stored as `{run_id}`"
        except Exception as exc:
            stored = f"not stored ({as_text(f'{type(exc).__name__}: {exc}')})"
        outcome = "INSERTED" if result.success else f"FAILED — {result.event.upper()}"
        self.banner.content = (
            f"### Result: {outcome}\nt = {result.insertion_time_s:.2f} s, final depth "
            f"{result.final_depth_m * 1e3:.1f} / {result.sleeve_length_m * 1e3:.0f} mm, "
            f"{peak_force_text(result)}, {len(result.decisions)} decisions — run {stored}"
        )
        if run_id is not None:
            try:
                self.refresh()  # the stored run joins the replay list at once (the list watcher would in ≤ 2 s)
            except Exception as exc:  # a busy database must not hide the result
                self.context.notify(None, "Lists", f"refresh failed: {type(exc).__name__}: {exc}", color="red")
            self.last_run_id = run_id  # published once the banner shows the result (other threads watch it)

    def on_frame(self, frame: CellFrame) -> None:
        """Panel view of ``frame``: the text, class and bore section always; the plots while a run goes on."""
        task = self.task
        running = task is not None and task.result is None and task.error is None
        if running:
            self.force_plot.add(frame.time_s, frame.wrench[list(FEATURE_COLUMNS)])
            self.depth_plot.add(frame.time_s, np.array([frame.insertion_depth_m * 1e3, frame.sleeve_length_m * 1e3]))
        line = task.line if task is not None else None
        if line is not None:
            self._bore_text.offer(
                bore_svg(
                    frame.tip_pos_m,
                    frame.commanded_tip_m,
                    bore_radius_m=line.sleeve_inner_radius_m,
                    line_radius_m=line.radius_m,
                    insertion_depth_m=frame.insertion_depth_m,
                ),
                frame=frame,
            )
        decision = frame.decision
        if decision is None:
            chosen = "waiting for the first discrete event" if running else f"contact: {frame.contact_label}"
        else:
            off = np.asarray(decision.line_offset_m) * 1e3
            chosen = (
                f"class **{describe_class(decision.label)}** → offset x {off[0]:+.2f} mm, z {off[2]:+.2f} mm, "
                f"roll {math.degrees(decision.sleeve_roll_rad):+.2f}° ({decision.state}) · moment about the "
                f"entrance {decision.entrance_moment_Nm:+.3f} N·m"
            )
        self._live_text.offer(
            f"t = {frame.time_s:.2f} s · depth {frame.insertion_depth_m * 1e3:.1f} / "
            f"{frame.sleeve_length_m * 1e3:.0f} mm  \n{chosen}",
            frame=frame,
        )

    # ---- replay ----------------------------------------------------------------------------------
    def _load_replay_clicked(self, client: viser.ClientHandle | None) -> None:
        try:
            self.load_replay(self.replay_dropdown.value)
        except Exception as exc:
            self.context.notify(client, "Replay", f"{type(exc).__name__}: {exc}", color="red")

    def load_replay(self, choice: str) -> dict[str, np.ndarray]:
        """Load the trace of a replay dropdown option (or ``"run <id>"`` / ``"recording <id>"``) and enable
        the scrubber; a trace with ``qpos`` re-poses the cell (the live cell is hidden until
        :meth:`close_replay`)."""
        kind, _, item_id = choice.partition(" ")
        line: LineType | None = None
        condition: InitialCondition | None = None
        if choice in self._replay_items:
            kind, item_id = self._replay_items[choice]
        if kind == "run":
            run = self.context.services.runs.get(item_id)
            line, condition = LineType.from_dict(run.line_params), InitialCondition.from_dict(run.condition)
            trace = self.context.services.runs.trace(item_id)
        elif kind == "recording":
            trace = self.context.services.recordings.trace(item_id)
        else:
            raise ValueError("pick a stored run or recording")
        time_s = np.asarray(trace["time_s"], dtype=float)
        wrench = np.asarray(trace["wrench"], dtype=float)
        self._replay = {
            "time_s": time_s,
            "wrench": wrench,
            "tip_pos_m": np.asarray(trace["tip_pos_m"], float),
            "depth": np.asarray(trace.get("insertion_depth_m", np.full(len(time_s), np.nan)), float),
            "label": np.asarray(trace.get("label", np.zeros(len(time_s))), float),
        }
        if QPOS_KEY in trace:
            self._replay[QPOS_KEY] = np.asarray(trace[QPOS_KEY], float)
            self._show_replay_cell(line, condition, self._replay[QPOS_KEY].shape[1])
        step = max(1, len(time_s) // 2000)
        self.replay_plot.data = (time_s[::step],) + tuple(wrench[::step, i].copy() for i in FEATURE_COLUMNS)
        self.scrubber.min, self.scrubber.max = float(time_s[0]), float(time_s[-1])
        self.scrubber.disabled = False
        self.scrubber.value = float(time_s[0])  # type: ignore[misc]  # viser's typed handles drop the value setter
        # Without the cell's pose (recordings) a marker and an arrow show the tip; with it, the replayed cell does.
        self._tip.visible = self._arrow.visible = QPOS_KEY not in self._replay
        self.replay_close.visible = True
        self.show_replay_time(float(time_s[0]))
        return self._replay

    def _replay_model(self, line: LineType | None, condition: InitialCondition | None) -> mujoco.MjModel:
        """The model a stored ``qpos`` belongs to: the live cell's when it was built for the same line and
        condition (or the trace names none), else one compiled for them (kept for the next load).

        The condition is part of the model, not only of the pose: the line's vertex bodies are placed at
        the condition's clamp offset and their slide joints move relative to it."""
        live: Cell = self.context.runner.episode.cell
        if line is None or condition is None or (live.line == line and live.condition == condition):
            return live.model
        cell = self._replay_cell
        if cell is None or cell.line != line or cell.condition != condition:
            cell = self._replay_cell = build_cell(line, condition)
        return cell.model

    def _show_replay_cell(self, line: LineType | None, condition: InitialCondition | None, nq: int) -> None:
        """A cell scene for the replayed run's line and condition (see :meth:`_replay_model`).

        Raises:
            ValueError: the trace's ``qpos`` does not have the cell's ``nq`` columns."""
        model = self._replay_model(line, condition)
        self._replay_sleeve_length_m = line.sleeve_length_m if line is not None else math.nan
        if model.nq != nq:
            raise ValueError(f"the trace's qpos has {nq} columns; the cell has {model.nq}")
        if self._replay_scene is not None and self._replay_scene.model is not model:
            self._replay_scene.remove()
            self._replay_scene = None
        if self._replay_scene is None:
            self._replay_scene = CellScene(self.context.server.scene, model, root="/replay/cell")
            self._replay_data = mujoco.MjData(model)
        self._replay_scene.visible = True
        self.context.show_live_cell(False)

    def close_replay(self) -> None:
        """Hide the replayed cell and its markers and show the live cell again."""
        if self._replay_scene is not None:
            self._replay_scene.visible = False
        self._tip.visible = self._arrow.visible = False
        self.replay_close.visible = False
        self.context.show_live_cell(True)

    def replay_frame(self, i: int) -> CellFrame | None:
        """The cell's pose at trace row ``i`` (None when the trace has no ``qpos``)."""
        trace, scene, data = self._replay, self._replay_scene, self._replay_data
        if trace is None or QPOS_KEY not in trace or scene is None or data is None:
            return None
        model = scene.model
        tip = trace["tip_pos_m"][i]
        adr, num = (int(model.flex_vertadr[0]), int(model.flex_vertnum[0])) if model.nflex else (0, 0)
        with self._replay_lock:  # scrubber callbacks of several browsers share one MjData
            data.qpos[:] = trace[QPOS_KEY][i]
            mujoco.mj_kinematics(model, data)
            mujoco.mj_flex(model, data)
            return CellFrame.capture(
                data,
                data.flexvert_xpos[adr : adr + num],
                trace["wrench"][i],
                insertion_depth_m=float(trace["depth"][i]),
                sleeve_length_m=self._replay_sleeve_length_m,
                contact_label=describe_class(int(trace["label"][i])) if trace["label"][i] > 0 else "—",
                time_s=float(trace["time_s"][i]),
                tip_pos_m=tip,
                line_offset_m=np.zeros(3),
                commanded_tip_m=tip,
            )

    def _scrubbed(self) -> None:
        # viser runs each update's callback on a pool thread of its own, so a drag's callbacks overlap: one at
        # a time, each reading the value once it holds the lock, the last to run draws the newest position
        # (not the one whose drawing happened to finish last, nor a mix of two poses).
        with self._replay_lock:
            self.show_replay_time(self.scrubber.value)

    def show_replay_time(self, time_s: float) -> None:
        """Draw the replayed state at ``time_s``: the cell's pose (with ``qpos``), tip marker, force arrow and
        the values."""
        with self._replay_lock:
            self._draw_replay(time_s)

    def _draw_replay(self, time_s: float) -> None:
        trace = self._replay
        if trace is None:
            return
        i = int(np.clip(np.searchsorted(trace["time_s"], time_s), 0, len(trace["time_s"]) - 1))
        tip, wrench = trace["tip_pos_m"][i], trace["wrench"][i]
        self._tip.position = tip
        self._arrow.points = np.stack([tip, tip + arrow_vector_m(wrench)])[None].astype(np.float32)
        frame = self.replay_frame(i)
        if frame is not None and self._replay_scene is not None:
            self._replay_scene.update(frame)
        label = int(trace["label"][i])
        depth = trace["depth"][i]
        self.replay_text.content = (
            f"t = {trace['time_s'][i]:.3f} s · F = ({wrench[0]:+.1f}, {wrench[1]:+.1f}, "
            f"{wrench[2]:+.1f}) N · tip ({tip[0] * 1e3:+.1f}, {tip[1] * 1e3:+.1f}, "
            f"{tip[2] * 1e3:+.1f}) mm"
            + (f" · depth {depth * 1e3:.1f} mm" if np.isfinite(depth) else "")
            + (f" · class {describe_class(label)}" if label > 0 else "")
        )
