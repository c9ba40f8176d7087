"""Row models for what tasks return and flows insert; field names match the DDL in migrations/."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator


class Row(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    def to_row(self) -> dict:
        return self.model_dump()


class ViewRow(Row):
    view_id: str
    object_id: str
    protocol: str
    elevation: float | None
    azimuth: float | None
    distance: float | None
    lighting: str
    width: int
    height: int
    K: list[float] = Field(min_length=9, max_length=9)
    cam_to_world: list[float] = Field(min_length=16, max_length=16)
    image_uri: str
    depth_uri: str | None
    mask_uri: str | None
    camera_uri: str | None
    image_sha256: str
    renderer: str


class ReconstructionRow(Row):
    recon_id: str
    view_id: str | None
    object_id: str
    model: str
    model_version: str
    status: Literal["ok", "failed", "timeout"]
    error: str | None
    mesh_uri: str | None
    mesh_sha256: str | None
    wall_s: float
    peak_mem_mb: float | None

    @field_validator("error")
    @classmethod
    def _short_error(cls, value: str | None) -> str | None:
        return value[-2000:] if value else value


class RegistrationRow(Row):
    recon_id: str
    method: str
    method_version: str
    transform: list[float] = Field(min_length=16, max_length=16)
    params: dict
    chamfer_before: float | None
    chamfer_after: float | None
    seconds: float


class ScoreRow(Row):
    recon_id: str
    metric: str
    metric_version: str
    value: float
    failed: bool
    seconds: float
    registration_version: str | None


class FeatureRow(Row):
    view_id: str
    extractor: str
    extractor_version: str
    dim: int
    vector: list[float]
