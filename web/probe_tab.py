"""Probe tab: the guided 18-case human probe, recorded live in the cell and stored through Services.

Pick a line type (the cell resets with the tip at the sleeve entrance; the kept takes of that line and
protocol are resumed from storage), pick a case (its instruction is shown), "Record" counts down and
records the case while the operator pushes with the hotkeys (L/J = push +x/−x, I/K = push +z/−z;
pressing the same key again holds that axis; viser's own camera keys W/A/S/D/Q/E and the arrows are
left alone), the on-screen buttons, the x/z offset sliders (analog, mm) or the gizmo at the line clamp
(:mod:`web.probe_gizmo`: drag its arrows along the case's pushed axes); keys, sliders and gizmo show one
target. The sleeve roll is set by the case. During the take a live uPlot shows Fx, Fy, Fz, Mx, Mz, and
the commanded offset is shown beside the measured force; after it a review plot of the 15 Hz feature
samples, the label-audit count and keep / discard / re-record (Y / N / R). The remaining cases can be
recorded by the scripted operator in the live cell; every row shows who pushed. Replacing a kept take
asks first. "Build dataset" becomes available when all 18 cases are kept; its id stays shown.
"""

from __future__ import annotations

import functools
import threading
from concurrent.futures import Future
from dataclasses import dataclass
from typing import Any

import numpy as np
import viser
import viser.uplot
from viser._messages import HotkeyKey

from server.db.models import Recording
from sim.catalog import builtin_lines
from sim.contact_state import FEATURE_COLUMNS
from sim.contact_state import N_CLASSES as N_CASES
from sim.line_type import LineType
from sim.protocol import ProbeProtocol
from web.camera import frame_contact, frame_gizmo
from web.context import StudioContext
from web.live_plot import LivePlot, force_plot_series
from web.probe_gizmo import GIZMO_SCALE_TEXT, ProbeGizmo
from web.probe_take import FLAGGED_SHARE, OperatorInput, ProbeTake, ScriptedFill, TakeResult
from web.recording_sink import ServicesTakeSink
from web.scene import CellFrame
from web.text import as_text
from web.text_rate import RateLimitedText

#: Push hotkeys: (label, key, axis, sign). Not W/A/S/D/Q/E or the arrows: viser's viewer flies the camera
#: with those keys whatever else they are bound to.
HOTKEYS: tuple[tuple[str, HotkeyKey, str, int], ...] = (
    ("Push +x", "L", "x", 1),
    ("Push −x", "J", "x", -1),
    ("Push +z", "I", "z", 1),
    ("Push −z", "K", "z", -1),
)
#: Review hotkeys: (choice, key).
REVIEW_HOTKEYS: tuple[tuple[str, HotkeyKey], ...] = (("Keep", "Y"), ("Discard", "N"), ("Re-record", "R"))
RESEAT_TEXT = (
    "*Re-seat*: when the tip gets deep into the sleeve (or jams) before the case has its samples, the cell "
    "puts the line back at the entrance and the take goes on; samples never straddle a re-seat. The first "
    "{settle_s:g} s after the start and after every re-seat give no samples: the push is building up and the "
    "tip has not reached the wall yet."
)


@dataclass
class CaseSlot:
    """State of one case in the protocol panel."""

    status: str = "pending"  # pending | recorded | flagged
    recording_id: str | None = None
    flagged_share: float = 0.0
    operator: str = ""  # who pushed: "human" | "scripted" ("" while pending)
    n_flagged: int = 0

    @classmethod
    def from_recording(cls, row: Recording) -> CaseSlot:
        """The slot of a stored complete take (how a probe resumes)."""
        share = row.n_flagged / row.n_samples if row.n_samples else 0.0
        status = "flagged" if share > FLAGGED_SHARE else "recorded"
        return cls(status, row.id, share, row.operator, int(row.n_flagged))


