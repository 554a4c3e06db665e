"""Every table, one module per entity; importing this package fills ``Base.metadata`` completely."""

from server.db.base import Base
from server.db.models.artifact import Artifact
from server.db.models.dataset import DatasetRow
from server.db.models.job import Job, JobTaskResult
from server.db.models.line_type import LineTypeRow
from server.db.models.model import ModelRow
from server.db.models.recording import SAMPLE_COLUMNS, FeatureSample, Recording, RecordingChunk
from server.db.models.run import Run
from server.db.models.sweep import Sweep

__all__ = [
    "Artifact",
    "Base",
    "DatasetRow",
    "FeatureSample",
    "Job",
    "JobTaskResult",
    "LineTypeRow",
    "ModelRow",
    "Recording",
    "RecordingChunk",
    "SAMPLE_COLUMNS",
    "Run",
    "Sweep",
]
