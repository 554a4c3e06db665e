"""The API's browser-facing security: the ``Host`` allowlist, the docs served from local assets, the studio link.

- :func:`allowed_host_names` is the one list of names the API and the studio answer to in ``Host``
  (loopback, the bind host, ``LIVELINE_ALLOWED_HOSTS``); any other ``Host`` is a DNS-rebinding attempt.
- :func:`install_security` adds Starlette's ``TrustedHostMiddleware`` with that list (400 otherwise) and
  serves ``/docs`` with Swagger UI's files from the ``swagger-ui-bundle-v2`` package under
  ``/docs-assets`` (no CDN: the page works offline). ReDoc is not served (it needs a CDN).
- :func:`studio_link` is the studio's address for the landing page: with ``?token=`` only when the
  landing request itself proved it knows the token, so the page never hands the token to a stranger.
"""

from __future__ import annotations

import ipaddress
import secrets
import socket
import urllib.parse
from typing import Any

from fastapi import FastAPI, Request
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import HTMLResponse
from fastapi.staticfiles import StaticFiles
from starlette.middleware.trustedhost import TrustedHostMiddleware

#: Names every deployment answers to.
LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "::1")
#: Query parameter carrying the token on a first visit (the studio turns it into a cookie).
TOKEN_QUERY = "token"
#: URL prefix of the local Swagger UI files.
DOCS_ASSETS = "/docs-assets"
_WILDCARDS = ("", "0.0.0.0", "::")


def is_wildcard(host: str) -> bool:
    """True for an any-address bind (``0.0.0.0``, ``::``) or an empty host."""
    return host.strip().strip("[]") in _WILDCARDS


def allowed_host_names(settings: Any, *, bind_host: str | None = None) -> list[str]:
    """Host names (no port, IPv6 without brackets) accepted in ``Host``.

    Loopback names, ``settings.host`` and ``bind_host`` (or, for an any-address bind, this machine's host
    name and fully qualified name), then ``settings.allowed_hosts``.
    """
    names = list(LOOPBACK_HOSTS)
    for host in (settings.host, bind_host):
        if host is None:
            continue
        if is_wildcard(host):
            names += [socket.gethostname(), socket.getfqdn()]
        else:
            names.append(host)
    names += list(getattr(settings, "allowed_hosts", []))
    out: list[str] = []
    for name in names:
        clean = name.strip().lower().strip("[]")
        if clean and clean not in out:
            out.append(clean)
    return out


def _as_host_pattern(name: str) -> str:
    return f"[{name}]" if ":" in name else name


def install_security(app: FastAPI, settings: Any) -> None:
    """Add the ``Host`` check and the offline ``/docs`` to ``app`` (built with ``docs_url=None``)."""
    from swagger_ui_bundle import swagger_ui_path

    app.add_middleware(
        TrustedHostMiddleware,
        allowed_hosts=[_as_host_pattern(n) for n in allowed_host_names(settings)],
        www_redirect=False,
    )
    app.mount(DOCS_ASSETS, StaticFiles(directory=swagger_ui_path), name="docs-assets")

    @app.get("/docs", include_in_schema=False)
    def swagger_ui() -> HTMLResponse:
        return get_swagger_ui_html(
            openapi_url=app.openapi_url or "/openapi.json",
            title=f"{app.title} — API docs",
            swagger_js_url=f"{DOCS_ASSETS}/swagger-ui-bundle.js",
            swagger_css_url=f"{DOCS_ASSETS}/swagger-ui.css",
            swagger_favicon_url=f"{DOCS_ASSETS}/favicon-32x32.png",
        )


def request_knows_token(request: Request, token: str) -> bool:
    """True if ``request`` carries ``token`` as ``?token=`` or as ``Authorization: Bearer``."""
    if not token:
        return False
    offered = request.query_params.get(TOKEN_QUERY)
    auth = request.headers.get("Authorization", "")
    if offered is None and auth.lower().startswith("bearer "):
        offered = auth[7:].strip()
    return offered is not None and secrets.compare_digest(offered.encode(), token.encode())


def is_loopback_name(host: str) -> bool:
    """True for a loopback IP literal (127.0.0.0/8, ::1) or ``localhost`` (no name resolution)."""
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return host.strip().lower() == "localhost"


def studio_link(settings: Any, *, with_token: bool) -> str:
    """The studio's browser address (``liveline serve`` keeps the studio on 127.0.0.1 when the API is
    exposed), with ``?token=`` when ``with_token`` and a token is configured."""
    host = settings.host if is_loopback_name(settings.host) else "127.0.0.1"
    name = f"[{host}]" if ":" in host else host
    query = f"?{urllib.parse.urlencode({TOKEN_QUERY: settings.api_token})}" if with_token and settings.api_token else ""
    return f"http://{name}:{int(settings.studio_port)}/{query}"
