"""Custom line types stored by users; the built-in catalog lives in :mod:`sim.catalog`, not in the DB.

Columns mirror :class:`sim.line_type.LineType` field by field (units in the names), so validation is the
dataclass's and the JSON form is identical.
"""

from __future__ import annotations

from datetime import datetime

from sqlalchemy import Float, String
from sqlalchemy.orm import Mapped, mapped_column

from server.db.base import Base, UTCDateTime, created_at_column, id_column, utcnow
from sim.line_type import LineType


class LineTypeRow(Base):
    """A user-defined line type (names are unique across the catalog and the DB)."""

    __tablename__ = "line_types"

    id: Mapped[str] = id_column("lt")
    name: Mapped[str] = mapped_column(String(64), nullable=False, unique=True)
    outer_diameter_mm: Mapped[float] = mapped_column(Float, nullable=False)
    bending_stiffness_Nm2: Mapped[float] = mapped_column(Float, nullable=False)
    linear_density_kg_m: Mapped[float] = mapped_column(Float, nullable=False)
    friction: Mapped[float] = mapped_column(Float, nullable=False)
    clearance_mm: Mapped[float] = mapped_column(Float, nullable=False)
    sleeve_length_mm: Mapped[float] = mapped_column(Float, nullable=False)
    created_at: Mapped[datetime] = created_at_column()
    updated_at: Mapped[datetime] = mapped_column(UTCDateTime(), nullable=False, default=utcnow, onupdate=utcnow)

    def to_line_type(self) -> LineType:
        return LineType(
            name=self.name,
            outer_diameter_mm=self.outer_diameter_mm,
            bending_stiffness_Nm2=self.bending_stiffness_Nm2,
            linear_density_kg_m=self.linear_density_kg_m,
            friction=self.friction,
            clearance_mm=self.clearance_mm,
            sleeve_length_mm=self.sleeve_length_mm,
        )

    def assign(self, line: LineType) -> None:
        """Copy every field of a validated :class:`LineType` into the row."""
        for key, value in line.to_dict().items():
            setattr(self, key, value)
