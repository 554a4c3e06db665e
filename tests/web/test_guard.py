"""The studio's handshake check: Host names, websocket Origin, the token and its cookie, a taken port.

Pure tests drive :class:`web.guard.StudioAccess` with handshake requests; the others open a real studio
and knock with raw websocket / HTTP clients.
"""

from __future__ import annotations

import socket
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st
from websockets.datastructures import Headers
from websockets.exceptions import InvalidStatus
from websockets.http11 import Request

from server.db.migrate import upgrade
from server.errors import Conflict, Invalid
from server.services import Services
from tests.server.api_support import make_settings
from tests.wait import wait_until
from tests.web.raw_client import SUBPROTOCOL, RawClient
from web.guard import TOKEN_COOKIE, StudioAccess

TOKEN = "s3cret-token"
PORT = 8080


def request(path: str = "/", *, websocket: bool = False, **headers: str) -> Request:
    values = {"Host": f"127.0.0.1:{PORT}", **{k.replace("_", "-"): v for k, v in headers.items()}}
    if websocket:
        values |= {"Upgrade": "websocket", "Connection": "Upgrade"}
    return Request(path, Headers(values))


# ---- Host ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("host", ["127.0.0.1", "127.0.0.1:8080", "localhost:1", "LOCALHOST", "[::1]:8080", "[::1]"])
def test_loopback_names_are_hosts_of_the_studio(host):
    assert StudioAccess().host_allowed(host)


@pytest.mark.parametrize(
    "host", ["evil.example", "evil.example:8080", "127.0.0.1.evil.example", "localhost.evil", "", None, "[::2]:80"]
)
def test_other_hosts_are_refused(host):
    assert not StudioAccess().host_allowed(host)


_LABEL = st.text(alphabet="abcdefghijklmnopqrstuvwxyz0123456789-", min_size=1, max_size=20)


@given(name=st.lists(_LABEL, min_size=1, max_size=4).map(".".join), port=st.integers(1, 65535))
def test_a_host_is_accepted_exactly_when_its_name_is_configured(name, port):
    """Ports never matter for Host; the name alone decides (DNS rebinding sends the attacker's name)."""
    plain, configured = StudioAccess(), StudioAccess(allowed_hosts=(name,))
    assert configured.host_allowed(f"{name}:{port}") and configured.host_allowed(name.upper())
    assert plain.host_allowed(f"{name}:{port}") == (name == "localhost")


def test_a_refused_host_gets_403_before_anything_else():
    refusal = StudioAccess(token=TOKEN).decide(
        request(Host="evil.example:8080", Cookie=f"{TOKEN_COOKIE}={TOKEN}"), PORT
    )
    assert refusal is not None and refusal.status_code == 403 and b"Host" in refusal.body


# ---- Origin ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("origin", [f"http://127.0.0.1:{PORT}", f"http://localhost:{PORT}", f"http://[::1]:{PORT}"])
def test_the_studios_own_origins_may_open_the_websocket(origin):
    assert StudioAccess().decide(request(websocket=True, Origin=origin), PORT) is None


@pytest.mark.parametrize(
    "origin",
    ["http://localhost:18990", "http://127.0.0.1:18990", "https://127.0.0.1:8080", "http://evil.example:8080", "null"],
)
def test_foreign_origins_are_refused_with_403(origin):
    refusal = StudioAccess().decide(request(websocket=True, Origin=origin), PORT)
    assert refusal is not None and refusal.status_code == 403 and b"Origin" in refusal.body


def test_an_allowlisted_origin_is_accepted():
    access = StudioAccess(extra_origins=("http://localhost:9000",))
    assert access.decide(request(websocket=True, Origin="http://localhost:9000"), PORT) is None
    assert access.decide(request(websocket=True, Origin="http://localhost:9001"), PORT) is not None


def test_settings_feed_the_rule():
    settings = make_settings(
        Path("/nonexistent"),
        allowed_hosts=["studio.lan"],
        studio_origins=["http://localhost:9000/"],
        api_token=TOKEN,
    )
    access = StudioAccess.from_settings(settings, bind_host="127.0.0.1")
    assert access.host_allowed("studio.lan:8080") and access.token == TOKEN
    assert access.origin_allowed("http://localhost:9000", PORT)
    assert access.origin_allowed("http://studio.lan:8080", PORT) and not access.origin_allowed(
        "http://studio.lan:1", PORT
    )


# ---- token -----------------------------------------------------------------------------------------------
def test_without_a_token_configured_nothing_is_asked():
    assert StudioAccess().decide(request(), PORT) is None


@pytest.mark.parametrize("path", ["/", "/?token=wrong", "/?token="])
def test_a_missing_or_wrong_token_gets_401(path):
    refusal = StudioAccess(token=TOKEN).decide(request(path), PORT)
    assert refusal is not None and refusal.status_code == 401


def test_the_first_visit_trades_the_token_for_a_strict_http_only_cookie():
    answer = StudioAccess(token=TOKEN).decide(request(f"/?token={TOKEN}&x=1"), PORT)
    assert answer is not None and answer.status_code == 303
    assert answer.headers["Location"] == "/?x=1"
    cookie = answer.headers["Set-Cookie"]
    assert cookie.startswith(f"{TOKEN_COOKIE}={TOKEN};") and "HttpOnly" in cookie and "SameSite=Strict" in cookie


