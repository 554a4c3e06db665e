"""Heavy calls that job functions hand to the task executor (a Dask worker process or a thread).

(Insertions use the one runner of every fan-out, :func:`server.workflows.insertion.insertion_task`.)

Module-level functions with plain arguments so Dask can ship them; they return domain objects to the job
thread, which stores them. Nothing here touches the database or the artifact store.
"""

from __future__ import annotations

from typing import Any

from learning.dataset import Dataset


def train_task(
    datasets: list[Dataset], *, n_prototypes: int, learning_rate: float, epochs: int, seed: int
) -> tuple[Any, dict[str, Any]]:
    """Fit the LVQ network: returns ``(model, metrics)``."""
    from server.workflows.training import train_model

    result = train_model(datasets, n_prototypes=n_prototypes, learning_rate=learning_rate, epochs=epochs, seed=seed)
    return result.model, result.metrics


def generate_task(
    source: Dataset, target: dict[str, Any], *, n_samples: int, seed: int, calibration: Dataset | None
) -> Dataset:
    """Fuzzy virtual data for the target line type."""
    from server.workflows.generation import generate_for_line
    from sim.line_type import LineType

    return generate_for_line(
        source, LineType.from_dict(target), n_samples=n_samples, seed=seed, calibration=calibration
    )


def record_case_task(line: dict[str, Any], case: int, seed: int) -> Any:
    """One scripted probe case with its 1 kHz trace (a :class:`server.workflows.probe.CaseRecording`)."""
    from server.workflows.probe import record_case
    from sim.line_type import LineType

    return record_case(LineType.from_dict(line), case, seed=seed, keep_trace=True)
