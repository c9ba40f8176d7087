"""One row model per warehouse table: field names are the DDL's columns (migrations/), types its types.

Tasks build their rows with these models; the warehouse validates every inserted row against its table's
model (warehouse/validate.py). A column the DDL fills itself (``created_at``, ``registered_at``) may be left
out; a nullable column defaults to NULL. ``KEY`` is the table's primary key, named in validation errors.
"""

from __future__ import annotations

import json
from datetime import datetime
from typing import Annotated, Any, ClassVar, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, field_validator, model_validator


def json_value(value: Any) -> Any:
    """A JSON column's value: a dict or list (encoded on insert) or JSON text (as DuckDB returns it)."""
    if isinstance(value, str):
        try:
            json.loads(value)
        except ValueError as exc:
            raise ValueError(f"a JSON column's text must be JSON ({exc})") from None
    elif not isinstance(value, (dict, list)):
        raise ValueError(f"a JSON column takes a dict, a list or JSON text, not {type(value).__name__}")
    return value


Json = Annotated[Any, AfterValidator(json_value)]


def db_default() -> Any:
    """A column the DDL fills when the row leaves it out (DEFAULT current_timestamp); given, it is checked."""
    return Field(default=None, json_schema_extra={"db_default": True})


def fixed(n: int) -> Any:
    """A DOUBLE[n] column (row-major matrix), or NULL."""
    return Field(default=None, min_length=n, max_length=n)


