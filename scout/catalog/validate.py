"""Validate one ground-truth mesh and turn it into an ObjectRecord.

A bad mesh becomes an invalid record (``valid=False``, ``error`` says why), never an exception, so one
broken file cannot stop a catalog run. Only an unsafe object name is refused outright, since the name
would become a path component.

Checks, in order: the mesh file is readable (hashed with sha256); the texture exists (an explicit one, or the
images an OBJ's own MTL names, which trimesh would otherwise drop without a word); the mesh loads
through ``load_object_mesh`` (canonical frame, metres); it is not empty; its vertices are finite; the
face indices are in range; it is not degenerate (at least 4 distinct vertices, some face with non-zero
area, vertices not all coplanar, so some volume); the scale is plausible: the bounding radius (the
smallest enclosing sphere, in metres) lies in [MIN_BOUNDING_RADIUS_M, MAX_BOUNDING_RADIUS_M].
"""

from __future__ import annotations

import math
import unicodedata
from dataclasses import dataclass
from pathlib import Path

import miniball
import numpy as np
import trimesh

from scout.catalog.mesh_io import UNIT_TO_METRES, load_object_mesh, path_to_uri
from scout.catalog.record import ObjectRecord
from scout.errors import InvalidInputError, ScoutError, UnsafeNameError
from scout.ids import check_safe_name, file_sha256, stable_hash

# Bounding radius limits for a tabletop object, in metres. A radius below 5 mm (a 1 cm object) is a
# speck or a mesh in metres read as millimetres. A radius above 5 m (a 10 m object) is a scene or
# a mesh in millimetres read as metres.
MIN_BOUNDING_RADIUS_M = 0.005
MAX_BOUNDING_RADIUS_M = 5.0

_AREA_EPS = 1e-12  # face area below this fraction of (largest extent)^2 counts as zero
_PLANAR_EPS = 1e-9  # smallest / largest singular value of the vertex cloud below this: coplanar


@dataclass(frozen=True)
class MeshReport:
    """What inspection measured on a mesh (merged topology) and the problems it found."""

    n_vertices: int
    n_faces: int
    watertight: bool
    bounding_radius: float
    problems: tuple[str, ...]


