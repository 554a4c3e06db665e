"""The studio in a real browser: probe a case with the hotkeys, an autonomous run, view-only watchers."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import httpx
import pytest

from tests.e2e.conftest import shot
from tests.wait import wait_until

pytestmark = [pytest.mark.e2e, pytest.mark.slow]
DOCS_SCREENSHOT = Path(__file__).resolve().parents[2] / "docs" / "studio.png"


def take_control(page) -> None:
    page.get_by_role("button", name="Take control").click()
    page.get_by_text("You operate the cell.").wait_for(timeout=30_000)


def release(page) -> None:
    page.get_by_role("button", name="Release").click()
    page.get_by_text("Nobody operates the cell.").wait_for(timeout=30_000)


def test_record_a_probe_case_with_hotkeys_and_see_it_through_the_api(open_studio, stack):
    page = open_studio()
    take_control(page)
    page.get_by_role("button", name="Record case").click()
    # Case 1 = push −x, push −z: J and K (not viser's camera keys), pressed during the countdown.
    page.keyboard.press("j")
    page.keyboard.press("k")
    page.get_by_text("push x: −").first.wait_for(timeout=30_000)
    page.get_by_text("Keep, discard or re-record?").wait_for(timeout=90_000)
    shot(page, "probe_review")
    page.get_by_role("button", name="Keep").click()
    page.get_by_text("1/18").first.wait_for(timeout=30_000)
    listing = httpx.get(f"{stack['api']}/api/recordings", params={"case": 1}).json()
    items = listing["items"] if isinstance(listing, dict) else listing
    human = [r for r in items if r["operator"] == "human" and r["status"] == "complete"]
    assert len(human) == 1
    recording = human[0]
    assert recording["n_samples"] == stack["studio"].probe.protocol.samples_per_case
    # With the hotkeys held the operator's motion matches the case after the ramp: not everything is flagged.
    assert recording["n_flagged"] < recording["n_samples"]
    release(page)


def test_autonomous_run_shows_its_result_banner(open_studio, stack):
    page = open_studio()
    take_control(page)
    page.get_by_role("tab", name="Autonomous").click()
    page.get_by_role("button", name="Refresh models and runs").click()
    wait_until(
        lambda: stack["model_id"] in stack["studio"].autonomous.model_dropdown.value,
        timeout_s=30,
        what="the model in the dropdown",
    )
    page.get_by_role("button", name="Run insertion").click()
    page.get_by_text("Running").first.wait_for(timeout=30_000)
    page.wait_for_timeout(1500)
    path = shot(page, "autonomous_running")
    if os.environ.get("LIVELINE_UPDATE_DOCS") == "1":  # refresh the README picture only when asked
        shutil.copyfile(path, DOCS_SCREENSHOT)
    banner = page.get_by_text("run stored as")
    banner.wait_for(timeout=90_000)
    shot(page, "autonomous_result")
    stack["studio"].autonomous.run_done.result(timeout=30)  # the banner is set just before the id
    run_id = stack["studio"].autonomous.last_run_id
    run = httpx.get(f"{stack['api']}/api/runs/{run_id}").json()
    assert run["mode"] == "live" and run["event"]
    text = page.get_by_text("decisions").first.inner_text()
    assert ("INSERTED" in text) == bool(run["success"])
    release(page)


def test_second_browser_is_view_only_while_the_first_holds_control(open_studio, stack):
    first, second = open_studio(), open_studio()
    take_control(first)
    second.get_by_text("View only").first.wait_for(timeout=30_000)
    assert second.get_by_role("button", name="Take control").is_disabled()
    task_before = stack["studio"].runner.current_task
    second.get_by_role("button", name="Record case").click()
    second.get_by_text("Take control first").first.wait_for(timeout=30_000)
    shot(second, "watcher_view_only")
    assert stack["studio"].runner.current_task == task_before == "idle"
    release(first)
    second.get_by_role("button", name="Take control").wait_for(timeout=30_000)
    assert not second.get_by_role("button", name="Take control").is_disabled()
