"""``liveline serve``: upgrade the database, run the REST API (uvicorn) and the viser studio in one process."""

from __future__ import annotations

import argparse
import ipaddress
import socket
import sys

from server.errors import Invalid


def is_loopback(host: str) -> bool:
    """True for 127.0.0.0/8, ::1 and names that resolve only to loopback addresses."""
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        pass
    try:
        addresses = {info[4][0] for info in socket.getaddrinfo(host, None)}
    except socket.gaierror:
        return False
    return bool(addresses) and all(ipaddress.ip_address(a.split("%")[0]).is_loopback for a in addresses)


def _serve(args: argparse.Namespace) -> int:
    import uvicorn

    from server.api import create_app
    from server.db.migrate import upgrade
    from server.services import Services
    from server.settings import MIN_TOKEN_CHARS, Settings

    overrides = {
        k: v for k, v in (("host", args.host), ("port", args.port), ("studio_port", args.studio_port)) if v is not None
    }
    settings = Settings(**overrides)
    problem = settings.bind_problem(is_loopback(settings.host))
    if problem is not None:
        raise Invalid(
            f"refusing to bind {settings.host}: {problem}",
            field="host",
            allowed=f"127.0.0.1 / ::1 / localhost, or LIVELINE_API_TOKEN of >= {MIN_TOKEN_CHARS} characters",
        )
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    services = Services(settings)
    upgrade(services.db.engine)
    services.start()
    studio = None
    try:
        if not args.no_studio:
            studio = _start_studio(services, settings)
        app = create_app(settings, services=services)
        print(
            f"liveline: API on http://{settings.host}:{settings.port} (docs /docs), data in "
            f"{settings.data_dir.resolve()}",
            file=sys.stderr,
        )
        uvicorn.run(app, host=settings.host, port=settings.port, log_level="warning")
    finally:
        if studio is not None:
            studio.stop()
        services.close()
    return 0


def _start_studio(services, settings):
    try:
        from web.studio import Studio
    except ImportError as exc:
        print(f"liveline: studio not started ({exc})", file=sys.stderr)
        return None
    # The studio has no token check, so it stays on loopback even when the API is exposed with a token.
    host = settings.host if is_loopback(settings.host) else "127.0.0.1"
    studio = Studio(services, host=host, port=settings.studio_port)
    studio.start()
    print(f"liveline: studio on http://{host}:{settings.studio_port}", file=sys.stderr)
    return studio


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "serve",
        help="run the REST API and the browser studio",
        description="Upgrade the database (Alembic), then serve the REST API with OpenAPI docs "
        "and the viser studio over the same services. Data directory and database from "
        "LIVELINE_DATA_DIR / LIVELINE_DATABASE_URL. Binds 127.0.0.1 unless told otherwise; a "
        "non-loopback bind needs LIVELINE_API_TOKEN (the studio then stays on 127.0.0.1).",
    )
    parser.add_argument("--host", default=None, help="API bind address (default 127.0.0.1 or LIVELINE_HOST)")
    parser.add_argument("--port", type=int, default=None, help="API port (default 8000 or LIVELINE_PORT)")
    parser.add_argument(
        "--studio-port", type=int, default=None, help="studio port (default 8080 or LIVELINE_STUDIO_PORT)"
    )
    parser.add_argument("--no-studio", action="store_true", help="serve the API only")
    parser.set_defaults(func=_serve)