class ProbeTab:
    """GUI and state of the probe tab (one per studio; every browser sees the same panel)."""

    def __init__(
        self,
        context: StudioContext,
        tab: viser.GuiTabHandle,
        *,
        line: LineType,
        protocol: ProbeProtocol | None = None,
        seed: int = 0,
    ) -> None:
        self.context = context
        base = protocol or ProbeProtocol()
        self.protocol = ProbeProtocol.from_dict({**base.to_dict(), "duration_s": context.take_duration_s})
        self.seed = seed
        self.operator = OperatorInput(self.protocol.push_amplitude_mm / 1000.0)
        self.line = line
        self.slots = {k: CaseSlot() for k in range(1, N_CASES + 1)}
        #: Simulated time of each case recorded in this session, s (the time-left estimate).
        self.case_times_s: list[float] = []
        self.take: ProbeTake | None = None
        self.fill: ScriptedFill | None = None
        #: Completes when the last scripted fill has ended.
        self.fill_done: Future[None] | None = None
        #: Completes when the last started take has ended (stored for review, or marked incomplete).
        self.take_done: Future[None] | None = None
        self.pending_review: tuple[int, str, TakeResult] | None = None
        self.dataset_id: str | None = None
        # The display thread writes the take status while the physics thread ends the take: one lock.
        self._status_lock = threading.Lock()
        self._take_ended = True
        gui = context.server.gui
        with tab:
            self.line_dropdown = gui.add_dropdown("Line type", self._line_names(), initial_value=self.line.name)
            self.load_button = gui.add_button("Load line (reset cell)")
            self.progress = gui.add_markdown("")
            self.frame_button = gui.add_button("Frame the contact", hint="point your view at the sleeve entrance")
            self.frame_gizmo_button = gui.add_button(
                "Frame the gizmo", hint="point your view at the line clamp, where the gizmo drags the push"
            )
            self.case_dropdown = gui.add_dropdown("Case", [self._case_option(k) for k in self.slots])
            self.instruction = gui.add_markdown("")
            self.record_button = gui.add_button("Record case", color="green")
            self.stop_button = gui.add_button("Stop take", color="red", visible=False)
            self.take_status = gui.add_markdown("")
            self.x_group = gui.add_button_group("Push x", ["−x", "hold x", "+x"])
            self.z_group = gui.add_button_group("Push z", ["−z", "hold z", "+z"])
            limit_mm = self.protocol.push_amplitude_mm
            self.x_slider = gui.add_slider("Offset x [mm]", min=-limit_mm, max=limit_mm, step=0.1, initial_value=0.0)
            self.z_slider = gui.add_slider("Offset z [mm]", min=-limit_mm, max=limit_mm, step=0.1, initial_value=0.0)
            self.push_status = gui.add_markdown("")
            self._take_status_text = RateLimitedText(functools.partial(setattr, self.take_status, "content"))
            self._push_status_text = RateLimitedText(functools.partial(setattr, self.push_status, "content"))
            self.live_plot = LivePlot(
                gui.add_uplot(
                    data=tuple(np.zeros(2) for _ in range(6)),
                    series=force_plot_series(),
                    title="Live F/T",
                    height=200,
                    scales={"x": viser.uplot.Scale(time=False)},
                )
            )
            with gui.add_folder("Review of the last take", expand_by_default=True) as self.review_folder:
                self.review_text = gui.add_markdown("No take to review.")
                self.review_plot = gui.add_uplot(
                    data=tuple(np.zeros(2) for _ in range(6)),
                    series=force_plot_series(),
                    title="15 Hz feature samples",
                    height=180,
                    scales={"x": viser.uplot.Scale(time=False)},
                )
                self.review_buttons = gui.add_button_group("Review", ["Keep", "Discard", "Re-record"], visible=False)
                gui.add_markdown(
                    "Keys: **Y** keep, **N** discard, **R** re-record.  \n"
                    + RESEAT_TEXT.format(settle_s=self.protocol.settle_s)
                )
            self.scripted_button = gui.add_button("Record the remaining cases with the scripted operator")
            self.build_button = gui.add_button("Build dataset", disabled=True, color="blue")
            self.dataset_text = gui.add_markdown("No dataset built yet.")
            self.case_table = gui.add_markdown("")
        self.gizmo = ProbeGizmo(
            context.server.scene,
            set_offset_mm=self.set_offset_mm,
            guarded=context.guarded,
            live_clients=context.server.get_clients,
        )
        self._wire(context)
        self._resume()
        self._refresh()

    def _wire(self, context: StudioContext) -> None:
        """Callbacks and hotkeys (every one holder-only: ``context.guarded`` and the GUI gate)."""
        gui = context.server.gui
        context.operator_only(self.line_dropdown, self.case_dropdown)
        self.load_button.on_click(context.guarded(lambda e: self.load_line(self.line_dropdown.value)))
        self.case_dropdown.on_update(lambda _e: self._show_case())
        self.frame_button.on_click(context.guarded(lambda e: frame_contact(e.client.camera)))
        self.frame_gizmo_button.on_click(context.guarded(lambda e: frame_gizmo(e.client.camera, self.gizmo.origin_m)))
        self.x_slider.on_update(context.guarded(lambda e: self.set_offset_mm("x", float(e.target.value))))
        self.z_slider.on_update(context.guarded(lambda e: self.set_offset_mm("z", float(e.target.value))))
        self.scripted_button.on_click(context.guarded(lambda _e: None if self.fill_scripted() else None))
        self.record_button.on_click(context.guarded(lambda _e: self.start_take(self.selected_case)))
        self.stop_button.on_click(context.guarded(lambda _e: self.stop_take()))
        self.x_group.on_click(context.guarded(lambda e: self._push_button("x", e.target.value)))
        self.z_group.on_click(context.guarded(lambda e: self._push_button("z", e.target.value)))
        self.review_buttons.on_click(context.guarded(lambda e: self.review(e.target.value, client=e.client)))
        self.build_button.on_click(context.guarded(lambda _e: self.build_dataset()))
        for label, key, axis, sign in HOTKEYS:
            command = gui.add_command(label, hotkey=key, description=f"toggle {label.lower()} during a take")
            command.on_trigger(context.guarded(functools.partial(self._hotkey_event, axis, sign)))
        for choice, key in REVIEW_HOTKEYS:
            command = gui.add_command(choice, hotkey=key, description=f"{choice.lower()} the take under review")
            command.on_trigger(context.guarded(functools.partial(self._review_event, choice)))
        context.control.lock.on_change(self._on_control_change)
        context.server.on_client_connect(lambda _client: self._show_gizmo_to_holder())
        context.server.on_client_disconnect(lambda client: self.gizmo.forget(client.client_id))

    def set_take_duration(self, duration_s: float) -> None:
        """Recorded seconds per case for the next takes (the paper's 20 s by default)."""
        self.protocol = ProbeProtocol.from_dict({**self.protocol.to_dict(), "duration_s": float(duration_s)})
        self._resume()
        self._refresh()

    # ---- state helpers --------------------------------------------------------------------------
    def _line_names(self) -> list[str]:
        names = list(builtin_lines())
        custom = self.context.services.line_types.list(limit=100, builtin=False).items
        names += [view.name for view in custom if view.name not in names]
        return names

    def _case_option(self, k: int) -> str:
        return f"{k:2d}: {self.protocol.case(k).text}"

    @property
    def selected_case(self) -> int:
        return int(self.case_dropdown.value.split(":")[0])

    @property
    def kept(self) -> int:
        return sum(slot.status != "pending" for slot in self.slots.values())

    def _show_instruction(self) -> None:
        spec = self.protocol.case(self.selected_case)
        self.instruction.content = (
            f"**Case {spec.number}: {spec.text}**  \nsleeve roll {spec.sleeve_roll_deg:+.1f}° "
            f"(set by the case), push {self.protocol.push_amplitude_mm:g} mm, "
            f"{self.protocol.duration_s:g} s at {self.protocol.insertion_speed_m_s * 1000:g} "
            "mm/s in −y. Keys: L/J ±x, I/K ±z (again = hold), the offset sliders, or drag the gizmo at the "
            f"line clamp ({GIZMO_SCALE_TEXT})."
        )

    def _show_case(self) -> None:
        self._show_instruction()
        self._sync_gizmo()

    def _sync_gizmo(self) -> None:
        """The gizmo drives the case being recorded (else the selected one) while someone holds control and
        no scripted fill runs; hidden otherwise."""
        scripted = self.fill is not None and self.take is None and self.take_running
        if self.context.control.lock.holder is None or scripted:
            self.gizmo.configure(None, self.protocol.push_amplitude_mm)
            return
        take = self.take
        case = take.case if take is not None and self.take_running else self.selected_case
        self.gizmo.configure(self.protocol.case(case), self.protocol.push_amplitude_mm)

    def _resume(self) -> None:
        """Slots from the stored complete takes of this line under this protocol (nothing kept is lost)."""
        stored = self.context.services.recordings.kept(self.line.name, protocol=self.protocol.to_dict())
        self.slots = {k: CaseSlot() for k in range(1, N_CASES + 1)}
        for case, row in stored.items():
            self.slots[case] = CaseSlot.from_recording(row)

    @property
    def pending_cases(self) -> list[int]:
        return [k for k, slot in self.slots.items() if slot.status == "pending"]

    def time_left_s(self) -> float:
        """Estimated recording time of the pending cases by hand, s: per case the countdown and the mean
        simulated time of the cases recorded so far (re-seats and settling included), or before the first
        one the protocol's lower bound ``duration_s + settle_s``."""
        times = self.case_times_s
        per_case = sum(times) / len(times) if times else self.protocol.duration_s + self.protocol.settle_s
        return len(self.pending_cases) * (self.context.countdown_s + per_case)

    def _refresh(self) -> None:
        left = self.time_left_s()
        minutes, seconds = divmod(round(left), 60)
        eta = f" — about {minutes} min {seconds:02d} s left by hand" if left else " — complete"
        self.progress.content = f"### Progress {self.kept}/{N_CASES} — line **{as_text(self.line.name)}**{eta}"
        icon = {"pending": "pending", "recorded": "**recorded**", "flagged": "**flagged**"}
        rows = ["| case | instruction | status | by | audit |", "|---:|---|---|---|---:|"]
        for k, slot in self.slots.items():
            audit = f"{slot.n_flagged} flagged" if slot.status != "pending" else ""
            rows.append(f"| {k} | {self.protocol.case(k).text} | {icon[slot.status]} | {slot.operator} | {audit} |")
        self.case_table.content = "\n".join(rows)
        self.build_button.disabled = self.kept < N_CASES or self.take_running
        self.scripted_button.disabled = not self.pending_cases or self.take_running
        self._show_case()

    @property
    def take_running(self) -> bool:
        fill, done = self.fill, self.fill_done
        if fill is not None and fill.running and done is not None and not done.done():
            return True
        return self.take is not None and self.take.phase in ("waiting", "countdown", "recording")

    # ---- actions (operator only; callers are wrapped by context.guarded) -------------------------------
    def load_line(self, name: str) -> None:
        """Reset the cell with ``name``'s line, tip at the sleeve entrance; the panel shows that line's kept takes."""
        if self.take_running:
            raise RuntimeError("a take is recording; stop it first")
        if self.pending_review is not None:
            raise RuntimeError("keep or discard the last take first")
        self.line = self.context.services.line_types.resolve(name)
        self._resume()
        self.dataset_id = None
        self.dataset_text.content = "No dataset built yet."
        self.context.reset_cell(self.line, self.protocol.take_condition(self.selected_case))
        self._refresh()

    def start_take(self, case: int) -> ProbeTake:
        """Countdown then record ``case``; rows stream to storage while recording.

        A push set before the take (sliders, keys) carries into it: the hand starts from zero offset at the
        entrance and moves toward it once recording starts. Every take ends with the push back at zero.
        """
        if self.take_running:
            raise RuntimeError("a take is already running")
        if self.pending_review is not None:
            self.review("Discard")
        sink = ServicesTakeSink(
            self.context.services,
            line=self.line,
            case=case,
            protocol=self.protocol,
            seed=self.seed + case,
            on_finish=self._take_finished,
            on_abort=self._take_aborted,
        )
        take = ProbeTake(
            self.line,
            case,
            protocol=self.protocol,
            operator=self.operator,
            sink=sink,
            countdown_s=self.context.countdown_s,
            seed=self.seed + case,
        )
        self.take = take
        self._take_ended = False
        self.live_plot.clear()
        self.record_button.visible, self.stop_button.visible = False, True
        self.review_buttons.visible = False
        self._push_status_text.show_now("The push starts from zero at the entrance.")
        self.take_done = self.context.runner.submit(take)
        self._refresh()
        return take

    def stop_take(self) -> None:
        if self.take_running:
            self.context.back_to_idle()

    def fill_scripted(self) -> ScriptedFill:
        """Record every pending case in the live cell with the scripted operator; each take is kept."""
        if self.take_running:
            raise RuntimeError("a take is already running")
        if self.pending_review is not None:
            raise RuntimeError("keep or discard the last take first")
        cases = self.pending_cases
        if not cases:
            raise RuntimeError("every case is kept already")

        def sink_for(case: int) -> ServicesTakeSink:
            return ServicesTakeSink(
                self.context.services,
                line=self.line,
                case=case,
                protocol=self.protocol,
                seed=self.seed + case,
                operator="scripted",
                awaiting_review=False,  # the fill keeps every take it records
                on_finish=self._scripted_finished,
                on_abort=self._take_aborted,
            )

        fill = ScriptedFill(
            self.line,
            cases,
            protocol=self.protocol,
            sink_for=sink_for,
            seed=self.seed,
            on_end=lambda: self._take_over(f"Scripted operator recorded {len(fill.done_cases)} case(s)."),
        )
        self.fill, self.take = fill, None
        self._take_ended = False
        self.live_plot.clear()
        self.record_button.visible, self.stop_button.visible = False, True
        self.review_buttons.visible = False
        self.fill_done = self.context.runner.submit(fill)
        # The fill's on_end ends it in the panel; this covers a fill the runner never started.
        self.fill_done.add_done_callback(lambda _f: self._take_over("Scripted fill stopped.") if fill.running else None)
        self._refresh()
        return fill

    def _scripted_finished(self, recording_id: str, result: TakeResult) -> None:
        self.slots[result.case] = CaseSlot(
            result.status, recording_id, result.flagged_share, "scripted", int(result.flagged.sum())
        )
        self._refresh()

    def _zero_push(self) -> None:
        self.operator.set_axis("x", 0)
        self.operator.set_axis("z", 0)
        self._show_target()

    def set_offset_mm(self, axis: str, offset_mm: float) -> None:
        """Analog push (slider, gizmo): the hand moves ``axis`` toward ``offset_mm``; every control follows.

        Raises:
            ValueError: ``axis`` is not "x"/"z" or ``offset_mm`` is beyond the push amplitude.
        """
        self.operator.set_offset_mm(axis, offset_mm)
        self._show_target()

    def _show_target(self) -> None:
        """Sliders and gizmo follow the hand's target (a server-side set is not an operator input: guarded
        drops a slider's echo, and viser reports only a browser's drag of the gizmo)."""
        x_mm, z_mm = self.operator.target_mm
        # viser's typing marks input values read-only; assigning them is its documented way to set a control.
        self.x_slider.value = round(x_mm, 1)  # type: ignore[misc]
        self.z_slider.value = round(z_mm, 1)  # type: ignore[misc]
        self.gizmo.show_target((x_mm, z_mm))

    def _push_button(self, axis: str, value: str) -> None:
        self.operator.set_axis(axis, {"−": -1, "+": 1}.get(value[0], 0))
        self._show_target()

    def _hotkey_event(self, axis: str, sign: int, _event: object) -> None:
        self._hotkey(axis, sign)

    def _review_event(self, choice: str, event: viser.GuiEvent[Any]) -> None:
        self.review(choice, client=event.client)

    def _hotkey(self, axis: str, sign: int) -> None:
        self.operator.toggle_axis(axis, sign)
        self._show_target()

    def review(self, choice: str, *, client: viser.ClientHandle | None = None, replace_confirmed: bool = False) -> None:
        """Keep, discard or re-record the take awaiting review.

        Keeping a case that already has a kept take deletes the older one: that needs ``replace_confirmed``
        (a browser gets a confirm dialog; without a browser it raises RuntimeError).
        """
        if self.pending_review is None:
            return
        case, recording_id, result = self.pending_review
        previous = self.slots[case].recording_id
        replaces = choice == "Keep" and previous is not None and previous != recording_id
        if replaces and not replace_confirmed:
            if client is None:
                raise RuntimeError(f"case {case} already has kept recording {previous}; confirm replacing it")
            self._confirm_replace(client, case, str(previous))
            return
        self.pending_review = None
        self.review_buttons.visible = False
        if choice == "Keep":
            self.context.services.recordings.keep(recording_id, replacing=str(previous) if replaces else None)
            self.slots[case] = CaseSlot(
                result.status, recording_id, result.flagged_share, "human", int(result.flagged.sum())
            )
            self.review_text.content = f"Case {case} kept ({result.status})."
            nxt = next((k for k, s in self.slots.items() if s.status == "pending"), None)
            if nxt is not None:
                self.case_dropdown.value = self._case_option(nxt)  # type: ignore[misc]  # viser's typed handles drop the value setter
        else:
            self.context.services.recordings.discard(recording_id)
            self.review_text.content = f"Case {case} take discarded."
            if choice == "Re-record":
                self.start_take(case)
        self._refresh()

    def _confirm_replace(self, client: viser.ClientHandle, case: int, previous: str) -> None:
        """Ask the operator's browser before a kept take is deleted."""
        with client.gui.add_modal(f"Replace the kept take of case {case}?") as modal:
            client.gui.add_markdown(
                f"Case {case} already has kept recording {as_text(previous)}. Keeping the new take "
                "**deletes** it from storage for good."
            )
            yes = client.gui.add_button("Delete the old take and keep the new one", color="red")
            no = client.gui.add_button("Cancel (nothing is deleted)")

        def confirmed(_event: object) -> None:
            modal.close()
            self.review("Keep", replace_confirmed=True)

        yes.on_click(self.context.guarded(confirmed))
        no.on_click(lambda _e: modal.close())

    def build_dataset(self) -> str:
        """Build the dataset from the 18 kept recordings (through Services); returns its id."""
        if self.kept < N_CASES:
            raise RuntimeError(f"only {self.kept}/{N_CASES} cases are recorded")
        ids = [slot.recording_id for slot in self.slots.values() if slot.recording_id is not None]
        row = self.context.services.datasets.from_recordings(ids, name=f"probe-{self.line.name}")
        self.dataset_id = row.id
        flagged = sum(slot.n_flagged for slot in self.slots.values())
        by = sorted({slot.operator for slot in self.slots.values()})
        self.dataset_text.content = (
            f"**Dataset `{self.dataset_id}`** from {len(ids)} recordings ({', '.join(by)}): {row.n_samples} "
            f"samples; the label audit flags {flagged} (training leaves them out)."
        )
        self.context.notify(None, "Dataset built", f"{self.dataset_id} from {len(ids)} recordings", color="green")
        return self.dataset_id

    # ---- take callbacks (physics thread) ----------------------------------------------------------
    def _take_finished(self, recording_id: str, result: TakeResult) -> None:
        self.pending_review = (result.case, recording_id, result)
        self.case_times_s.append(result.n_steps / self.protocol.stream_rate_hz)
        data = (result.time_s,) + tuple(result.features[:, i] for i in range(5))
        if len(result.time_s) >= 2:
            self.review_plot.data = tuple(np.ascontiguousarray(col) for col in data)
        warn = "\n\nThe label audit flags none of the samples."
        if result.flagged.any():
            first = next(r for r in result.reasons if r)
            warn = (
                f"\n\n**Label audit: {int(result.flagged.sum())}/{len(result.flagged)} samples contradict "
                f"the case** (training leaves them out) — e.g. {as_text(first)}"
            )
        self.review_text.content = (
            f"**Case {result.case}** ({self.protocol.case(result.case).text}): "
            f"{len(result.time_s)} samples, {result.segments - 1} re-seat(s), recording "
            f"`{recording_id}`.{warn}\n\nKeep, discard or re-record?"
        )
        self.review_buttons.visible = True
        self._take_over(f"Case {result.case} recorded — review it below.")

    def _take_aborted(self, recording_id: str | None, reason: str) -> None:
        self.review_text.content = f"Take stopped ({as_text(reason)}); recording `{recording_id}` marked incomplete."
        self._take_over("Take stopped (incomplete).")

    def _take_over(self, status: str) -> None:
        with self._status_lock:
            self._take_ended = True
            self._take_status_text.show_now(status)
        self.record_button.visible, self.stop_button.visible = True, False
        self._zero_push()
        self._refresh()

    def _on_control_change(self, holder: int | None) -> None:
        # The operator released control or their browser closed: a take in progress stops (incomplete).
        if holder is None and self.take_running:
            self.context.back_to_idle()
        self._sync_gizmo()
        self._show_gizmo_to_holder()

    def _show_gizmo_to_holder(self) -> None:
        self.gizmo.show_only_to(self.context.server.get_clients(), self.context.control.lock.holder)

    # ---- display thread ------------------------------------------------------------------------
    def on_frame(self, frame: CellFrame) -> None:
        self.gizmo.follow(frame, self.context.runner.episode.model)
        take = self.fill.take if self.fill is not None and self.take is None else self.take
        if take is None or not self.take_running:
            return
        self.live_plot.add(frame.time_s, frame.wrench[list(FEATURE_COLUMNS)])
        with self._status_lock:
            if self._take_ended:
                return
            if take.phase == "countdown":
                self._take_status_text.offer(f"## Starting in {max(take.countdown_left_s, 0.0):.0f} s…")
            else:
                self._take_status_text.offer(
                    f"## ● Recording case {take.case}: {take.recorded_s:.1f} s (of ≥ {self.protocol.duration_s:g} s)"
                )
        if self.take is None:  # the scripted operator pushes
            self._push_status_text.offer(f"scripted operator: case {take.case}")
            return
        dx, dz = self.operator.direction
        word = {-1: "−", 0: "hold", 1: "+"}
        x_mm, z_mm = self.operator.offset_mm
        fx, fz = float(frame.wrench[0]), float(frame.wrench[2])
        self._push_status_text.offer(
            f"push x: **{word[dx]}**  z: **{word[dz]}** — commanded x {x_mm:+.2f} mm, z {z_mm:+.2f} mm · "
            f"measured Fx {fx:+.2f} N, Fz {fz:+.2f} N"
        )
