"""The built-in procedural household set: textured objects in the eight YCB categories, made by our code.

Deterministic by seed: object i depends only on (seed, i), so a larger ``n_objects`` extends a smaller
set. Categories take turns (object i is in category i mod 8) and each category cycles through its
kinds and styles, so every category shows variety. Objects are written as OBJ + MTL + PNG (trimesh's
GLB round trip returns a PBR material without ``.image``, OBJ returns the plain textured material the
other sources give).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import trimesh
from trimesh.exchange.obj import export_obj

from scout.catalog.procedural import balls, containers, kitchen, produce, toys, tools
from scout.catalog.procedural.assemble import POSITION_DIGITS, assemble
from scout.catalog.procedural.surface import Part
from scout.atomic import fsync_dir, write_bytes_atomic
from scout.catalog.record import ObjectRecord
from scout.catalog.validate import make_record
from scout.errors import ArtifactError, InvalidInputError
from scout.ids import check_safe_name

BUILTIN_CATEGORIES = ("Can", "Package", "Bottle", "Fruit", "Kitchenware", "Tool", "Toy", "Ball")
BUILTIN_VERSION = "1"  # bump when any generator changes its output

Maker = Callable[[np.random.Generator, int], list[Part]]

KINDS: dict[str, tuple[tuple[str, Maker], ...]] = {
    "Can": (("can", containers.make_can),),
    "Package": (("box", containers.make_package),),
    "Bottle": (("bottle", containers.make_bottle),),
    "Fruit": (("banana", produce.make_banana), ("apple", produce.make_apple), ("orange", produce.make_orange),
              ("lemon", produce.make_lemon), ("pear", produce.make_pear)),
    "Kitchenware": (("mug", kitchen.make_mug), ("bowl", kitchen.make_bowl), ("pitcher", kitchen.make_pitcher),
                    ("plate", kitchen.make_plate)),
    "Tool": (("hammer", tools.make_hammer), ("drill", tools.make_drill), ("screwdriver", tools.make_screwdriver),
             ("spatula", tools.make_spatula)),
    "Toy": (("blocks", toys.make_blocks), ("car", toys.make_car), ("tetromino", toys.make_tetromino),
            ("figure", toys.make_figure)),
    "Ball": (("tennis", balls.make_tennis), ("soccer", balls.make_soccer), ("golf", balls.make_golf),
             ("baseball", balls.make_baseball), ("basketball", balls.make_basketball), ("beachball", balls.make_beach)),
}

MESH_FILE, MTL_FILE, TEXTURE_FILE = "mesh.obj", "mesh.mtl", "texture.png"


@dataclass(frozen=True)
class BuiltinObject:
    """One generated object: a single textured mesh (TextureVisuals with uv and a PIL image), metres, z-up."""

    name: str
    category: str
    kind: str
    index: int
    mesh: trimesh.Trimesh


def _check_count(n_objects: int, seed: int) -> None:
    for label, value in (("n_objects", n_objects), ("seed", seed)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
            raise InvalidInputError(f"{label} must be a non-negative integer, got {value!r}")


def builtin_object(index: int, seed: int = 0) -> BuiltinObject:
    """Object ``index`` of the set for ``seed``: category index mod 8, kind and style by the turn after that."""
    _check_count(index, seed)
    category = BUILTIN_CATEGORIES[index % len(BUILTIN_CATEGORIES)]
    turn = index // len(BUILTIN_CATEGORIES)
    kinds = KINDS[category]
    kind, maker = kinds[turn % len(kinds)]
    rng = np.random.default_rng([int(seed), int(index)])
    mesh = assemble(maker(rng, turn // len(kinds) if len(kinds) > 1 else turn))
    mesh.visual.material = trimesh.visual.material.SimpleMaterial(
        image=mesh.visual.material.image, diffuse=[255, 255, 255, 255], ambient=[255, 255, 255, 255],
        specular=[40, 40, 40, 255], glossiness=10.0, name="texture")  # the texture is the albedo: no 0.4 tint
    return BuiltinObject(f"{kind}_{index:02d}", category, kind, index, mesh)


def generate_builtin(n_objects: int = 24, seed: int = 0) -> list[BuiltinObject]:
    """The first ``n_objects`` objects of the set for ``seed``."""
    _check_count(n_objects, seed)
    return [builtin_object(i, seed) for i in range(n_objects)]


def object_files(mesh: trimesh.Trimesh) -> dict[str, bytes]:
    """The OBJ, MTL and PNG bytes of one textured mesh (deterministic: same mesh, same bytes)."""
    text, extra = export_obj(mesh, include_normals=False, include_texture=True, return_texture=True,
                             mtl_name=MTL_FILE, digits=POSITION_DIGITS)
    if set(extra) != {MTL_FILE, TEXTURE_FILE}:  # the material is named "texture", so its image is texture.png
        raise ArtifactError(f"OBJ export gave files {sorted(extra)}; expected {MTL_FILE} and {TEXTURE_FILE}")
    return {MESH_FILE: text.encode(), **extra}


def write_if_changed(path: Path, data: bytes) -> bool:
    """Atomically write ``data`` to ``path`` unless it already holds them."""
    if path.is_file() and path.stat().st_size == len(data) and path.read_bytes() == data:
        return False
    write_bytes_atomic(path, data)
    return True


def write_builtin(out_dir: Path, n_objects: int = 24, seed: int = 0, dataset: str = "builtin") -> list[ObjectRecord]:
    """Write the set as ``out_dir/<name>/mesh.obj + mesh.mtl + texture.png`` and return validated records.

    Idempotent: files that already hold the same bytes are left alone. The texture is written before
    the OBJ that needs it, so a present OBJ always has its material and image.
    """
    check_safe_name(dataset, "dataset name")
    out_dir = Path(out_dir)
    records = []
    for obj in generate_builtin(n_objects, seed):
        folder = out_dir / check_safe_name(obj.name, "object name")
        folder.mkdir(parents=True, exist_ok=True)
        files = object_files(obj.mesh)
        changed = [write_if_changed(folder / name, files[name]) for name in (TEXTURE_FILE, MTL_FILE, MESH_FILE)]
        if any(changed):
            fsync_dir(folder)
        meta = {"generator": "scout.catalog.builtin", "generator_version": BUILTIN_VERSION, "seed": int(seed),
                "index": obj.index, "kind": obj.kind}
        records.append(make_record(dataset, obj.name, obj.category, folder / MESH_FILE, "m",
                                   folder / TEXTURE_FILE, meta))
    return records
