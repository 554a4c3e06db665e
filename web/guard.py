"""Who may open the studio: the HTTP and websocket handshake check in front of viser.

viser has no authentication and accepts websocket connections from any ``Origin``, so any page in the
operator's browser could drive the cell. :class:`StudioAccess` decides every request viser's server sees,
before viser serves a file or opens a websocket:

- ``Host`` must be a configured name (127.0.0.1, localhost, ::1, the bind host and ``allowed_hosts``):
  anything else is a DNS-rebinding attempt (403).
- a websocket handshake's ``Origin``, when present, must be the studio's own (``http://<allowed host>:<bound
  port>``) or one of ``extra_origins`` (403). Browsers always send ``Origin`` on websockets; a client
  without one is not a browser page and is stopped by the token instead.
- with a token configured, every request carries it: ``?token=<token>`` on the first URL answers with a
  redirect that sets it as an ``HttpOnly; SameSite=Strict`` cookie (as notebook servers do), and later
  requests (the page, its assets, the websocket) send the cookie (401 otherwise).
- every file served carries :data:`SECURITY_HEADERS` (no framing by other pages).

:func:`open_guarded_server` starts a ``viser.ViserServer`` with that check wrapped around viser's own
``process_request`` hook (viser calls ``websockets.asyncio.server.serve(..., process_request=...)`` in
``viser/infra/_infra.py``; the hook is wrapped, viser is not forked) and refuses a port other than the
one asked for (viser silently binds the next free one). Behind the check, the same hook serves the studio's
own page scripts (:mod:`web.page_scripts`).
"""

from __future__ import annotations

import http
import ipaddress
import secrets
import threading
import urllib.parse
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import viser
import websockets.asyncio.server
from websockets.datastructures import Headers
from websockets.http11 import Request, Response

from server.api.security import LOOPBACK_HOSTS, TOKEN_QUERY, allowed_host_names, is_loopback_name
from server.errors import Conflict, Invalid
from web.page_scripts import with_page_scripts

#: Cookie that carries the studio token after the first ``?token=`` visit.
TOKEN_COOKIE = "liveline_studio_token"
#: Headers added to every file the studio serves: no framing, no MIME sniffing, no referrer.
SECURITY_HEADERS = {
    "X-Frame-Options": "DENY",
    "Content-Security-Policy": "frame-ancestors 'none'",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
}

ProcessRequest = Callable[[Any, Request], Response | None]


def _host_name(value: str) -> str:
    """The name part of a ``Host`` header or of a URL's netloc, lower case, without brackets or port."""
    value = value.strip().lower()
    if value.startswith("["):
        return value[1 : value.find("]")] if "]" in value else value
    if value.count(":") == 1:
        return value.rsplit(":", 1)[0]
    return value


def _normalise_name(name: str) -> str:
    name = name.strip().lower().strip("[]")
    try:
        return str(ipaddress.ip_address(name))
    except ValueError:
        return name


@dataclass(frozen=True)
class StudioAccess:
    """The access rule of one studio (immutable; thread-safe).

    Attributes:
        allowed_hosts: names accepted in ``Host`` (and as the host of the studio's own origin), in
            addition to :data:`LOOPBACK_HOSTS`.
        extra_origins: further ``scheme://host[:port]`` origins allowed to open the websocket.
        token: required on every request when non-empty (``?token=`` once, then the cookie).
    """

    allowed_hosts: tuple[str, ...] = ()
    extra_origins: tuple[str, ...] = ()
    token: str = ""
    _names: frozenset[str] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        names = {_normalise_name(n) for n in (*LOOPBACK_HOSTS, *self.allowed_hosts) if n.strip()}
        object.__setattr__(self, "_names", frozenset(names))

    @classmethod
    def from_settings(cls, settings: Any, *, bind_host: str) -> StudioAccess:
        """The rule from ``server.settings.Settings``: its host names (``allowed_host_names``), its
        ``studio_origins`` and its ``api_token``."""
        return cls(
            allowed_hosts=tuple(allowed_host_names(settings, bind_host=bind_host)),
            extra_origins=tuple(o.rstrip("/").lower() for o in settings.studio_origins),
            token=settings.api_token or "",
        )

    def host_allowed(self, host_header: str | None) -> bool:
        """True if the ``Host`` header names this studio (any port)."""
        return bool(host_header) and _normalise_name(_host_name(host_header or "")) in self._names

    def origin_allowed(self, origin: str, port: int) -> bool:
        """True if ``origin`` is the studio's own (``http://``, an allowed host, ``port``) or an extra origin."""
        origin = origin.strip().rstrip("/").lower()
        if origin in self.extra_origins:
            return True
        parsed = urllib.parse.urlsplit(origin)
        try:
            origin_port = parsed.port or 80
        except ValueError:
            return False
        # The studio serves plain HTTP only: its own origin is http://<allowed name>:<bound port>.
        return parsed.scheme == "http" and _normalise_name(parsed.hostname or "") in self._names and origin_port == port

    def token_ok(self, candidate: str | None) -> bool:
        """True if no token is configured or ``candidate`` equals it (constant-time compare)."""
        if not self.token:
            return True
        return candidate is not None and secrets.compare_digest(candidate.encode(), self.token.encode())

    def decide(self, request: Request, port: int) -> Response | None:
        """The refusal for ``request`` to the studio on ``port``, a token-cookie redirect, or None to serve it."""
        headers = request.headers
        is_websocket = "websocket" in headers.get("Upgrade", "").lower()
        if not self.host_allowed(headers.get("Host")):
            return _refusal(http.HTTPStatus.FORBIDDEN, "Host is not a name of this studio (LIVELINE_ALLOWED_HOSTS)")
        origin = headers.get("Origin")
        if is_websocket and origin is not None and not self.origin_allowed(origin, port):
            return _refusal(http.HTTPStatus.FORBIDDEN, "Origin is not this studio's own (LIVELINE_STUDIO_ORIGINS)")
        return self._decide_token(request, is_websocket=is_websocket)

    def _decide_token(self, request: Request, *, is_websocket: bool) -> Response | None:
        if not self.token:
            return None
        path, _, query = request.path.partition("?")
        params = urllib.parse.parse_qs(query)
        if self.token_ok(params.get(TOKEN_QUERY, [None])[0]):
            if is_websocket:
                return None
            rest = urllib.parse.urlencode({k: v for k, v in params.items() if k != TOKEN_QUERY}, doseq=True)
            return _redirect_with_cookie(path + (f"?{rest}" if rest else ""), self.token)
        if self.token_ok(_cookie(request.headers, TOKEN_COOKIE)):
            return None
        return _refusal(
            http.HTTPStatus.UNAUTHORIZED,
            "this studio needs its token: open it from the API landing page or add ?token=<LIVELINE_API_TOKEN>",
        )

    def wrap(self, inner: ProcessRequest | None) -> ProcessRequest:
        """``inner`` (viser's file server) behind :meth:`decide`."""

        def process_request(connection: Any, request: Request) -> Response | None:
            port = int(connection.local_address[1])
            refusal = self.decide(request, port)
            if refusal is not None:
                return refusal
            response = inner(connection, request) if inner is not None else None
            if response is not None:
                # A framing page would own the studio's origin and its clicks (clickjacking).
                response.headers.update(SECURITY_HEADERS)
            return response

        return process_request


