"""``/``: the web package's landing page when it is installed, else a minimal page linking the API docs."""

from __future__ import annotations

import html

from fastapi import APIRouter, Request
from fastapi.responses import HTMLResponse

from server.api.security import request_knows_token, studio_link

router = APIRouter(include_in_schema=False)


def _minimal_page(studio: str) -> str:
    return (
        "<!doctype html><html><head><meta charset='utf-8'><title>LiveLine Studio</title></head><body>"
        "<h1>LiveLine Studio</h1><ul>"
        f"<li><a href='{html.escape(studio)}'>Studio</a></li>"
        "<li><a href='/docs'>API docs</a></li><li><a href='/api/datasets'>Datasets</a></li>"
        "<li><a href='/api/models'>Models</a></li><li><a href='/api/runs'>Runs</a></li></ul>"
        f"<p>{html.escape('REST API under /api; OpenAPI schema at /openapi.json.')}</p></body></html>"
    )


@router.get("/", response_class=HTMLResponse)
def landing(request: Request) -> HTMLResponse:
    services = request.app.state.services
    settings = services.settings
    # The studio link carries the token only for a visitor who showed it (?token= or a bearer header).
    studio = studio_link(settings, with_token=request_knows_token(request, settings.api_token))
    try:
        from web.landing import render_landing
    except ImportError:
        return HTMLResponse(_minimal_page(studio))
    return HTMLResponse(render_landing(services, studio_url=studio))
