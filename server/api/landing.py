"""``/``: the web package's landing page when it is installed, else a minimal page linking the API docs."""

from __future__ import annotations

import html

from fastapi import APIRouter, Request
from fastapi.responses import HTMLResponse

router = APIRouter(include_in_schema=False)


def _minimal_page(studio_port: int) -> str:
    return (
        "<!doctype html><html><head><meta charset='utf-8'><title>LiveLine Studio</title></head><body>"
        "<h1>LiveLine Studio</h1><ul>"
        f"<li><a href='http://127.0.0.1:{int(studio_port)}/'>Studio</a></li>"
        "<li><a href='/docs'>API docs</a></li><li><a href='/api/datasets'>Datasets</a></li>"
        "<li><a href='/api/models'>Models</a></li><li><a href='/api/runs'>Runs</a></li></ul>"
        f"<p>{html.escape('REST API under /api; OpenAPI schema at /openapi.json.')}</p></body></html>"
    )


@router.get("/", response_class=HTMLResponse)
def landing(request: Request) -> HTMLResponse:
    services = request.app.state.services
    try:
        from web.landing import render_landing
    except ImportError:
        return HTMLResponse(_minimal_page(services.settings.studio_port))
    return HTMLResponse(render_landing(services))
