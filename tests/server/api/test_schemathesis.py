"""Schemathesis over the OpenAPI schema: no 5xx, every response conforms to its documented schema.

The app runs on a temporary SQLite with one uploaded dataset, so generated requests
reach real rows as well as unknown ids. The job manager is not started: generated job requests stay
queued and no simulation runs, which keeps the whole module well under a minute.
"""

from __future__ import annotations

import atexit
import shutil
import tempfile
from pathlib import Path

import schemathesis
from hypothesis import HealthCheck, Phase, settings
from schemathesis.checks import (
    content_type_conformance,
    not_a_server_error,
    response_schema_conformance,
    status_code_conformance,
)

from server.api import create_app
from server.db.migrate import upgrade
from server.services import Services
from tests.server.api_support import make_settings, synthetic_dataset


def _build() -> tuple[Services, schemathesis.schemas.BaseSchema]:
    # Schemathesis parametrizes at collection time, so the app is built on import, in a temp directory
    # that is removed at interpreter exit (also when the module is collected but deselected).
    root = Path(tempfile.mkdtemp(prefix="liveline-schemathesis-"))
    services = Services(make_settings(root))
    atexit.register(shutil.rmtree, root, ignore_errors=True)
    atexit.register(services.close)
    upgrade(services.db.engine)
    services.datasets.store(synthetic_dataset(per_class=3), origin="upload", name="seed data")
    return services, schemathesis.openapi.from_asgi("/openapi.json", create_app(services=services))


_services, schema = _build()


@schema.parametrize()
@settings(
    max_examples=3, deadline=None, phases=[Phase.explicit, Phase.generate], suppress_health_check=list(HealthCheck)
)
def test_api_conforms(case):
    case.call_and_validate(
        checks=[not_a_server_error, response_schema_conformance, content_type_conformance, status_code_conformance]
    )
