"""The studio's own scripts in viser's page: served by the studio, referenced from viser's ``index.html``.

viser's client is a prebuilt bundle with no hook for page scripts, so :func:`with_page_scripts` wraps
viser's ``process_request`` (the HTTP side of its websocket server, see :mod:`web.guard`): it answers
``GET`` :data:`SCRIPT_PATH` with the files of :data:`SCRIPTS`, and adds a ``<script>`` tag for each right
after ``<head>`` of the page, so that they run before viser's bundle. The scripts are same-origin files (no
inline code, nothing from another host). Today there is one:

- ``pointer_forward.js``: while a mouse button is held, pointer moves reach the page as soon as the input
  arrives instead of with the next animation frame (its header says how); a gizmo drag on a machine with
  a slow WebGL frame then moves the robot at once.
"""

from __future__ import annotations

import gzip
import http
import urllib.parse
from collections.abc import Callable
from importlib import resources
from typing import Any

from websockets.datastructures import Headers
from websockets.http11 import Request, Response

ProcessRequest = Callable[[Any, Request], Response | None]

#: URL folder of the studio's scripts; viser serves its own files from the root and ``/assets``.
SCRIPT_PATH = "/liveline-studio/"
#: Scripts added to the page, in order: file names under ``web/static``.
SCRIPTS = ("pointer_forward.js",)
_PAGE_PATHS = ("/", "/index.html")


def _script(name: str) -> bytes:
    return resources.files("web").joinpath("static", name).read_bytes()


def _script_response(body: bytes) -> Response:
    headers = Headers(
        {
            "Content-Type": "application/javascript; charset=utf-8",
            "Content-Length": str(len(body)),
            "Cache-Control": "no-cache",
        }
    )
    return Response(http.HTTPStatus.OK.value, http.HTTPStatus.OK.phrase, headers, body)


def add_script_tags(page: bytes) -> bytes:
    """``page`` (UTF-8 HTML) with a ``<script src>`` per :data:`SCRIPTS` right after ``<head>``.

    Raises ValueError when the page has no ``<head>`` (viser changed its page: the studio must not serve a
    page without its scripts silently).
    """
    head = page.find(b"<head>")
    if head < 0:
        raise ValueError("viser's index.html has no <head> to add the studio's scripts to")
    tags = b"".join(f'<script src="{SCRIPT_PATH}{name}"></script>'.encode() for name in SCRIPTS)
    end = head + len(b"<head>")
    return page[:end] + tags + page[end:]


def _patched_page(response: Response, cache: dict[tuple[bytes, str], bytes]) -> Response:
    encoding = response.headers.get("Content-Encoding", "identity")
    served = bytes(response.body)  # viser's cached bytes: the same object every time, so hashed once
    key = (served, encoding)
    if key not in cache:
        page = gzip.decompress(served) if encoding == "gzip" else served
        patched = add_script_tags(page)
        cache[key] = gzip.compress(patched, mtime=0) if encoding == "gzip" else patched
    body = cache[key]
    headers = response.headers.copy()
    for name, value in (("Content-Length", str(len(body))), ("Cache-Control", "no-cache")):
        if name in headers:
            del headers[name]  # websockets' Headers adds a value on assignment; this one replaces it
        headers[name] = value
    return Response(response.status_code, response.reason_phrase, headers, body)


def with_page_scripts(inner: ProcessRequest | None) -> ProcessRequest:
    """``inner`` (viser's file server) serving :data:`SCRIPTS` and a page that loads them."""
    scripts = {f"{SCRIPT_PATH}{name}": _script(name) for name in SCRIPTS}
    cache: dict[tuple[bytes, str], bytes] = {}

    def process_request(connection: Any, request: Request) -> Response | None:
        path = urllib.parse.urlsplit(request.path).path
        if path in scripts:
            return _script_response(scripts[path])
        response = inner(connection, request) if inner is not None else None
        if response is not None and path in _PAGE_PATHS and response.status_code == http.HTTPStatus.OK:
            return _patched_page(response, cache)
        return response

    return process_request
