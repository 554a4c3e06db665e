"""Server settings: one pydantic-settings class read from ``LIVELINE_*`` environment variables.

Nothing is built at import time; :func:`Settings` is instantiated by the CLI or by tests, and everything
else (engine, artifact store, services, app) is built from an instance.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

from pydantic import Field, field_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

#: File name of the embedded SQLite database inside ``data_dir``.
SQLITE_FILE_NAME = "liveline.sqlite3"
#: Shortest bearer token accepted for a non-loopback bind, characters.
MIN_TOKEN_CHARS = 16


class Settings(BaseSettings):
    """Configuration of the studio server.

    Attributes:
        data_dir: directory holding the SQLite file and the artifact store (``LIVELINE_DATA_DIR``).
        database_url: SQLAlchemy URL; empty means an SQLite file in ``data_dir``. ``postgresql://`` URLs
            are served by psycopg 3.
        dask_scheduler: address of a Dask scheduler (``tcp://host:8786``); empty means a LocalCluster
            started lazily by the job executor.
        api_token: bearer token required on mutating endpoints when set; surrounding blanks are removed, so a
            blank value means no token. Non-loopback binds need one of at least :data:`MIN_TOKEN_CHARS`.
        host, port: REST API bind address.
        studio_port: port of the viser studio.
        max_body_bytes: largest accepted request body, bytes (model uploads are the largest bodies).
        cors_origins: allowed CORS origins (comma separated in the environment); empty disables CORS.
        allowed_hosts: extra names the API and the studio answer to in the ``Host`` header
            (``LIVELINE_ALLOWED_HOSTS``, comma separated); 127.0.0.1, localhost, ::1 and ``host`` are
            always allowed. Any other ``Host`` is refused (DNS rebinding).
        studio_origins: extra browser origins (``scheme://host:port``) allowed to open the studio's
            websocket (``LIVELINE_STUDIO_ORIGINS``, comma separated), e.g. behind an SSH tunnel on
            another port; the studio's own origin is always allowed, every other one refused.
    """

    model_config = SettingsConfigDict(env_prefix="LIVELINE_", extra="ignore")

    data_dir: Path = Path("./data")
    database_url: str = ""
    dask_scheduler: str = ""
    api_token: str = ""
    host: str = "127.0.0.1"
    port: int = Field(default=8000, ge=1, le=65535)
    studio_port: int = Field(default=8080, ge=1, le=65535)
    max_body_bytes: int = Field(default=32 * 1024 * 1024, ge=1024)
    cors_origins: Annotated[list[str], NoDecode] = Field(default_factory=list)
    allowed_hosts: Annotated[list[str], NoDecode] = Field(default_factory=list)
    studio_origins: Annotated[list[str], NoDecode] = Field(default_factory=list)

    @field_validator("api_token", mode="after")
    @classmethod
    def _strip_token(cls, value: str) -> str:
        return value.strip()

    def bind_problem(self, host_is_loopback: bool) -> str | None:
        """Why serving on ``host`` with this token would be unsafe, or ``None``."""
        if host_is_loopback:
            return None
        if not self.api_token:
            return "not a loopback address and LIVELINE_API_TOKEN is not set (or blank)"
        if len(self.api_token) < MIN_TOKEN_CHARS:
            return f"not a loopback address and LIVELINE_API_TOKEN is shorter than {MIN_TOKEN_CHARS} characters"
        return None

    @field_validator("cors_origins", "allowed_hosts", "studio_origins", mode="before")
    @classmethod
    def _split_origins(cls, value: object) -> object:
        if isinstance(value, str):
            return [part.strip() for part in value.split(",") if part.strip()]
        return value

    @property
    def resolved_database_url(self) -> str:
        """The database URL to connect to: ``database_url`` or the SQLite file in ``data_dir``."""
        if self.database_url:
            return normalize_database_url(self.database_url)
        return f"sqlite:///{(self.data_dir / SQLITE_FILE_NAME).resolve()}"

    @property
    def artifacts_dir(self) -> Path:
        """Root directory of the artifact store."""
        return self.data_dir / "artifacts"


def normalize_database_url(url: str) -> str:
    """Route plain ``postgresql://`` URLs to the psycopg 3 driver (SQLAlchemy defaults to psycopg2)."""
    for prefix in ("postgresql://", "postgres://"):
        if url.startswith(prefix):
            return "postgresql+psycopg://" + url[len(prefix) :]
    return url
