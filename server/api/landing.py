"""``/``: the API's landing page: links to the studio and the API docs, and the most recent items.

:func:`render_landing` returns a small self-contained HTML page (no scripts, no external assets). Every
value from the database is HTML-escaped; the studio link is built from the settings (``host``,
``studio_port``), never from the request.
"""

from __future__ import annotations

import html
from collections.abc import Iterable
from datetime import datetime

from fastapi import APIRouter, Request
from fastapi.responses import HTMLResponse

from server.api.security import request_knows_token, studio_link
from server.services import Services

router = APIRouter(include_in_schema=False)

#: Items listed per resource.
RECENT = 5

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2rem auto; max-width: 60rem; color: #222; }
h1 { margin-bottom: 0.2rem; } .sub { color: #666; margin-top: 0; }
a.button { display: inline-block; padding: 0.5rem 1rem; margin: 0.3rem 0.5rem 0.3rem 0; background: #1c7ed6;
           color: white; border-radius: 4px; text-decoration: none; }
section { margin-top: 1.5rem; } table { border-collapse: collapse; width: 100%; }
td, th { text-align: left; padding: 0.2rem 0.6rem; border-bottom: 1px solid #eee; font-size: 0.9rem; }
.empty { color: #888; font-style: italic; }
"""


def _table(title: str, rows: Iterable[tuple[object, ...]], headers: tuple[str, ...], link_prefix: str) -> str:
    body = []
    for row in rows:
        item_id, *rest = (str(value) for value in row)
        cells = "".join(f"<td>{html.escape(value)}</td>" for value in rest)
        body.append(
            f"<tr><td><a href='{link_prefix}/{html.escape(item_id)}'>{html.escape(item_id)}</a></td>{cells}</tr>"
        )
    head = "".join(f"<th>{html.escape(h)}</th>" for h in headers)
    content = f"<table><tr>{head}</tr>{''.join(body)}</table>" if body else "<p class='empty'>none yet</p>"
    return f"<section><h2>{html.escape(title)}</h2>{content}</section>"


def _when(created_at: datetime | None) -> str:
    return created_at.strftime("%Y-%m-%d %H:%M") if created_at is not None else ""


def render_landing(services: Services, *, with_token: bool = False) -> str:
    """The landing page HTML: studio and API-docs links, recent datasets, models and runs.

    ``with_token`` puts the studio's token in its link (only for a visitor who showed the token).
    """
    datasets = services.datasets.list(limit=RECENT).items
    models = services.models.list(limit=RECENT).items
    runs = services.runs.list(limit=RECENT).items
    parts = [
        "<!doctype html><html lang='en'><head><meta charset='utf-8'><title>LiveLine Studio</title>",
        f"<style>{_STYLE}</style></head><body>",
        "<h1>LiveLine Studio</h1><p class='sub'>Simulated dual-arm live-line cell · human probe · fuzzy virtual "
        "data · LVQ contact states · discrete-event insertion</p>",
        f"<p><a class='button' href='{html.escape(studio_link(services.settings, with_token=with_token))}'>Open the studio</a>"
        "<a class='button' href='/docs'>API docs</a><a class='button' href='/api/health'>Health</a></p>",
        _table(
            "Recent datasets",
            ((d.id, d.name, d.line_name, d.n_samples, _when(d.created_at)) for d in datasets),
            ("id", "name", "line", "samples", "created"),
            "/api/datasets",
        ),
        _table(
            "Recent models",
            ((m.id, m.name, "" if m.accuracy is None else f"{m.accuracy:.1%}", _when(m.created_at)) for m in models),
            ("id", "name", "accuracy", "created"),
            "/api/models",
        ),
        _table(
            "Recent runs",
            ((r.id, r.line_name, r.event or r.status, r.mode, _when(r.created_at)) for r in runs),
            ("id", "line", "result", "mode", "created"),
            "/api/runs",
        ),
        "</body></html>",
    ]
    return "".join(parts)


@router.get("/", response_class=HTMLResponse)
def landing(request: Request) -> HTMLResponse:
    services = request.app.state.services
    # The studio link carries the token only for a visitor who showed it (?token= or a bearer header).
    return HTMLResponse(render_landing(services, with_token=request_knows_token(request, services.settings.api_token)))
