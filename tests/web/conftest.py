"""Fixtures of the web tests: services on a temporary SQLite and a studio on a free loopback port."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from server.services import Services
from tests.web.support import make_services


@pytest.fixture
def services(tmp_path: Path) -> Iterator[Services]:
    services = make_services(tmp_path)
    yield services
    services.close()


@pytest.fixture
def studio(services: Services):
    from web.studio import Studio

    studio = Studio(services, host="127.0.0.1", port=0, take_duration_s=1.0, countdown_s=0.2).start()
    yield studio
    studio.stop()