def bounding_sphere(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Centre and radius of the smallest sphere enclosing ``points`` (exact, via miniball)."""
    points = np.asarray(points, dtype=float)
    lo, hi = points.min(axis=0), points.max(axis=0)
    scale = float(np.max(hi - lo)) or 1.0
    unit = (points - lo) / scale  # miniball's tolerance is absolute: work at unit size
    # miniball is pure Python (about 6 s on 8k points), so run it on a core set grown from the extreme
    # points. The smallest ball of a subset that encloses every point is the smallest ball of them all.
    core = set(np.concatenate([unit.argmin(axis=0), unit.argmax(axis=0)]).tolist())
    rng = np.random.default_rng(0)
    while True:
        try:
            centre, r2 = miniball.get_bounding_ball(np.unique(unit[sorted(core)], axis=0), rng=rng)
        except np.linalg.LinAlgError:  # a numerically degenerate support set: trimesh's solver instead
            centre, radius = trimesh.nsphere.minimum_nsphere(points)
            return np.asarray(centre, dtype=float), float(radius)
        d2 = np.square(unit - centre).sum(axis=1)
        outside = np.flatnonzero(d2 > r2 * (1.0 + 1e-9) + 1e-12)
        if outside.size == 0:
            return lo + centre * scale, math.sqrt(float(d2.max())) * scale
        core.update(outside[np.argsort(d2[outside])[-8:]].tolist())


def inspect_mesh(mesh: trimesh.Trimesh) -> MeshReport:
    """Measure ``mesh`` (vertices merged by position) and list what makes it unusable as ground truth."""
    vertices = np.asarray(mesh.vertices, dtype=float)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    if len(vertices) == 0 or len(faces) == 0:
        return MeshReport(len(vertices), len(faces), False, 0.0,
                          (f"empty mesh ({len(vertices)} vertices, {len(faces)} faces)",))
    if not np.isfinite(vertices).all():
        return MeshReport(len(vertices), len(faces), False, 0.0, ("vertices have non-finite (NaN/inf) coordinates",))
    if faces.min() < 0 or faces.max() >= len(vertices):
        return MeshReport(len(vertices), len(faces), False, 0.0,
                          (f"face indices reach {faces.max()} but the mesh has {len(vertices)} vertices",))
    merged = trimesh.Trimesh(vertices, faces, process=False)
    merged.merge_vertices()  # texture seams split vertices; topology and counts need them joined
    problems = []
    distinct = merged.vertices
    if len(distinct) < 4:
        problems.append(f"degenerate mesh: only {len(distinct)} distinct vertices (a solid needs at least 4)")
    extent = float(np.max(np.ptp(distinct, axis=0)))
    if not (merged.area_faces > _AREA_EPS * extent**2).any():
        problems.append(f"degenerate mesh: all {len(faces)} faces have zero area")
    elif len(distinct) >= 4:
        spread = np.linalg.svd(distinct - distinct.mean(axis=0), compute_uv=False)
        if spread[-1] <= _PLANAR_EPS * spread[0]:
            problems.append("degenerate mesh: all vertices are coplanar (zero volume)")
    radius = 0.0 if problems else bounding_sphere(distinct)[1]
    if not problems and not MIN_BOUNDING_RADIUS_M <= radius <= MAX_BOUNDING_RADIUS_M:
        problems.append(
            f"absurd scale: bounding radius {radius:.4g} m is outside [{MIN_BOUNDING_RADIUS_M}, "
            f"{MAX_BOUNDING_RADIUS_M}] m; check the units the mesh was loaded with")
    return MeshReport(len(distinct), len(merged.faces), bool(merged.is_watertight), float(radius),
                      tuple(problems))


def obj_texture_problem(mesh_path: Path) -> str | None:
    """Why an OBJ's own materials cannot texture it (an MTL or a map_Kd image missing or unreadable), or None.

    trimesh loads such a file without its texture and says nothing, so the object would render untextured.
    """
    if mesh_path.suffix.lower() != ".obj":
        return None
    from PIL import Image

    text = mesh_path.read_text(errors="replace")
    for mtl_name in (line.split(maxsplit=1)[1].strip() for line in text.splitlines()
                     if line.startswith("mtllib ") and len(line.split()) > 1):
        mtl = mesh_path.parent / mtl_name
        if not mtl.is_file():
            return f"{mesh_path} names material file {mtl_name}, which does not exist; put it beside the OBJ"
        for line in mtl.read_text(errors="replace").splitlines():
            parts = line.split()
            if len(parts) < 2 or parts[0] != "map_Kd":
                continue
            image = mtl.parent / parts[-1]
            if not image.is_file():
                return f"texture {parts[-1]} named by {mtl} does not exist; put it beside the MTL or fix map_Kd"
            try:
                with Image.open(image) as opened:
                    opened.verify()
            except Exception as exc:  # PIL raises many types for a corrupt file
                return f"texture {image} named by {mtl} is not a readable image ({exc}); re-export it"
    return None


TYPICAL_RADIUS_M = 0.1  # a tabletop object: the units advice picks the unit that lands closest to it


def units_advice(radius_m: float, units: str) -> str:
    """How to add an object of absurd scale in the units its file is most likely in ('' when none fits)."""
    raw = radius_m / UNIT_TO_METRES[units]
    fits = [u for u, scale in UNIT_TO_METRES.items()
            if u != units and MIN_BOUNDING_RADIUS_M <= raw * scale <= MAX_BOUNDING_RADIUS_M]
    if not fits:
        return ""
    best = min(fits, key=lambda u: abs(math.log(raw * UNIT_TO_METRES[u] / TYPICAL_RADIUS_M)))
    return (f"; read as {best} it would measure {raw * UNIT_TO_METRES[best]:.3g} m: if its coordinates are in "
            f"{best}, add the folder again with --units {best}")


def make_record(dataset: str, name: str, category: str, mesh_path: Path, units: str = "m",
                texture_path: Path | None = None, source_meta: dict | None = None) -> ObjectRecord:
    """Validate one object's mesh into a record; raises only UnsafeNameError (for dataset or name)."""
    check_safe_name(dataset, "dataset name")
    check_safe_name(name, "object name")
    mesh_path = Path(mesh_path)
    fields = dict(dataset=dataset, name=name, category=category, mesh_uri=path_to_uri(mesh_path),
                  mesh_sha256="", units=units,
                  texture_uri=path_to_uri(texture_path) if texture_path is not None else None,
                  source_meta=dict(source_meta or {}))

    def invalid(error: str, **measured: object) -> ObjectRecord:
        return ObjectRecord(**fields, **measured, valid=False, error=error)

    if not mesh_path.is_file():
        return invalid(f"mesh file {mesh_path} does not exist")
    try:
        fields["mesh_sha256"] = file_sha256(str(mesh_path))
    except OSError as exc:
        return invalid(f"cannot read mesh file {mesh_path}: {exc}")
    if texture_path is not None and not Path(texture_path).is_file():
        return invalid(f"missing texture {texture_path} for mesh {mesh_path}")
    texture_problem = obj_texture_problem(mesh_path) if texture_path is None else None  # an explicit one replaces it
    try:
        mesh = load_object_mesh(fields["mesh_uri"], fields["texture_uri"], units)
    except ScoutError as exc:  # the loader's message already names the file
        return invalid(str(exc))
    except Exception as exc:  # any other reader failure is this object's problem, never the run's
        return invalid(f"cannot load mesh {mesh_path}: {type(exc).__name__}: {exc}")
    report = inspect_mesh(mesh)
    measured = dict(n_vertices=report.n_vertices, n_faces=report.n_faces, watertight=report.watertight,
                    bounding_radius=report.bounding_radius)
    if report.problems or texture_problem:
        absurd = report.bounding_radius > 0 and not (
            MIN_BOUNDING_RADIUS_M <= report.bounding_radius <= MAX_BOUNDING_RADIUS_M)
        advice = units_advice(report.bounding_radius, units) if absurd else ""
        problems = [f"{mesh_path}: " + "; ".join(report.problems) + advice] if report.problems else []
        return invalid("; ".join(problems + ([texture_problem] if texture_problem else [])), **measured)
    return ObjectRecord(**fields, **measured)


def fold_name(raw: str) -> str:
    """``raw`` with accents removed (``Pokémon`` -> ``Pokemon``), so real dataset names pass check_safe_name."""
    return "".join(c for c in unicodedata.normalize("NFKD", raw) if not unicodedata.combining(c))


def record_from_disk(dataset: str, raw_name: str, category: str, mesh_path: Path, units: str = "m",
                     texture_path: Path | None = None, source_meta: dict | None = None) -> ObjectRecord:
    """make_record for a name read from disk: an unsafe name becomes an invalid record, not an exception.

    The refused record is named ``unsafe-<hash of the raw name>`` and keeps the raw name in
    ``source_meta["unsafe_name"]``, so the failure is stored and the unsafe text never becomes a path.
    """
    meta = dict(source_meta or {})
    name = fold_name(raw_name)
    if name != raw_name:
        meta["source_name"] = raw_name
    try:
        return make_record(dataset, name, category, mesh_path, units, texture_path, meta)
    except UnsafeNameError as exc:
        check_safe_name(dataset, "dataset name")  # a bad dataset argument is the caller's error: raise
        return ObjectRecord(dataset=dataset, name="unsafe-" + stable_hash("unsafe-name", raw_name, length=12),
                            category=category, mesh_uri=path_to_uri(mesh_path), mesh_sha256="",
                            units=units, valid=False, error=str(exc),
                            source_meta={**meta, "unsafe_name": raw_name})


def check_limit(limit: int | None) -> int | None:
    """A loader's ``limit`` argument (None = all); raises InvalidInputError for a negative count."""
    if limit is not None and (isinstance(limit, bool) or not isinstance(limit, int) or limit < 0):
        raise InvalidInputError(f"limit must be a non-negative integer or None, got {limit!r}")
    return limit
