"""Schemas shared by every resource: errors and paginated lists."""

from __future__ import annotations

from typing import Any, Generic, TypeVar

from pydantic import BaseModel, ConfigDict, Field

from server.workflows.seeds import MAX_SEED

T = TypeVar("T")


class ErrorPublic(BaseModel):
    """Every 4xx body: what is wrong, with which field, and what would be accepted."""

    error: str = Field(description="not_found | conflict | invalid | unauthorized | too_large")
    message: str
    field: str | None = None
    allowed: str | None = None
    errors: list[dict[str, Any]] = Field(default_factory=list, description="all validation problems")


class PagePublic(BaseModel, Generic[T]):
    """One page of a list."""

    items: list[T]
    total: int = Field(ge=0, description="matching items overall")
    limit: int
    offset: int


class StrictModel(BaseModel):
    """Request bodies: unknown keys are errors (a typo must not be silently ignored)."""

    model_config = ConfigDict(extra="forbid")


class ORMModel(BaseModel):
    model_config = ConfigDict(from_attributes=True)


#: Seeds are stored as 32-bit integers.
SeedField = Field(0, ge=0, le=MAX_SEED, description="random seed (reproducible runs)")