def test_the_cookie_opens_pages_and_the_websocket_but_not_from_a_foreign_origin():
    access = StudioAccess(token=TOKEN)
    cookie = f"other=1; {TOKEN_COOKIE}={TOKEN}"
    assert access.decide(request("/assets/x.js", Cookie=cookie), PORT) is None
    assert access.decide(request(websocket=True, Cookie=cookie, Origin=f"http://127.0.0.1:{PORT}"), PORT) is None
    assert access.decide(request(websocket=True, Cookie=f"{TOKEN_COOKIE}=nope"), PORT).status_code == 401
    hostile = access.decide(request(websocket=True, Cookie=cookie, Origin="http://127.0.0.1:18990"), PORT)
    assert hostile is not None and hostile.status_code == 403


# ---- a real studio ---------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def token_studio(tmp_path_factory) -> Iterator:
    from web.studio import Studio

    services = Services(make_settings(tmp_path_factory.mktemp("guard"), api_token=TOKEN))
    upgrade(services.db.engine)
    services.start()
    studio = Studio(services, host="127.0.0.1", port=0, take_duration_s=1.0, countdown_s=0.2).start()
    yield studio
    studio.stop()
    services.close()


def raw_http(port: int, lines: list[str]) -> bytes:
    """Send one raw HTTP/1.1 request; the first response line and headers."""
    with socket.create_connection(("127.0.0.1", port), timeout=30) as sock:
        sock.sendall(("\r\n".join([*lines, "Connection: close", "", ""])).encode())
        data = b""
        while b"\r\n\r\n" not in data:
            chunk = sock.recv(4096)
            if not chunk:
                break
            data += chunk
    return data.split(b"\r\n\r\n")[0]


def nothing_changed(studio) -> None:
    assert studio.server.get_clients() == {}
    assert studio.context.control.lock.holder is None


def test_a_hostile_origin_cannot_open_the_studio_websocket_even_with_the_cookie(token_studio):
    port = token_studio.server.get_port()
    with pytest.raises(InvalidStatus) as refused:
        RawClient(port, origin="http://localhost:18990", headers={"Cookie": f"{TOKEN_COOKIE}={TOKEN}"})
    assert refused.value.response.status_code == 403
    nothing_changed(token_studio)


def test_a_wrong_host_is_refused_for_pages_and_websockets(token_studio):
    port = token_studio.server.get_port()
    cookie = f"Cookie: {TOKEN_COOKIE}={TOKEN}"
    page = raw_http(port, ["GET / HTTP/1.1", f"Host: rebind.evil.example:{port}", cookie])
    upgrade_head = raw_http(
        port,
        [
            "GET / HTTP/1.1",
            f"Host: rebind.evil.example:{port}",
            cookie,
            "Upgrade: websocket",
            "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==",
            "Sec-WebSocket-Version: 13",
            f"Sec-WebSocket-Protocol: {SUBPROTOCOL}",
        ],
    )
    assert page.startswith(b"HTTP/1.1 403") and upgrade_head.startswith(b"HTTP/1.1 403")
    nothing_changed(token_studio)


def test_without_the_token_neither_the_page_nor_the_websocket_opens(token_studio):
    port = token_studio.server.get_port()
    assert raw_http(port, ["GET / HTTP/1.1", f"Host: 127.0.0.1:{port}"]).startswith(b"HTTP/1.1 401")
    with pytest.raises(InvalidStatus) as refused:
        RawClient(port)
    assert refused.value.response.status_code == 401
    nothing_changed(token_studio)


def test_the_token_url_sets_the_cookie_and_the_cookie_opens_the_studio(token_studio):
    port = token_studio.server.get_port()
    assert token_studio.url == f"http://127.0.0.1:{port}/?token={TOKEN}"
    head = raw_http(port, [f"GET /?token={TOKEN} HTTP/1.1", f"Host: 127.0.0.1:{port}"]).decode()
    assert head.startswith("HTTP/1.1 303") and f"Set-Cookie: {TOKEN_COOKIE}={TOKEN}; Path=/; HttpOnly" in head
    page = raw_http(port, ["GET / HTTP/1.1", f"Host: localhost:{port}", f"Cookie: {TOKEN_COOKIE}={TOKEN}"])
    assert page.startswith(b"HTTP/1.1 200")
    with RawClient(port, origin=f"http://127.0.0.1:{port}", headers={"Cookie": f"{TOKEN_COOKIE}={TOKEN}"}) as client:
        client.announce()
        wait_until(lambda: len(token_studio.server.get_clients()) == 1, timeout_s=30, what="the client to register")
    wait_until(lambda: not token_studio.server.get_clients(), timeout_s=30, what="the client to leave")


def test_a_taken_port_fails_clearly_instead_of_moving(services):
    from web.studio import Studio

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        studio = Studio(services, host="127.0.0.1", port=port)
        with pytest.raises(Conflict) as error:
            studio.start()
    assert error.value.field == "studio_port" and "0 for any free port" in error.value.allowed
    assert str(port) in str(error.value) and studio.server is None


def test_a_non_loopback_studio_needs_a_token(services):
    from web.studio import Studio

    with pytest.raises(Invalid) as error:
        Studio(services, host="0.0.0.0", port=0).start()
    assert error.value.field == "host" and "LIVELINE_API_TOKEN" in error.value.allowed
