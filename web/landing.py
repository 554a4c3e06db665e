"""The API's landing page: links to the studio and the API docs, and the most recent items.

``render_landing(services)`` returns a small self-contained HTML page (no scripts, no external assets);
the API mounts it at ``/``. Every value from the database is HTML-escaped.
"""

from __future__ import annotations

import html
from collections.abc import Iterable
from typing import Any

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


def _table(title: str, rows: Iterable[tuple[str, ...]], headers: tuple[str, ...], link_prefix: str) -> str:
    body = []
    for row in rows:
        item_id, *rest = row
        cells = "".join(f"<td>{html.escape(str(v))}</td>" for v in rest)
        body.append(
            f"<tr><td><a href='{link_prefix}/{html.escape(item_id)}'>{html.escape(item_id)}</a></td>{cells}</tr>"
        )
    head = "".join(f"<th>{html.escape(h)}</th>" for h in headers)
    content = f"<table><tr>{head}</tr>{''.join(body)}</table>" if body else "<p class='empty'>none yet</p>"
    return f"<section><h2>{html.escape(title)}</h2>{content}</section>"


def _when(row: Any) -> str:
    created = getattr(row, "created_at", None)
    return created.strftime("%Y-%m-%d %H:%M") if created is not None else ""


def render_landing(services: Any, *, studio_url: str | None = None) -> str:
    """The landing page HTML: studio and API-docs links, recent datasets, models and runs."""
    settings = services.settings
    studio = studio_url or f"http://{settings.host}:{settings.studio_port}/"
    datasets = services.datasets.list(limit=RECENT).items
    models = services.models.list(limit=RECENT).items
    runs = services.runs.list(limit=RECENT).items
    parts = [
        "<!doctype html><html lang='en'><head><meta charset='utf-8'><title>LiveLine Studio</title>",
        f"<style>{_STYLE}</style></head><body>",
        "<h1>LiveLine Studio</h1><p class='sub'>Simulated dual-arm live-line cell · human probe · fuzzy virtual "
        "data · LVQ contact states · discrete-event insertion</p>",
        f"<p><a class='button' href='{html.escape(studio)}'>Open the studio</a>"
        "<a class='button' href='/docs'>API docs</a><a class='button' href='/api/health'>Health</a></p>",
        _table(
            "Recent datasets",
            ((d.id, d.name, d.line_name, d.n_samples, _when(d)) for d in datasets),
            ("id", "name", "line", "samples", "created"),
            "/api/datasets",
        ),
        _table(
            "Recent models",
            ((m.id, m.name, "" if m.accuracy is None else f"{m.accuracy:.1%}", _when(m)) for m in models),
            ("id", "name", "accuracy", "created"),
            "/api/models",
        ),
        _table(
            "Recent runs",
            ((r.id, r.line_name, r.event or r.status, r.mode, _when(r)) for r in runs),
            ("id", "line", "result", "mode", "created"),
            "/api/runs",
        ),
        "</body></html>",
    ]
    return "".join(parts)
