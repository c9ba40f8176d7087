"""The object record every catalog source produces (one row of the `objects` table)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

from scout.ids import object_id


@dataclass(frozen=True)
class ObjectRecord:
    """A ground-truth object: where its mesh lives and what validation found.

    ``mesh_uri``/``texture_uri`` are ``file://`` absolute paths (or fsspec URLs). ``units`` is the
    unit of the file's coordinates ("m", "cm", "mm" or "in"); loading converts to metres.
    An invalid record keeps ``valid=False`` and the reason in ``error``; it is stored, never rendered.
    """

    dataset: str
    name: str
    category: str
    mesh_uri: str
    mesh_sha256: str
    units: str = "m"
    texture_uri: str | None = None
    n_vertices: int = 0
    n_faces: int = 0
    watertight: bool = False
    bounding_radius: float = 0.0
    valid: bool = True
    error: str | None = None
    source_meta: dict = field(default_factory=dict)

    @property
    def object_id(self) -> str:
        return object_id(self.dataset, self.name)

    def to_row(self) -> dict:
        row = asdict(self)
        row["object_id"] = self.object_id
        return row
