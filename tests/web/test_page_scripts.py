"""The studio's scripts in viser's page: tags after ``<head>``, the files served, the rest untouched.

Pure tests wrap a stand-in for viser's file server; the last ones fetch from a real studio with a token.
"""

from __future__ import annotations

import gzip
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from websockets.datastructures import Headers
from websockets.http11 import Request, Response

import web
from server.db.migrate import upgrade
from server.services import Services
from tests.server.api_support import make_settings
from web.guard import TOKEN_COOKIE
from web.page_scripts import SCRIPT_PATH, SCRIPTS, add_script_tags, with_page_scripts

PAGE = b"<!doctype html><html><head><title>Viser</title><script>bundle()</script></head><body></body></html>"
TAGS = b"".join(f'<script src="{SCRIPT_PATH}{name}"></script>'.encode() for name in SCRIPTS)


def response(body: bytes, *, status: int = 200, **headers: str) -> Response:
    values = {"Content-Type": "text/html; charset=utf-8", "Content-Length": str(len(body)), **headers}
    return Response(status, "OK" if status == 200 else "NOT FOUND", Headers(values), body)


def request(path: str, **headers: str) -> Request:
    return Request(path, Headers({"Host": "127.0.0.1:8080", **headers}))


def test_the_tags_go_right_after_head_so_they_run_before_vipers_bundle():
    patched = add_script_tags(PAGE)
    assert patched == PAGE.replace(b"<head>", b"<head>" + TAGS, 1)
    assert patched.index(TAGS) < patched.index(b"bundle()")


def test_a_page_without_head_is_an_error_not_a_page_without_its_scripts():
    with pytest.raises(ValueError, match="<head>"):
        add_script_tags(b"<html><body></body></html>")


@pytest.mark.parametrize("path", ["/", "/index.html", "/?x=1"])
def test_the_page_carries_the_tags_with_a_matching_length(path):
    serve = with_page_scripts(lambda connection, req: response(PAGE))
    out = serve(None, request(path))
    assert out is not None and out.body == add_script_tags(PAGE)
    assert out.headers.get_all("Content-Length") == [str(len(out.body))]
    assert out.headers["Content-Type"] == "text/html; charset=utf-8"


def test_a_gzipped_page_stays_gzipped_with_the_tags_inside():
    serve = with_page_scripts(lambda connection, req: response(gzip.compress(PAGE), **{"Content-Encoding": "gzip"}))
    out = serve(None, request("/", **{"Accept-Encoding": "gzip"}))
    assert out is not None and out.headers["Content-Encoding"] == "gzip"
    assert gzip.decompress(out.body) == add_script_tags(PAGE)
    assert out.headers.get_all("Content-Length") == [str(len(out.body))]


def test_each_script_is_served_from_the_package_without_asking_viser():
    asked: list[str] = []
    serve = with_page_scripts(lambda connection, req: asked.append(req.path))
    for name in SCRIPTS:
        out = serve(None, request(f"{SCRIPT_PATH}{name}"))
        assert out is not None and out.status_code == 200
        assert out.headers["Content-Type"].startswith("application/javascript")
        assert b"pointerrawupdate" in out.body
    assert asked == []


def test_everything_else_is_vipers_answer_unchanged():
    asset = response(b"body{}", **{"Content-Type": "text/css"})
    missing = response(b"", status=404)
    answers = {"/assets/index.css": asset, "/nope.html": missing, "/index.html": missing}
    serve = with_page_scripts(lambda connection, req: answers.get(req.path))
    assert serve(None, request("/assets/index.css")) is asset
    assert serve(None, request("/index.html")) is missing  # a failed page is not patched
    assert serve(None, request(f"{SCRIPT_PATH}other.js")) is None  # only the listed scripts
    # A websocket handshake: viser answers None and the connection upgrades.
    assert serve(None, request("/", Upgrade="websocket", Connection="Upgrade")) is None


# ---- through a real studio ------------------------------------------------------------------------------
TOKEN = "page-scripts-token"


@pytest.fixture(scope="module")
def studio(tmp_path_factory) -> Iterator:
    from web.studio import Studio

    services = Services(make_settings(tmp_path_factory.mktemp("page"), api_token=TOKEN))
    upgrade(services.db.engine)
    services.start()
    studio = Studio(services, host="127.0.0.1", port=0, take_duration_s=1.0, countdown_s=0.2).start()
    yield studio
    studio.stop()
    services.close()


def test_the_studio_page_loads_the_script_and_the_script_needs_the_token(studio):
    base = f"http://127.0.0.1:{studio.server.get_port()}"
    script = f"{base}{SCRIPT_PATH}{SCRIPTS[0]}"
    with httpx.Client(timeout=30) as client:
        assert client.get(script).status_code == 401  # the access check runs first, for scripts too
    with httpx.Client(timeout=30, cookies={TOKEN_COOKIE: TOKEN}) as client:
        page = client.get(f"{base}/")
        served = client.get(script)
    assert page.status_code == 200 and TAGS in page.content
    assert page.content.index(TAGS) < page.content.index(b"<script data-p=")  # before viser's bundle
    assert served.status_code == 200 and served.headers["X-Frame-Options"] == "DENY"
    assert served.content == (Path(web.__file__).parent / "static" / SCRIPTS[0]).read_bytes()
