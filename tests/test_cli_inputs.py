"""Issue 17's CLI findings as regression tests: every bad input is one line naming the input and the fix (exit 2),
no traceback, nothing started. Most cases run the command in this process (fast); a few run it as a subprocess to
show the whole stderr a user sees."""

from __future__ import annotations

import os
import struct
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

REPO = Path(__file__).resolve().parents[1]
MODELS = ["lathe", "superquadric", "support-extrude", "mirror-complete", "scanner-tsdf@16"]


def one_line(result: tuple[int, str, str], *needles: str) -> str:
    code, out, err = result
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2 and len(lines) == 1 and lines[0].startswith("error: "), (code, out, err)
    assert "Traceback" not in out + err
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


@pytest.fixture(scope="module")
def router_dir(tmp_path_factory) -> Path:
    """A kNN router on handcrafted features of synthetic images, over four models and a configured scanner."""
    from scout.features.handcrafted import DIM, HandcraftedExtractor
    from scout.routing.evaluation.synthetic import synthetic_scores
    from scout.routing.registry import make_router
    from scout.routing.runtime.artifact import ArtifactMeta, save_router

    data = synthetic_scores(n_objects=8, views=3, d=DIM, seed=0)
    router = make_router("knn").fit(data.X, data.S, data.objects, data.categories, data.kinds, False, seed=0,
                                    names=MODELS)
    extractor = HandcraftedExtractor()
    costs = {m: {"latency_s": 30.0 if m == "lathe" else 1.0} for m in MODELS}
    return save_router(router, tmp_path_factory.mktemp("router") / "knn",
                       ArtifactMeta(extractor.name, extractor.version, feature_dim=DIM, model_costs=costs))


