"""Real-browser fixtures: Services, the REST API (uvicorn) and the studio on free loopback ports, and
Debian's chromium driven by Playwright (``executable_path``, software WebGL flags; never ``playwright install``).

Screenshots go to ``tests/e2e/artifacts/`` (ignored by git). The studio's take and run durations are
shortened through its parameters so the suite stays fast.
"""

from __future__ import annotations

import shutil
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import uvicorn

from benchmarks.browser import CHROMIUM, SOFTWARE_COMPOSITING_FLAGS
from server.api import create_app
from tests.web.support import make_services, store_model

ARTIFACTS = Path(__file__).parent / "artifacts"


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@pytest.fixture(scope="module")
def stack(tmp_path_factory) -> Iterator[dict]:
    """Services + REST API + studio sharing one service layer, like ``liveline serve``."""
    if shutil.which(CHROMIUM) is None:
        pytest.skip("Debian chromium is not installed (.ci/run installs it)")
    from web.studio import Studio

    services = make_services(tmp_path_factory.mktemp("e2e"))
    model_id = store_model(services)
    api_port = free_port()
    server = uvicorn.Server(
        uvicorn.Config(create_app(services=services), host="127.0.0.1", port=api_port, log_level="warning")
    )
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    while not server.started:
        time.sleep(0.05)
    # Software WebGL on a shared 2-core machine: a lower scene rate keeps the pages responsive.
    studio = Studio(
        services, host="127.0.0.1", port=0, take_duration_s=1.5, countdown_s=2.0, run_max_time_s=4.0, frame_rate_hz=10.0
    ).start()
    try:
        yield {"services": services, "studio": studio, "api": f"http://127.0.0.1:{api_port}", "model_id": model_id}
    finally:
        studio.stop()
        server.should_exit = True
        thread.join(timeout=10)
        services.close()


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=SOFTWARE_COMPOSITING_FLAGS)
        yield browser
        browser.close()


@pytest.fixture
def open_studio(browser, stack):
    """Open a fresh browser context on the studio; closes every page it opened.

    ``open_studio(on_websocket=f)`` calls ``f(websocket)`` for the page's websockets, registered before the page
    loads (Playwright reports no socket that opened before its listener)."""
    contexts = []

    def _open(*, on_websocket=None):
        context = browser.new_context(viewport={"width": 1280, "height": 800})
        contexts.append(context)
        page = context.new_page()
        if on_websocket is not None:
            page.on("websocket", on_websocket)
        page.goto(stack["studio"].url)
        page.get_by_text("Take control").first.wait_for(timeout=60_000)
        # viser warns about software WebGL in a toast that would cover the cell in screenshots.
        # A dispatched click: no hit-test wait, which on a loaded machine can outlast the toast's animation.
        close = page.locator(".mantine-Notification-closeButton")
        if close.count():
            close.first.dispatch_event("click")
        return page

    yield _open
    for context in contexts:
        context.close()


def shot(page, name: str) -> Path:
    ARTIFACTS.mkdir(exist_ok=True)
    path = ARTIFACTS / f"{name}.png"
    page.screenshot(path=str(path))
    return path
