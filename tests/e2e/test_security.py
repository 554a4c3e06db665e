"""The studio's security in a real browser (Debian chromium through Playwright).

A page from another origin cannot open or drive the studio, the studio cannot be framed, a hostile
line-type name renders as text, the studio with a token opens only through its token URL (which becomes
an HttpOnly, SameSite=Strict cookie), and ``/docs`` renders with every non-loopback request aborted.
"""

from __future__ import annotations

import http.server
import threading
import urllib.parse
from collections.abc import Iterator

import pytest

from tests.e2e.conftest import free_port
from tests.server.api.test_api_line_types import CUSTOM
from tests.wait import wait_until
from web.guard import TOKEN_COOKIE

pytestmark = [pytest.mark.e2e, pytest.mark.slow]

XSS_NAME = '<iframe srcdoc="<script>top.document.title=1</script>">'
_ATTACK = """<!doctype html><html><head><title>attacker</title></head><body>
<iframe id="framed" src="{studio}"></iframe>
<script>
window.result = "pending";
const ws = new WebSocket("{ws}", ["{protocol}"]);
ws.onopen = () => {{ window.result = "open"; }};
ws.onerror = () => {{ if (window.result !== "open") window.result = "refused"; }};
ws.onclose = () => {{ if (window.result !== "open") window.result = "refused"; }};
</script></body></html>"""


@pytest.fixture(scope="module")
def attacker(stack) -> Iterator[int]:
    """A page on another port of 127.0.0.1 that tries to open the studio's websocket and to frame it."""
    import viser

    studio_url = stack["studio"].url
    port = urllib.parse.urlsplit(studio_url).port
    page = _ATTACK.format(studio=studio_url, ws=f"ws://127.0.0.1:{port}", protocol=f"viser-v{viser.__version__}")

    class Handler(http.server.BaseHTTPRequestHandler):
        def do_GET(self) -> None:
            body = page.encode()
            self.send_response(200)
            self.send_header("Content-Type", "text/html; charset=utf-8")
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, *args: object) -> None:
            pass

    server = http.server.ThreadingHTTPServer(("127.0.0.1", free_port()), Handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield server.server_address[1]
    server.shutdown()
    thread.join(timeout=10)


@pytest.mark.parametrize("origin_host", ["127.0.0.1", "localhost"])
def test_a_page_from_another_origin_cannot_connect_or_frame_the_studio(browser, stack, attacker, origin_host):
    studio = stack["studio"]
    context = browser.new_context()
    try:
        page = context.new_page()
        page.goto(f"http://{origin_host}:{attacker}/")
        result = wait_until(
            lambda: page.evaluate("window.result") if page.evaluate("window.result") != "pending" else None,
            timeout_s=30,
            what="the attacker's websocket to settle",
        )
        assert result == "refused"
        page.wait_for_load_state("load")
        # The framed studio is blocked (X-Frame-Options / frame-ancestors): Chromium shows its error page.
        framed = wait_until(
            lambda: next((f.url for f in page.frames if f is not page.main_frame and f.url != "about:blank"), None),
            timeout_s=30,
            what="the framed studio to settle",
        )
        assert framed.startswith("chrome-error://"), framed
        assert studio.server.get_clients() == {} and studio.context.control.lock.holder is None
    finally:
        context.close()


def test_a_hostile_line_type_name_renders_as_text(open_studio, stack):
    services, studio = stack["services"], stack["studio"]
    services.line_types.create(dict(CUSTOM, name=XSS_NAME))
    page = open_studio()
    title = page.title()
    studio.probe.load_line(XSS_NAME)
    studio.autonomous.refresh()
    studio.train.refresh()
    page.get_by_text("Progress 0/18").first.wait_for(timeout=30_000)
    page.get_by_text("iframe srcdoc", exact=False).first.wait_for(timeout=30_000)
    # The toast closes after 4 s, which a loaded machine can spend before a locator polls: an observer
    # installed first records every notification the page renders and any iframe ever inserted.
    page.evaluate(_WATCH_TOASTS)
    studio.context.notify(None, "Error", f"LineType {XSS_NAME} failed")
    page.wait_for_function("window.__toasts.some(t => t.includes('LineType'))", timeout=30_000)
    toasts = page.evaluate("window.__toasts")
    assert any("iframe srcdoc" in text for text in toasts), toasts  # the name's markup shown as characters
    assert page.evaluate("window.__iframes") == 0
    assert page.locator("iframe").count() == 0
    assert page.title() == title
    studio.probe.load_line("A")


_WATCH_TOASTS = """() => {
  window.__toasts = [];
  window.__iframes = 0;
  new MutationObserver((records) => {
    for (const record of records) for (const node of record.addedNodes) {
      if (!(node instanceof Element)) continue;
      if (node.tagName === "IFRAME" || node.querySelector("iframe")) window.__iframes += 1;
      const toast = node.matches(".mantine-Notification-root") ? node : node.querySelector(".mantine-Notification-root");
      if (toast) window.__toasts.push(toast.textContent);
    }
  }).observe(document.body, { childList: true, subtree: true });
}"""


def test_with_a_token_the_studio_opens_only_through_its_token_url(browser, tmp_path_factory):
    from server.db.migrate import upgrade
    from server.services import Services
    from tests.server.api_support import make_settings
    from web.studio import Studio

    services = Services(make_settings(tmp_path_factory.mktemp("token"), api_token="browser-token"))
    upgrade(services.db.engine)
    services.start()
    studio = Studio(services, host="127.0.0.1", port=0, frame_rate_hz=10.0).start()
    context = browser.new_context()
    try:
        port = studio.server.get_port()
        page = context.new_page()
        refused = page.goto(f"http://127.0.0.1:{port}/")
        assert refused is not None and refused.status == 401
        page.goto(studio.url)
        page.get_by_text("Take control").first.wait_for(timeout=60_000)
        assert "token" not in page.url
        (cookie,) = [c for c in context.cookies() if c["name"] == TOKEN_COOKIE]
        assert cookie["httpOnly"] and cookie["sameSite"] == "Strict"
        wait_until(lambda: len(studio.server.get_clients()) == 1, timeout_s=30, what="the browser to connect")
    finally:
        context.close()
        studio.stop()
        services.close()


def test_api_docs_render_offline(browser, stack):
    context = browser.new_context()
    try:
        page = context.new_page()
        blocked: list[str] = []

        def only_loopback(route) -> None:
            host = urllib.parse.urlsplit(route.request.url).hostname
            if host in ("127.0.0.1", "localhost"):
                route.continue_()
            else:
                blocked.append(route.request.url)
                route.abort()

        page.route("**/*", only_loopback)
        page.goto(f"{stack['api']}/docs")
        page.locator(".swagger-ui .info .title").get_by_text("LiveLine Studio").wait_for(timeout=60_000)
        assert page.locator(".opblock").count() > 10
        assert blocked == []
    finally:
        context.close()