@pytest.fixture(scope="module")
def images(tmp_path_factory) -> dict[str, Path]:
    """A good image and every bad one of the issue: text named .png, truncated PNG, a 20000² decompression bomb."""
    root = tmp_path_factory.mktemp("images")
    rgb = np.full((64, 64, 3), 230, np.uint8)
    rgb[16:48, 20:44] = (150, 40, 40)
    Image.fromarray(rgb).save(root / "good.png")
    (root / "text.png").write_text("not an image, just a file named like one\n")
    blob = (root / "good.png").read_bytes()
    (root / "truncated.png").write_bytes(blob[: len(blob) // 2])
    Image.fromarray(rgb[:10, :10, 0]).save(root / "small-mask.png")
    write_bomb_png(root / "bomb.png", 20000)  # PIL itself refuses it at open (over twice its 89 MP limit)
    write_bomb_png(root / "bomb9k.png", 9000)  # 81 MP: under PIL's limit, over scout's 64 MP
    return {p.stem: p for p in root.iterdir()}


def write_bomb_png(path: Path, side: int) -> None:
    """A valid 1-bit PNG of side x side zeros: ~50 KB on disk, 400 MB+ once decoded (written row by row)."""
    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    packer, row = zlib.compressobj(9), b"\0" * (1 + side // 8)
    body = b"".join(packer.compress(row) for _ in range(side)) + packer.flush()
    header = struct.pack(">IIBBBBB", side, side, 1, 0, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", body) + chunk(b"IEND", b""))


@pytest.mark.parametrize("image, needles", [
    ("text", ("image", "text.png", "is not a readable image", "pass a PNG or JPEG image")),
    ("truncated", ("truncated.png", "damaged or truncated", "pass a PNG or JPEG image")),
    ("bomb", ("bomb.png", "too large to decode", "400000000 pixels", "decompression bomb")),
    ("bomb9k", ("bomb9k.png", "9000 x 9000 pixels", "decompression bomb", "downscaled")),
    ("missing", ("image file", "missing.png does not exist")),
])
def test_route_on_a_bad_image_is_one_line(scout_cli, router_dir, images, image, needles):
    path = images.get(image, images["good"].with_name("missing.png"))
    one_line(scout_cli("route", str(path), "--router", str(router_dir)), *needles)


@pytest.mark.parametrize("mask, needles", [
    ("text", ("mask", "text.png", "is not a readable image", "pass a PNG or JPEG mask")),
    ("small-mask", ("mask shape (10, 10) differs from the image's (64, 64)", "pass the mask of this image")),
    ("missing", ("mask file", "does not exist")),
])
def test_route_with_a_bad_mask_is_one_line(scout_cli, router_dir, images, mask, needles):
    path = images.get(mask, images["good"].with_name("missing.png"))
    one_line(scout_cli("route", str(images["good"]), "--router", str(router_dir), "--mask", str(path)), *needles)


def test_route_costs_refuse_negatives_and_name_configured_scanners(scout_cli, router_dir, images):
    good = str(images["good"])
    one_line(scout_cli("route", good, "--router", str(router_dir), "--cost", "lathe=-5"), "'lathe=-5'", "negative")
    one_line(scout_cli("route", good, "--router", str(router_dir), "--budget", "latency_s<=soon"), "not a number")
    code, out, err = scout_cli("route", good, "--router", str(router_dir), "--cost", "scanner-tsdf@16=inf,lathe=inf",
                               "--json")
    assert code in (0, None), err
    import json

    decision = json.loads(out)
    assert decision["costs_applied"]["scanner-tsdf@16"] is None
    assert decision["model"] not in ("lathe", "scanner-tsdf@16")


def test_a_hand_edited_router_cost_stops_routing(scout_cli, router_dir, images, tmp_path):
    import json
    import shutil

    edited = tmp_path / "edited"
    shutil.copytree(router_dir, edited)
    document = json.loads((edited / "router.json").read_text())
    document["meta"]["model_costs"]["lathe"]["latency_s"] = -1000
    (edited / "router.json").write_text(json.dumps(document))
    one_line(scout_cli("route", str(images["good"]), "--router", str(edited)), "does not match its sha256")


@pytest.mark.parametrize("argv, needles", [
    (("evaluate", "--seeds", "5-x"), ("--seeds", "'5-x' is not a seed")),
    (("evaluate", "--seeds", "9-5"), ("--seeds", "empty range")),
    (("evaluate", "--subspaces", "c0,nope"), ("unknown subspaces ['nope']", "c_dep")),
    (("evaluate", "--families", "memory,speed"), ("unknown cost families ['speed']", "latency_memory")),
    (("generate", "--workers", "0"), ("--workers", "greater than or equal to 1")),
    (("score", "--workers", "-1"), ("--workers",)),
    (("generate", "--size", "8"), ("--size",)),
    (("datasets", "add", "builtin", "--objects", "0"), ("--objects", "greater than or equal to 1")),
    (("datasets", "add", "builtin", "--objects", "-3"), ("--objects",)),
    (("datasets", "add", "ycb-pip", "--units", "mm"), ("--units applies to folder datasets",)),
    (("datasets", "add", "folder", ".", "--units", "furlong"), ("--units", "furlong")),
    (("pipeline", "--objects", "0"), ("--objects",)),
])
def test_out_of_range_options_are_refused_before_anything_starts(scout_cli, tmp_path, argv, needles):
    one_line(scout_cli("--data-dir", str(tmp_path / "data"), *argv), *needles)
    assert not (tmp_path / "data" / "warehouse.duckdb").exists() or argv[0] == "evaluate"


def test_data_dir_naming_a_file_is_one_line(scout_cli, tmp_path):
    afile = tmp_path / "notes.txt"
    afile.write_text("hello")
    one_line(scout_cli("--data-dir", str(afile), "status"), "--data-dir", "notes.txt is a file, not a folder")
    assert afile.read_text() == "hello"


def test_add_dataset_refuses_empty_counts_in_the_library_too(tmp_path):
    from flows.catalog import add_dataset
    from scout.errors import InvalidInputError
    from warehouse import Warehouse

    wh = Warehouse(tmp_path / "data")
    for objects in (0, -3):  # `objects or 24` made 0 into 24 objects
        with pytest.raises(InvalidInputError, match="--objects must be a whole number >= 1"):
            add_dataset(wh, "builtin", objects=objects)
    assert wh.rows("SELECT count(*) FROM objects") == [(0,)]


def test_route_on_a_text_file_prints_only_one_line_as_a_subprocess(router_dir, images):
    """The user's whole stderr: one red line, no traceback, exit 2 (the issue saw a PIL traceback)."""
    env = {**os.environ, "PYTHONPATH": str(REPO), "COLUMNS": "40"}
    proc = subprocess.run([sys.executable, "-m", "cli", "route", str(images["text"]), "--router", str(router_dir)],
                          cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert proc.stderr.startswith("error: image ") and "Traceback" not in proc.stderr and not proc.stdout