class Row(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    TABLE: ClassVar[str]
    KEY: ClassVar[tuple[str, ...]]
    LENGTHS: ClassVar[dict[str, str]] = {}  # list column -> the column that holds its length

    def to_row(self) -> dict:
        """The columns this row sets (left-out ones take the DDL's default). Rows are flat, so the validated
        field values are the dump; reading them directly is ~10x faster than model_dump on 10k feature rows."""
        return {name: value for name, value in self.__dict__.items() if name in self.model_fields_set}


class DatasetRow(Row):
    TABLE, KEY = "datasets", ("dataset",)
    dataset: str
    source: str
    root_uri: str | None = None
    params: Json | None = None
    created_at: datetime = db_default()


class ObjectRow(Row):
    TABLE, KEY = "objects", ("object_id",)
    object_id: str
    dataset: str
    name: str
    category: str | None = None
    mesh_uri: str | None = None
    mesh_sha256: str | None = None
    texture_uri: str | None = None
    units: str | None = None
    n_vertices: int | None = None
    n_faces: int | None = None
    watertight: bool | None = None
    bounding_radius: float | None = None
    valid: bool
    error: str | None = None
    source_meta: Json | None = None
    created_at: datetime = db_default()


class ViewRow(Row):
    TABLE, KEY = "views", ("view_id",)
    view_id: str
    object_id: str
    protocol: str
    elevation: float | None = None
    azimuth: float | None = None
    distance: float | None = None
    lighting: str
    width: int | None = None
    height: int | None = None
    K: list[float] | None = fixed(9)
    cam_to_world: list[float] | None = fixed(16)
    image_uri: str | None = None
    depth_uri: str | None = None
    mask_uri: str | None = None
    camera_uri: str | None = None
    image_sha256: str | None = None
    renderer: str
    created_at: datetime = db_default()


class ModelRow(Row):
    TABLE, KEY = "models", ("model", "model_version")
    model: str
    model_version: str
    kind: Literal["viewpoint_dependent", "view_invariant"]
    inputs: list[str] | None = None
    declared_costs: Json | None = None
    resources: Json | None = None
    recipe: Json | None = None
    registered_at: datetime = db_default()


class ModelRemovalRow(Row):
    TABLE, KEY = "model_removals", ("model",)
    model: str
    removed_at: datetime = db_default()


class ReconstructionRow(Row):
    TABLE, KEY = "reconstructions", ("recon_id",)
    recon_id: str
    view_id: str | None = None
    object_id: str
    model: str
    model_version: str
    status: Literal["ok", "failed", "timeout"]
    error: str | None = None
    mesh_uri: str | None = None
    mesh_sha256: str | None = None
    wall_s: float | None = None
    peak_mem_mb: float | None = None  # the model's whole process tree
    created_at: datetime = db_default()
    peak_gpu_mem_mb: float | None = None  # None where no GPU was visible (migration 0007)

    @field_validator("error")
    @classmethod
    def _short_error(cls, value: str | None) -> str | None:
        """At most 2000 characters: the start (what failed) and the end (the output's last words)."""
        return value if not value or len(value) <= 2000 else value[:1000] + " [...] " + value[-993:]


class RegistrationRow(Row):
    TABLE, KEY = "registrations", ("recon_id", "method", "method_version")
    recon_id: str
    method: str
    method_version: str
    transform: list[float] | None = fixed(16)
    params: Json | None = None
    chamfer_before: float | None = None
    chamfer_after: float | None = None
    seconds: float | None = None
    created_at: datetime = db_default()


class MetricRow(Row):
    TABLE, KEY = "metrics", ("metric", "metric_version")
    metric: str
    metric_version: str
    direction: Literal["lower", "higher"]
    worst_value: float
    params: Json | None = None
    registered_at: datetime = db_default()


class ScoreRow(Row):
    TABLE, KEY = "scores", ("recon_id", "metric", "metric_version")
    recon_id: str
    metric: str
    metric_version: str
    value: float
    failed: bool
    seconds: float | None = None
    registration_version: str | None = None
    created_at: datetime = db_default()


class FeatureRow(Row):
    TABLE, KEY = "features", ("view_id", "extractor", "extractor_version")
    LENGTHS = {"vector": "dim"}
    view_id: str
    extractor: str
    extractor_version: str
    dim: int
    vector: list[float]
    created_at: datetime = db_default()
    inputs: list[str] | None = None  # what the extractor read: rgb, mask, depth, elevation (migration 0007)

    @model_validator(mode="after")
    def _dim_is_the_length(self) -> FeatureRow:
        if len(self.vector) != self.dim:
            raise ValueError(f"vector has {len(self.vector)} values but dim is {self.dim}")
        return self


class RouterRunRow(Row):
    TABLE, KEY = "router_runs", ("run_id",)
    run_id: str
    router: str
    dataset: str
    metric: str
    extractor: str
    params: Json | None = None
    models: Json | None = None
    train_fingerprint: str
    n_train: int | None = None
    artifact_uri: str | None = None
    seconds: float | None = None
    created_at: datetime = db_default()


class EvaluationRunRow(Row):
    TABLE, KEY = "evaluation_runs", ("run_id",)
    run_id: str
    dataset: str
    metric: str
    params: Json | None = None
    created_at: datetime = db_default()


class EvaluationRow(Row):
    TABLE, KEY = "evaluations", ("run_id", "router", "seed", "subspace")
    run_id: str
    dataset: str
    metric: str
    router: str
    seed: int
    subspace: str
    regret: float | None = None
    aiq: float | None = None
    extras: Json | None = None


class EvaluationCurveRow(Row):
    TABLE, KEY = "evaluation_curves", ("run_id", "router", "seed", "family")
    run_id: str
    router: str
    seed: int
    family: str
    cost: list[float]
    utility: list[float]


class EvaluationChoiceRow(Row):
    TABLE, KEY = "evaluation_choices", ("run_id", "router", "seed", "view_id")
    run_id: str
    router: str
    seed: int
    view_id: str
    chosen: str
    best: str


class ExperimentRunRow(Row):
    TABLE, KEY = "experiment_runs", ("run_id",)
    run_id: str
    analysis: Literal["proxy_ablation", "scalability", "sweep", "policy"]
    dataset: str
    metric: str
    params: Json | None = None
    created_at: datetime = db_default()


class ProxyAblationRow(Row):
    TABLE, KEY = "experiment_proxy_ablation", ("run_id", "seed", "z_mode", "subspace")
    run_id: str
    seed: int
    router: str
    z_mode: str
    subspace: str
    regret: float
    baseline_regret: float


class ScalabilityRow(Row):
    TABLE, KEY = "experiment_scalability", ("run_id", "seed", "router", "n_invariant", "subspace")
    run_id: str
    seed: int
    router: str
    n_invariant: int
    subspace: str
    regret: float
    baseline_regret: float
    retrained: bool


class SweepRow(Row):
    TABLE, KEY = "experiment_sweeps", ("run_id", "seed", "value_index")
    run_id: str
    seed: int
    router: str
    param: str
    value_index: int
    value: str  # JSON text: a number, a boolean or a choice
    subspace: str
    regret: float
    baseline_regret: float


class PolicyRow(Row):
    TABLE, KEY = "experiment_policy", ("run_id", "seed", "router", "subspace", "grouping", "group_label", "model")
    run_id: str
    seed: int
    router: str
    subspace: str
    grouping: str
    group_label: str
    model: str
    chosen: float
    best: float
    n_rows: int


class GraspExperimentRow(Row):
    TABLE, KEY = "grasp_experiments", ("experiment_id",)
    experiment_id: str
    kind: Literal["grasp", "pick"]
    routing_id: str
    params: Json | None = None
    created_at: datetime = db_default()


class GraspChoiceRow(Row):
    TABLE, KEY = "grasp_choices", ("routing_id", "view_id", "setting")
    routing_id: str
    view_id: str
    setting: Literal["novel_view", "novel_object"]
    router: str
    metric: str
    chosen: str
    n_train: int


class GraspPickRow(Row):
    TABLE, KEY = "grasp_picks", ("recon_id", "pick_version")
    recon_id: str
    pick_version: str
    attempts: int = Field(gt=0)
    successes: int = Field(ge=0)
    executed: int = Field(ge=0)
    failed: bool
    error: str | None = None
    rises: list[float] | None = None
    cpu_s: float | None = None
    params: Json | None = None
    created_at: datetime = db_default()


ROW_MODELS: dict[str, type[Row]] = {model.TABLE: model for model in (
    DatasetRow, ObjectRow, ViewRow, ModelRow, ModelRemovalRow, ReconstructionRow, RegistrationRow, MetricRow, ScoreRow, FeatureRow,
    RouterRunRow, EvaluationRunRow, EvaluationRow, EvaluationCurveRow, EvaluationChoiceRow,
    ExperimentRunRow, ProxyAblationRow, ScalabilityRow, SweepRow, PolicyRow,
    GraspExperimentRow, GraspChoiceRow, GraspPickRow)}
