"""Reconstruct one view with a named built-in model, from files: the command-line end of the external adapter.

    python -m scout.reconstruct.one_shot --model lathe --image view.png --camera camera.json --out mesh.ply

The inputs are the files ``scout.reconstruct.external.write_view_files`` writes; the mesh is written
atomically in the format its extension names. Exit codes: 0 success, 1 the model failed
(a ReconstructionError), 2 bad input (unknown model, unreadable files, missing inputs).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import trimesh

from scout.errors import InvalidInputError, MissingResourceError
from scout.reconstruct.contract import ReconstructionError, ViewpointModel
from scout.reconstruct.external import read_view_files
from scout.reconstruct.mesh_checks import InvalidMeshError, check_output_mesh

MESH_SUFFIXES = {".ply", ".obj", ".stl", ".glb", ".off"}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m scout.reconstruct.one_shot",
                                     description="Reconstruct one view with a named built-in viewpoint-dependent "
                                                 "model and write the mesh.")
    parser.add_argument("--model", required=True, help="registered model name, e.g. lathe")
    parser.add_argument("--image", required=True, type=Path, help="RGB image (PNG)")
    parser.add_argument("--depth", type=Path, help="z-depth map in metres (.npy, float32, 0 = none)")
    parser.add_argument("--mask", type=Path, help="object mask (PNG, nonzero = object)")
    parser.add_argument("--camera", required=True, type=Path,
                        help="JSON with K (3x3) and cam_to_world (4x4, OpenCV axes)")
    parser.add_argument("--out", required=True, type=Path, help=f"mesh to write ({', '.join(sorted(MESH_SUFFIXES))})")
    parser.add_argument("--seed", type=int, default=0, help="seed of the model's random choices")
    return parser


def _export_atomic(mesh: trimesh.Trimesh, out: Path) -> None:
    """Write to a temporary name beside ``out`` and rename, so a reader never sees half a mesh."""
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp-{os.getpid()}{out.suffix}")
    try:
        mesh.export(tmp, file_type=out.suffix[1:])
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)


def main(argv: list[str] | None = None) -> int:
    """Run the model the arguments name; return the exit code (messages go to stderr)."""
    args = build_parser().parse_args(argv)
    from scout.reconstruct.registry import get_model

    try:
        if args.out.suffix.lower() not in MESH_SUFFIXES:
            raise InvalidInputError(f"--out {args.out} must end in one of {sorted(MESH_SUFFIXES)}")
        model = get_model(args.model)
        if not isinstance(model, ViewpointModel):
            raise InvalidInputError(f"model {args.model!r} is {model.spec.kind.value}; one_shot runs "
                                    f"viewpoint-dependent models on one view")
        view = read_view_files(args.image, args.camera, args.depth, args.mask)
        view.require(args.model, *(n for n in ("depth", "mask") if n in model.spec.inputs))
    except (InvalidInputError, MissingResourceError) as exc:
        print(f"one_shot: bad input: {exc}", file=sys.stderr)
        return 2
    try:
        mesh = check_output_mesh(model.reconstruct(view, seed=args.seed))
    except (ReconstructionError, InvalidMeshError) as exc:
        print(f"one_shot: model {args.model!r} failed: {exc}", file=sys.stderr)
        return 1
    _export_atomic(mesh, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
