"""The studio under a connected browser: real-time factor, scene rate, key and gizmo-drag latency, memory.

    .venv/bin/python -m benchmarks.bench_studio [--take-s 20] [--repeats 3] [--presses 10] [--drags 10]
        [--soak-s 120] [--json]

One process runs Services (temporary SQLite, in-process jobs), the studio (cell at 1 kHz paced to real
time, scene at 30 Hz) and Debian's chromium through Playwright with one page open and holding control.

* Recording: ``--repeats`` probe takes of ``--take-s`` seconds; for each, the simulated time over wall
  time while recording (real-time factor, target >= 1.0: ``realtime_factor`` from the polls that saw the
  phase start and end, so it includes the take's end-of-take bookkeeping; ``recording_realtime_factor``
  over the recording alone; ``pace_dropped_s``: wall seconds the pacer gave up after stalls longer than its
  lag limit), the scene updates per wall second (target
  >= 30 Hz) and the CPU cores used by the studio process and by the browser. Baseline in the same run:
  the same take run unpaced with no server and no browser (the cell's own headroom on this machine now;
  pushing the line into the sleeve makes every MuJoCo step several times dearer than free motion).
* Latency: ``--presses`` hotkey presses (the push +x key, ``L``) in the page during a take; time from the Playwright
  key press to the first physics step applying the new push (same process, same clock), and the
  server-side part (command received → applied), and the legs before it: Playwright call → the page's own
  capture listener (``call_to_page_handler``), page → server callback (``page_handler_to_server``). The
  drawn motion follows within one frame period.
* Gizmo latency: ``--drags`` real mouse drags of the probe gizmo's x arrow (camera aimed at the gizmo,
  the arrow's pixel projected from the camera the page reported) during a take; time from the Playwright
  mouse move to the first physics step applying the dragged offset, measured (with its legs) like the key
  latency.
* Software compositing: the key and gizmo latency again with chromium's compositor in software
  (``--disable-gpu``, :data:`SOFTWARE_COMPOSITING_FLAGS`), and the ratios of the default's medians to it.
* Memory: repeated takes (discarded) and autonomous runs for ``--soak-s`` seconds; RSS of this process
  (server + studio, the browser excluded) after the first cycle and at the end (target growth <= 50 MB).

Medians over repeats; one JSON document on stdout. ``--soak-s 1800`` is the 30-minute studio session.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import statistics
import sys
import tempfile
import time
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import psutil

from benchmarks.browser import (
    CHROMIUM,
    CHROMIUM_FLAGS,
    SOFTWARE_COMPOSITING_FLAGS,
    aim_at_gizmo,
    gizmo_arrow_px,
    wait_for,
)

if TYPE_CHECKING:
    from playwright.sync_api import Page

    from server.services import Services
    from web.autonomous_tab import AutonomousTab, InsertionTask
    from web.probe_tab import ProbeTab
    from web.probe_take import OperatorInput, ProbeTake
    from web.studio import Studio

#: Browser viewport; software WebGL cost grows with its area (this machine has no GPU).
VIEWPORT = (1024, 640)
TARGETS = {"realtime_factor_min": 1.0, "scene_hz_min": 30.0, "latency_ms_max": 100.0, "memory_growth_mb_max": 50.0}
#: Poll period of the take's recorded time, s: each end of the recording-only interval is known to this.
RECORDING_POLL_S = 0.01


#: Page-side input clock: the epoch ms at which the page's capture listener saw each keydown/pointermove.
_INPUT_CLOCK_JS = """() => {
  window.__inputClock = [];
  for (const type of ['keydown', 'pointermove']) {
    window.addEventListener(type, () => window.__inputClock.push([type, performance.timeOrigin + performance.now()]), true);
  }
}"""
#: ``time.time() - time.perf_counter()``: turns the studio's perf_counter stamps into the page's epoch clock.
_EPOCH_MINUS_PERF_S = time.time() - time.perf_counter()


def _page_event_s(page: Page, event_type: str) -> float | None:
    """perf_counter time (s) at which the page first handled ``event_type`` since the last call; None if never."""
    events = page.evaluate("() => window.__inputClock.splice(0)")
    first = next((stamp for kind, stamp in events if kind == event_type), None)
    return None if first is None else first / 1000.0 - _EPOCH_MINUS_PERF_S


def _legs_ms(legs: dict[str, list[float]]) -> dict[str, float]:
    return {f"{name}_ms_median": 1e3 * statistics.median(values) for name, values in legs.items() if values}


def _services(data_dir: Path) -> Services:
    from server.db.migrate import upgrade
    from server.services import Services
    from server.settings import Settings

    # pydantic-settings' private ``_env_file`` is invisible to mypy without the pydantic plugin.
    settings = Settings(_env_file=None, data_dir=data_dir, dask_scheduler="threads")  # type: ignore[call-arg]
    services = Services(settings)
    upgrade(services.db.engine)
    services.start()
    return services


def _model_id(services: Services, seed: int) -> str:
    """A small LVQ fitted on separable synthetic features (the soak needs any model, not a good one)."""
    from learning.lvq import LVQClassifier

    rng = np.random.default_rng(seed)
    y = np.repeat(np.arange(1, 19), 20)
    X = rng.normal(0.0, 5.0, size=(18, 5))[y - 1] + rng.normal(0.0, 0.3, size=(len(y), 5))
    model = LVQClassifier(n_prototypes=18, max_epochs=5, random_state=seed).fit(X, y)
    model_id: str = services.models.store(model, name="bench lvq", origin="training").id
    return model_id


class _NullSink:
    """Discards rows: the baseline measures the cell and the take loop, not storage."""

    def append(self, chunk: object) -> None:
        pass

    def finish(self, result: object) -> None:
        pass

    def abort(self, reason: str) -> None:
        pass


def headless_rtf(take_s: float, case: int = 1) -> float:
    """Real-time factor of the same probe take run unpaced in a runner with no server and no browser."""
    from sim.catalog import get_line
    from sim.conditions import PAPER_CONDITIONS
    from sim.episode import Episode
    from sim.protocol import ProbeProtocol
    from web.cell_runner import CellRunner
    from web.probe_take import OperatorInput, ProbeTake

    protocol = ProbeProtocol(duration_s=take_s)
    runner = CellRunner(Episode(get_line("A"), PAPER_CONDITIONS[1], seed=0))
    runner.start()
    try:
        operator = OperatorInput(protocol.push_amplitude_mm / 1000)
        operator.set_axis("x", -1)
        operator.set_axis("z", -1)
        job = ProbeTake(get_line("A"), case, protocol=protocol, operator=operator, sink=_NullSink(), countdown_s=0.0)
        job.rate_factor = None  # type: ignore[assignment]  # None: unpaced (CellRunner), ProbeTake declares float
        runner.submit(job)
        wait_for(lambda: job.phase == "recording", 60, "recording")
        sim0, wall0 = runner.stats.sim_time_s, time.perf_counter()
        wait_for(lambda: job.phase != "recording", 600, "the end of the take")
        return (runner.stats.sim_time_s - sim0) / (time.perf_counter() - wall0)
    finally:
        runner.stop()


def _cpu_s() -> tuple[float, float]:
    """CPU seconds used so far by this process (server + studio) and by its children (the browser)."""
    me = psutil.Process()
    children = 0.0
    for child in me.children(recursive=True):
        try:
            times = child.cpu_times()
            children += times.user + times.system
        except psutil.Error:
            continue
    times = me.cpu_times()
    return times.user + times.system, children


def _started(studio: Studio) -> tuple[ProbeTab, AutonomousTab]:
    """The probe and autonomous tabs of a started studio."""
    assert studio.probe is not None and studio.autonomous is not None, "Studio.start builds the tabs"
    return studio.probe, studio.autonomous


def _push_applied(op: OperatorInput, changed_before: float | None) -> bool:
    return op.changed_at != changed_before and op.moved_at is not None


def _take_settled(probe: ProbeTab, job: ProbeTake) -> bool:
    return probe.pending_review is not None or job.phase in ("incomplete", "failed")


def _run_finished(tab: AutonomousTab, run: InsertionTask) -> bool:
    return tab.task is run and (run.result is not None or run.error is not None)


def _rtf_resolution(take_s: float) -> float:
    """How far below 1 a paced take's recording-only real-time factor can read from measurement alone: one
    poll period and one pacing batch (``web.cell_runner.PACE_EVERY_STEPS`` 1 ms steps) over ``take_s``."""
    from web.cell_runner import PACE_EVERY_STEPS

    return (RECORDING_POLL_S + PACE_EVERY_STEPS * 1e-3) / take_s


def measure_take(studio: Studio, case: int) -> dict[str, float]:
    """Real-time factor, scene rate and CPU shares over the recording phase of one take.

    Two real-time factors: ``realtime_factor`` (simulated time over the wall time from the poll that saw
    recording start to the poll that saw it end: it includes the end-of-take bookkeeping, the result
    built and stored before the phase changes, and up to two poll periods) and ``recording_realtime_factor``
    (the take's recorded simulated time over the wall time between the first and the last poll at which it
    still advanced: recording only).
    """
    probe, _ = _started(studio)
    assert studio.runner is not None, "Studio.start builds the runner"
    job = probe.start_take(case)
    wait_for(lambda: job.phase == "recording", 60, "recording")
    stats = studio.runner.stats
    sim0, wall0, frames0 = stats.sim_time_s, time.perf_counter(), stats.frames
    recorded0, dropped0 = job.recorded_s, stats.pace_dropped_s
    cpu0, browser0 = _cpu_s()
    advanced = (wall0, recorded0)  # (wall, recorded_s) at the last poll that saw the recorded time advance
    while job.phase == "recording":
        time.sleep(RECORDING_POLL_S)
        recorded = job.recorded_s
        if recorded > advanced[1]:
            advanced = (time.perf_counter(), recorded)
        if time.perf_counter() - wall0 > 600:
            raise TimeoutError("timed out waiting for the end of the take")
    wall = time.perf_counter() - wall0
    cpu1, browser1 = _cpu_s()
    result = {
        "realtime_factor": (stats.sim_time_s - sim0) / wall,
        "recording_realtime_factor": (advanced[1] - recorded0) / (advanced[0] - wall0),
        "pace_dropped_s": stats.pace_dropped_s - dropped0,
        "scene_hz": (stats.frames - frames0) / wall,
        "studio_cpu_cores": (cpu1 - cpu0) / wall,
        "browser_cpu_cores": (browser1 - browser0) / wall,
    }
    wait_for(lambda: probe.pending_review is not None or job.phase != "done", 60, "the review")
    probe.review("Discard")
    return result


def measure_latency(studio: Studio, page: Page, presses: int) -> dict[str, float]:
    """Hotkey press in the browser → first physics step applying it, during a take."""
    from web.probe_tab import HOTKEYS

    key = next(key for _label, key, axis, sign in HOTKEYS if (axis, sign) == ("x", 1)).lower()
    probe, _ = _started(studio)
    assert studio.runner is not None and studio.context is not None, "Studio.start builds runner and context"
    job = probe.start_take(9)
    wait_for(lambda: job.phase == "recording", 60, "recording")
    page.evaluate(_INPUT_CLOCK_JS)
    total: list[float] = []
    server_side: list[float] = []
    legs: dict[str, list[float]] = {"call_to_page_handler": [], "page_handler_to_server": []}
    for _ in range(presses):
        op = probe.operator
        before = op.changed_at
        _page_event_s(page, "keydown")
        t0 = time.perf_counter()
        page.keyboard.press(key)
        wait_for(partial(_push_applied, op, before), 30, "the push to apply")
        moved_at, changed_at = op.moved_at, op.changed_at
        assert moved_at is not None and changed_at is not None, "_push_applied waited for both"
        total.append(moved_at - t0)
        server_side.append(moved_at - changed_at)
        handled = _page_event_s(page, "keydown")
        if handled is not None:
            legs["call_to_page_handler"].append(handled - t0)
            legs["page_handler_to_server"].append(changed_at - handled)
        time.sleep(0.2)
    studio.context.back_to_idle()
    wait_for(lambda: job.phase not in ("countdown", "recording"), 30, "the take to stop")
    return {
        "keypress_to_motion_ms_median": 1e3 * statistics.median(total),
        "keypress_to_motion_ms_max": 1e3 * max(total),
        "server_side_ms_median": 1e3 * statistics.median(server_side),
        **_legs_ms(legs),
        "frame_period_ms": 1e3 / studio.runner.frame_rate_hz,
    }


def measure_gizmo_latency(studio: Studio, page: Page, drags: int) -> dict[str, float]:
    """Real mouse drag of the gizmo's x arrow in the page → first physics step applying it, during a take.

    Each drag re-aims the camera at the gizmo (the clamp travels with the line), goes down on the arrow and
    times one mouse move of 1 mm of travel (alternately −x and back to 0) until the physics applies it.
    A drag not applied within 30 s missed the arrow: it is counted in ``missed_drags``, not timed.
    """
    probe, _ = _started(studio)
    assert studio.runner is not None and studio.context is not None, "Studio.start builds runner and context"
    holder = studio.context.control.lock.holder
    assert holder is not None and studio.server is not None, "the page holds control of a started studio"
    client = studio.server.get_clients()[holder]
    take_s = probe.protocol.duration_s
    probe.set_take_duration(max(take_s, 20.0 * drags))  # outlasts every drag on a loaded machine; stopped after
    case = next(k for k in range(1, 19) if probe.protocol.case(k).dx and not probe.protocol.case(k).dz)
    job = probe.start_take(case)
    wait_for(lambda: job.phase == "recording", 60, "recording")
    page.evaluate(_INPUT_CLOCK_JS)
    total: list[float] = []
    server_side: list[float] = []
    legs: dict[str, list[float]] = {"call_to_page_handler": [], "page_handler_to_server": []}
    missed = 0
    for i in range(drags):
        aim_at_gizmo(studio, client)
        op = probe.operator
        start, direction, per_mm = gizmo_arrow_px(studio, client, page, "x")
        page.mouse.move(*start)
        page.wait_for_timeout(200)
        page.mouse.down()
        before = op.changed_at
        _page_event_s(page, "pointermove")
        t0 = time.perf_counter()
        page.mouse.move(*(start + direction * per_mm * (-1.0 if i % 2 == 0 else 1.0)))
        try:
            wait_for(partial(_push_applied, op, before), 30, "the drag to apply")
        except TimeoutError:  # the mouse missed the arrow (the browser drew it elsewhere): counted, not timed
            missed += 1
            continue
        finally:
            page.mouse.up()
        moved_at, changed_at = op.moved_at, op.changed_at
        assert moved_at is not None and changed_at is not None, "_push_applied waited for both"
        total.append(moved_at - t0)
        server_side.append(moved_at - changed_at)
        handled = _page_event_s(page, "pointermove")
        if handled is not None:
            legs["call_to_page_handler"].append(handled - t0)
            legs["page_handler_to_server"].append(changed_at - handled)
        time.sleep(0.2)
    studio.context.back_to_idle()
    wait_for(lambda: job.phase not in ("countdown", "recording"), 30, "the take to stop")
    probe.set_take_duration(take_s)
    if not total:
        raise TimeoutError(f"none of {drags} gizmo drags applied")
    return {
        "gizmo_drag_to_motion_ms_median": 1e3 * statistics.median(total),
        "gizmo_drag_to_motion_ms_max": 1e3 * max(total),
        "server_side_ms_median": 1e3 * statistics.median(server_side),
        **_legs_ms(legs),
        "drags": drags,
        "missed_drags": missed,
    }


def soak(studio: Studio, services: Services, model_id: str, soak_s: float) -> dict[str, float]:
    """Alternate a discarded take and a short autonomous run; RSS after the first cycle and at the end."""
    process = psutil.Process()
    probe, tab = _started(studio)
    assert studio.runner is not None, "Studio.start builds the runner"
    runner = studio.runner
    tab.refresh()
    tab.speed_dropdown.value = "as fast as possible"  # type: ignore[misc]  # viser: setter defined apart from the getter
    start = time.monotonic()
    cycles, rss_max = 0, 0.0
    rss_first: float | None = None
    while cycles == 0 or time.monotonic() - start < soak_s:
        job = probe.start_take(1 + cycles % 18)
        wait_for(partial(_take_settled, probe, job), 600, "take")
        probe.review("Discard")
        run = tab.start_run(model_id=model_id, max_time_s=3.0)
        wait_for(partial(_run_finished, tab, run), 600, "run")
        wait_for(lambda: runner.current_task == "idle", 60, "idle")
        cycles += 1
        rss = process.memory_info().rss / 2**20
        rss_max = max(rss_max, rss)
        if rss_first is None:
            rss_first = rss
    rss_end = process.memory_info().rss / 2**20
    assert rss_first is not None, "the loop runs at least one cycle"
    return {
        "cycles": cycles,
        "soak_s": time.monotonic() - start,
        "rss_after_first_cycle_mb": rss_first,
        "rss_end_mb": rss_end,
        "rss_max_mb": rss_max,
        "growth_mb": rss_end - rss_first,
        "stored_runs": services.runs.list(limit=1).total,
    }


def _operator_page(playwright: Any, studio: Studio, flags: list[str]) -> tuple[Any, Page]:
    """A chromium launched with ``flags``, its page on the studio holding control."""
    browser = playwright.chromium.launch(executable_path=CHROMIUM, headless=True, args=flags)
    page = browser.new_page(viewport={"width": VIEWPORT[0], "height": VIEWPORT[1]})
    page.goto(studio.url)
    page.get_by_role("button", name="Take control").click(timeout=120_000)
    page.get_by_text("You operate the cell.").wait_for(timeout=60_000)
    return browser, page


def run(
    take_s: float, repeats: int, presses: int, soak_s: float, soak_take_s: float, seed: int, drags: int = 10
) -> dict[str, Any]:
    from playwright.sync_api import sync_playwright

    from web.studio import Studio

    loads = [os.getloadavg()[0]]
    with tempfile.TemporaryDirectory() as tmp:
        services = _services(Path(tmp) / "data")
        model_id = _model_id(services, seed)
        baseline = statistics.median(headless_rtf(take_s) for _ in range(repeats))
        studio = Studio(services, host="127.0.0.1", port=0, take_duration_s=take_s, countdown_s=0.5).start()
        try:
            with sync_playwright() as p:
                browser, page = _operator_page(p, studio, CHROMIUM_FLAGS)
                takes = [measure_take(studio, case) for case in range(1, repeats + 1)]
                latency = measure_latency(studio, page, presses)
                gizmo_latency = measure_gizmo_latency(studio, page, drags)
                browser.close()
                browser, page = _operator_page(p, studio, SOFTWARE_COMPOSITING_FLAGS)
                software_latency = measure_latency(studio, page, presses)
                software_gizmo_latency = measure_gizmo_latency(studio, page, drags)
                _started(studio)[0].set_take_duration(soak_take_s)
                memory = soak(studio, services, model_id, soak_s)
                browser.close()
        finally:
            studio.stop()
            services.close()
    load_start = loads[0]
    rtf = statistics.median(t["realtime_factor"] for t in takes)
    hz = statistics.median(t["scene_hz"] for t in takes)
    return {
        "take_s": take_s,
        "repeats": repeats,
        "browsers": 1,
        "recording": {
            "realtime_factor_median": rtf,
            "realtime_factor_min": min(t["realtime_factor"] for t in takes),
            "recording_realtime_factor_median": statistics.median(t["recording_realtime_factor"] for t in takes),
            "recording_realtime_factor_min": min(t["recording_realtime_factor"] for t in takes),
            "pace_dropped_s_max": max(t["pace_dropped_s"] for t in takes),
            "recording_realtime_factor_resolution": _rtf_resolution(take_s),
            "scene_hz_median": hz,
            "scene_hz_min": min(t["scene_hz"] for t in takes),
            "headless_realtime_factor_baseline": baseline,
            "studio_vs_headless": rtf / baseline,
            "studio_cpu_cores_median": statistics.median(t["studio_cpu_cores"] for t in takes),
            "browser_cpu_cores_median": statistics.median(t["browser_cpu_cores"] for t in takes),
        },
        "machine": {
            "cpus": os.cpu_count(),
            "loadavg_1min_start": load_start,
            "loadavg_1min_end": os.getloadavg()[0],
            "viewport": list(VIEWPORT),
        },
        "latency": latency,
        "gizmo_latency": gizmo_latency,
        "software_compositing": {
            "latency": software_latency,
            "gizmo_latency": software_gizmo_latency,
            "keypress_ratio": latency["keypress_to_motion_ms_median"]
            / software_latency["keypress_to_motion_ms_median"],
            "gizmo_ratio": gizmo_latency["gizmo_drag_to_motion_ms_median"]
            / software_gizmo_latency["gizmo_drag_to_motion_ms_median"],
        },
        "memory": memory,
        "targets": TARGETS,
        "meets": {
            "realtime_factor": min(t["realtime_factor"] for t in takes) >= TARGETS["realtime_factor_min"],
            "recording_realtime_factor": min(t["recording_realtime_factor"] for t in takes)
            >= TARGETS["realtime_factor_min"],
            # A paced cell runs at most at real time: it keeps real time when no stall was given up and the
            # recording-only factor is 1 within what the interval's ends are known to (a poll and a pacing batch).
            "keeps_real_time": max(t["pace_dropped_s"] for t in takes) == 0.0
            and min(t["recording_realtime_factor"] for t in takes) >= 1.0 - _rtf_resolution(take_s),
            "scene_hz": min(t["scene_hz"] for t in takes) >= TARGETS["scene_hz_min"],
            "keypress_latency": latency["keypress_to_motion_ms_median"] <= TARGETS["latency_ms_max"],
            "gizmo_latency": gizmo_latency["gizmo_drag_to_motion_ms_median"] <= TARGETS["latency_ms_max"],
            "memory": memory["growth_mb"] <= TARGETS["memory_growth_mb_max"],
        },
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_studio", description=__doc__.split("\n\n")[0])
    parser.add_argument("--take-s", type=float, default=20.0, help="recorded seconds per measured take")
    parser.add_argument("--repeats", type=int, default=3, help="measured takes (median)")
    parser.add_argument("--presses", type=int, default=10, help="hotkey presses for the latency")
    parser.add_argument("--drags", type=int, default=10, help="gizmo mouse drags for the gizmo latency")
    parser.add_argument("--soak-s", type=float, default=120.0, help="memory soak duration, s (1800 = 30 min)")
    parser.add_argument("--soak-take-s", type=float, default=2.0, help="recorded seconds per soak take")
    parser.add_argument("--seed", type=int, default=0, help="seed of the soak model")
    parser.add_argument("--json", action="store_true", help="compact one-line JSON")
    args = parser.parse_args(argv)
    # viser prints its banner on stdout; keep stdout for the JSON document only.
    with contextlib.redirect_stdout(sys.stderr):
        result = run(args.take_s, args.repeats, args.presses, args.soak_s, args.soak_take_s, args.seed, args.drags)
    json.dump(result, sys.stdout, indent=None if args.json else 2)
    print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