def _cookie(headers: Headers, name: str) -> str | None:
    for header in headers.get_all("Cookie"):
        for part in header.split(";"):
            key, _, value = part.strip().partition("=")
            if key == name:
                return urllib.parse.unquote(value)
    return None


def _refusal(status: http.HTTPStatus, reason: str) -> Response:
    body = f"{status.value} {status.phrase}: {reason}\n".encode()
    headers = Headers(
        {
            "Content-Type": "text/plain; charset=utf-8",
            "Content-Length": str(len(body)),
            "Cache-Control": "no-store",
        }
    )
    return Response(status.value, status.phrase, headers, body)


def _redirect_with_cookie(location: str, token: str) -> Response:
    cookie = f"{TOKEN_COOKIE}={urllib.parse.quote(token)}; Path=/; HttpOnly; SameSite=Strict"
    headers = Headers(
        {"Location": location or "/", "Set-Cookie": cookie, "Content-Length": "0", "Cache-Control": "no-store"}
    )
    return Response(http.HTTPStatus.SEE_OTHER.value, http.HTTPStatus.SEE_OTHER.phrase, headers, b"")


# ---- the hook around viser's websockets.serve ------------------------------------------------------------
_real_serve = websockets.asyncio.server.serve
_starting_lock = threading.Lock()
_starting: list[StudioAccess] = []


def _viser_serve(handler: Any, *args: Any, **kwargs: Any) -> Any:
    """``websockets.asyncio.server.serve`` as viser calls it, with the starting studio's check in front (and
    its page scripts behind).

    Only calls from viser's server thread while :func:`open_guarded_server` starts a studio are changed;
    every other caller gets the library's ``serve`` unchanged.
    """
    if _starting and getattr(handler, "__module__", "") == "viser.infra._infra":
        kwargs["process_request"] = _starting[-1].wrap(with_page_scripts(kwargs.get("process_request")))
    return _real_serve(handler, *args, **kwargs)


def _install_hook() -> None:
    if websockets.asyncio.server.serve is not _viser_serve:
        websockets.asyncio.server.serve = _viser_serve  # type: ignore[assignment,misc]


def open_guarded_server(access: StudioAccess, *, host: str, port: int, **viser_kwargs: Any) -> viser.ViserServer:
    """Start a ``viser.ViserServer`` whose every request passes ``access`` first.

    Args:
        access: the handshake rule.
        host: bind address.
        port: port to bind (0: any free port).
        **viser_kwargs: further ``ViserServer`` arguments (label, verbose).

    Raises:
        server.errors.Invalid: ``host`` is not loopback and ``access`` has no token (field ``host``).
        server.errors.Conflict: ``port`` was taken (field ``studio_port``); the server is stopped again.
    """
    if not access.token and not is_loopback_name(host):
        raise Invalid(
            f"refusing to open the studio on {host} without a token",
            field="host",
            allowed="127.0.0.1 / ::1 / localhost, or set LIVELINE_API_TOKEN",
        )
    _install_hook()
    # ViserServer() returns once its server thread has bound a port, so the rule is consumed by that serve().
    with _starting_lock:
        _starting.append(access)
        try:
            server = viser.ViserServer(host=host, port=port, **viser_kwargs)
        finally:
            _starting.pop()
    bound = server.get_port()
    if port not in (0, bound):
        server.stop()
        raise Conflict(
            f"studio port {port} on {host} is already in use (viser would have moved to {bound})",
            field="studio_port",
            allowed="a free port (LIVELINE_STUDIO_PORT / --studio-port), or 0 for any free port",
        )
    return server


def studio_url(host: str, port: int, token: str = "", *, path: str = "/") -> str:
    """The browser address of a studio, with ``?token=`` when a token is configured."""
    name = f"[{host}]" if ":" in host else host
    query = f"?{urllib.parse.urlencode({TOKEN_QUERY: token})}" if token else ""
    return f"http://{name}:{int(port)}{path}{query}"
