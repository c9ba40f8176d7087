"""Dataset sources: each yields validated ObjectRecords; meshes load through one canonical loader."""

from scout.catalog.record import ObjectRecord
from scout.catalog.mesh_io import load_object_mesh

__all__ = ["ObjectRecord", "load_object_mesh"]
