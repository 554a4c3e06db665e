"""Fixtures of the server tests: settings, services and an app on a temporary SQLite (never ./data)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from server.api import create_app
from server.db.migrate import upgrade
from server.services import Services
from server.settings import Settings
from tests.server.api_support import make_settings


@pytest.fixture
def settings(tmp_path: Path) -> Settings:
    return make_settings(tmp_path)


@pytest.fixture
def services(settings: Settings) -> Iterator[Services]:
    services = Services(settings)
    upgrade(services.db.engine)
    services.start()
    try:
        yield services
    finally:
        services.close()


@pytest.fixture
def client(services: Services) -> Iterator[TestClient]:
    app = create_app(services.settings, services=services)
    with TestClient(app) as test_client:
        yield test_client
