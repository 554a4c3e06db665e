"""Fixtures for the WEB tests: Services on a temporary SQLite, a stored model and dataset, a studio.

Jobs run on the in-process thread executor (no Dask). The studio binds 127.0.0.1 on a free port and is
always stopped by the fixture.
"""

from __future__ import annotations

from pathlib import Path

from learning.dataset import Dataset
from learning.lvq import LVQClassifier
from server.db.migrate import upgrade
from server.services import Services
from server.settings import Settings
from tests.server.api_support import synthetic_dataset as api_synthetic_dataset


def make_services(tmp_path: Path) -> Services:
    settings = Settings(_env_file=None, data_dir=tmp_path / "data", dask_scheduler="threads")
    services = Services(settings)
    upgrade(services.db.engine)
    services.start()
    return services


def synthetic_dataset(*, per_class: int = 10, seed: int = 0, line: str = "A") -> Dataset:
    """The API tests' separable 18-class dataset, smaller by default for the studio tests."""
    return api_synthetic_dataset(per_class=per_class, seed=seed, line=line)


def store_model(services: Services) -> str:
    """A small LVQ fitted on the synthetic dataset, stored through Services; returns its id."""
    data = synthetic_dataset()
    model = LVQClassifier(n_prototypes=18, max_epochs=5, random_state=0).fit(data.X, data.y)
    return services.models.store(model, name="test lvq", origin="training", metrics={"accuracy": 1.0}).id
