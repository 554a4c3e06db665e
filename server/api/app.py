"""The FastAPI application factory.

``create_app(settings)`` builds a fresh app; nothing is created at import time. The app owns a
:class:`~server.services.Services` built from the settings (started on start-up, closed on shut-down)
unless the caller passes one it manages itself (``liveline serve`` shares it with the studio; tests pass
one on a temporary database).
"""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import APIRouter, Depends, FastAPI
from fastapi.middleware.cors import CORSMiddleware

from learning.model_file import code_version
from server.api.deps import reject_unknown_query, require_token, require_writable
from server.api.errors import ERROR_RESPONSES, install_error_handlers
from server.api.landing import router as landing_router
from server.api.limits import BodyLimitMiddleware, JsonTextMiddleware
from server.api.methods import SafeMethodsMiddleware
from server.api.routes import datasets, jobs, line_types, models, recordings, runs, studies, system
from server.api.security import install_security
from server.api.token_gate import TokenGateMiddleware
from server.services import Services
from server.settings import Settings


def create_app(settings: Settings | None = None, *, services: Services | None = None) -> FastAPI:
    """The REST API (+ landing page) over ``services`` or over new services built from ``settings``."""
    if settings is None:
        if services is None:
            raise TypeError("create_app needs settings or services")
        settings = services.settings
    owned = services is None

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        if owned:
            app.state.services.start()
        try:
            yield
        finally:
            if owned:
                app.state.services.close()

    app = FastAPI(
        title="LiveLine Studio",
        version=code_version(),
        lifespan=lifespan,
        docs_url=None,  # served from local assets by install_security
        redoc_url=None,
        description="Simulated live-line insertion cell: line types, probe recordings, datasets, "
        "fuzzy generation, LVQ training, autonomous runs and sweeps. Mutating requests need "
        "`Authorization: Bearer <token>` when the server has LIVELINE_API_TOKEN set.",
    )
    app.state.services = services if services is not None else Services(settings)
    api = APIRouter(
        prefix="/api",
        dependencies=[Depends(require_token), Depends(reject_unknown_query), Depends(require_writable)],
        responses=ERROR_RESPONSES,
    )
    for module in (system, line_types, recordings, datasets, jobs, models, runs, studies):
        api.include_router(module.router)
    api.include_router(recordings.probe_router)
    app.include_router(api)
    app.include_router(landing_router)
    install_error_handlers(app)
    # Middlewares run last-added first. The token gate and HEAD/OPTIONS sit inside CORS (so a 401 or an
    # OPTIONS answer carries the CORS headers) and in front of the router, which reads the body.
    app.add_middleware(TokenGateMiddleware)
    app.add_middleware(SafeMethodsMiddleware)
    if settings.cors_origins:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=settings.cors_origins,
            allow_methods=["*"],
            allow_headers=["Authorization", "Content-Type"],
        )
    app.add_middleware(JsonTextMiddleware)
    app.add_middleware(BodyLimitMiddleware, max_bytes=settings.max_body_bytes)
    install_security(app, settings)
    return app
