"""Line-type schemas (lengths in mm, EI in N·m², density in kg/m; ranges are LineType's)."""

from __future__ import annotations

from pydantic import BaseModel, Field

from server.api.schemas.common import SegmentName, StrictModel


class LineTypeCreate(StrictModel):
    name: SegmentName
    outer_diameter_mm: float = Field(ge=5.0, le=40.0)
    bending_stiffness_Nm2: float = Field(ge=0.05, le=2000.0)
    linear_density_kg_m: float = Field(ge=0.02, le=5.0)
    friction: float = Field(ge=0.0, le=1.5)
    clearance_mm: float = Field(gt=0.0, le=5.0)
    sleeve_length_mm: float = Field(ge=20.0, le=400.0)


class LineTypeUpdate(StrictModel):
    name: SegmentName | None = None
    outer_diameter_mm: float | None = Field(None, ge=5.0, le=40.0)
    bending_stiffness_Nm2: float | None = Field(None, ge=0.05, le=2000.0)
    linear_density_kg_m: float | None = Field(None, ge=0.02, le=5.0)
    friction: float | None = Field(None, ge=0.0, le=1.5)
    clearance_mm: float | None = Field(None, gt=0.0, le=5.0)
    sleeve_length_mm: float | None = Field(None, ge=20.0, le=400.0)


class LineTypePublic(BaseModel):
    name: str
    builtin: bool
    outer_diameter_mm: float
    bending_stiffness_Nm2: float
    linear_density_kg_m: float
    friction: float
    clearance_mm: float
    sleeve_length_mm: float
