"""``liveline serve``: upgrade the database, run the REST API (uvicorn) and, when given one, the studio.

The server package never imports the studio: the composition root (``web.cli``, the ``liveline`` console
script) hands :func:`register` a :data:`StudioStarter`. Without one (``python -m server.cli serve``) only
the API runs and a line on stderr says so.
"""

from __future__ import annotations

import argparse
import functools
import ipaddress
import socket
import sys
from typing import TYPE_CHECKING, Protocol

from server.errors import Invalid

if TYPE_CHECKING:  # the services and settings load when ``serve`` runs, not for every command
    from server.services import Services
    from server.settings import Settings


class RunningStudio(Protocol):
    """What ``serve`` needs of a started studio: its address and a way to stop it."""

    @property
    def url(self) -> str: ...

    def stop(self) -> None: ...


class StudioStarter(Protocol):
    """Start a studio over ``services`` bound to ``host:port`` and return it running."""

    def __call__(self, services: Services, *, host: str, port: int) -> RunningStudio: ...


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
    return bool(addresses) and all(ipaddress.ip_address(str(a).split("%")[0]).is_loopback for a in addresses)


def studio_host(settings: Settings) -> str:
    """The studio's bind address: the API's when that is loopback, else 127.0.0.1.

    The studio stays on loopback even when the API is exposed with a token: its operator sits at this machine.
    """
    return settings.host if is_loopback(settings.host) else "127.0.0.1"


def port_number(text: str) -> int:
    """argparse type of ``--port`` / ``--studio-port``: a TCP port, 1..65535."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer (allowed: 1..65535)") from None
    if not 1 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"{value} is out of range (allowed: 1..65535)")
    return value


def _load_settings(overrides: dict[str, object]) -> Settings:
    """``Settings(**overrides)``; a bad ``LIVELINE_*`` value raises :class:`Invalid` naming the variable."""
    from pydantic import ValidationError

    from server.settings import Settings

    try:
        return Settings(**overrides)  # type: ignore[arg-type]  # keys are Settings fields, values checked here
    except ValidationError as exc:
        error = exc.errors()[0]
        name = str(error["loc"][0]) if error["loc"] else "settings"
        option = f"--{name.replace('_', '-')}" if name in overrides else f"LIVELINE_{name.upper()}"
        raise Invalid(f"{error['msg']} (got {error.get('input')!r})", field=option) from None


def check_ports_free(settings: Settings, *, studio: bool) -> None:
    """Refuse clashing or taken ports before anything starts or a URL is printed.

    Raises:
        Invalid: ``field="--studio-port"`` when it equals the API's port, ``field="--port"`` when
            ``host:port`` cannot be bound now (taken, or not an address of this machine).
    """
    if studio and settings.studio_port == settings.port:
        raise Invalid(
            f"{settings.studio_port} is also the API's port (--port / LIVELINE_PORT)",
            field="--studio-port",
            allowed="a port other than the API's",
        )
    try:
        family, kind, proto, _, address = socket.getaddrinfo(settings.host, settings.port, type=socket.SOCK_STREAM)[0]
        with socket.socket(family, kind, proto) as probe:
            probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as uvicorn binds: TIME_WAIT is no clash
            probe.bind(address)
    except OSError as exc:
        raise Invalid(
            f"cannot bind {settings.host}:{settings.port}: {exc.strerror or exc}",
            field="--port",
            allowed="a free port on an address of this machine",
        ) from None


def _serve(args: argparse.Namespace, *, start_studio: StudioStarter | None) -> int:
    import uvicorn

    from server.api import create_app
    from server.db.migrate import upgrade
    from server.services import Services
    from server.settings import MIN_TOKEN_CHARS

    overrides = {
        k: v for k, v in (("host", args.host), ("port", args.port), ("studio_port", args.studio_port)) if v is not None
    }
    settings = _load_settings(overrides)
    problem = settings.bind_problem(is_loopback(settings.host))
    if problem is not None:
        raise Invalid(
            f"refusing to bind {settings.host}: {problem}",
            field="host",
            allowed=f"127.0.0.1 / ::1 / localhost, or LIVELINE_API_TOKEN of >= {MIN_TOKEN_CHARS} characters",
        )
    check_ports_free(settings, studio=not args.no_studio and start_studio is not None)
    # A new data folder is the operator's alone (recordings, models, the database); an existing one keeps its mode.
    settings.data_dir.mkdir(mode=0o700, parents=True, exist_ok=True)
    services = Services(settings)
    upgrade(services.db.engine)
    services.start()
    studio: RunningStudio | None = None
    try:
        if args.no_studio:
            pass
        elif start_studio is None:
            print("liveline: studio not started (run the `liveline` command to serve it)", file=sys.stderr)
        else:
            studio = start_studio(services, host=studio_host(settings), port=settings.studio_port)
            print(f"liveline: studio on {studio.url}", file=sys.stderr)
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


def register(
    sub: argparse._SubParsersAction[argparse.ArgumentParser], *, start_studio: StudioStarter | None = None
) -> None:
    """Add ``serve``; ``start_studio`` (from the composition root) starts the studio next to the API."""
    parser = sub.add_parser(
        "serve",
        help="run the REST API and the browser studio",
        description="Upgrade the database (Alembic), then serve the REST API with OpenAPI docs "
        "and the viser studio over the same services. Data directory and database from "
        "LIVELINE_DATA_DIR / LIVELINE_DATABASE_URL. Binds 127.0.0.1 unless told otherwise; a "
        "non-loopback bind needs LIVELINE_API_TOKEN (the studio then stays on 127.0.0.1).",
    )
    parser.add_argument("--host", default=None, help="API bind address (default 127.0.0.1 or LIVELINE_HOST)")
    parser.add_argument("--port", type=port_number, default=None, help="API port (default 8000 or LIVELINE_PORT)")
    parser.add_argument(
        "--studio-port", type=port_number, default=None, help="studio port (default 8080 or LIVELINE_STUDIO_PORT)"
    )
    parser.add_argument("--no-studio", action="store_true", help="serve the API only")
    parser.set_defaults(func=functools.partial(_serve, start_studio=start_studio))
