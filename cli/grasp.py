"""`scout grasp MESH`: parallel-jaw grasp proposals on any mesh file, as JSON for a robot or as a table."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import typer

from cli.context import err
from cli.options import Units

app = typer.Typer()


def load_grasp_mesh(path: Path, units: str):
    """The mesh file in metres, in its own axes (no recentring: the robot's poses are in the file's frame)."""
    from scout.catalog.mesh_io import UNIT_TO_METRES, read_mesh_file
    from scout.errors import InvalidInputError
    from scout.grasp.surface import MeshQuery

    mesh = read_mesh_file(path)
    mesh.apply_scale(UNIT_TO_METRES[units])
    if MeshQuery(mesh).empty:
        raise InvalidInputError(f"mesh {path} has no usable triangle (every face is degenerate or non-finite); "
                                "pass a triangle mesh with some area")
    return mesh


@app.command("grasp")
def grasp(mesh: Path = typer.Argument(..., help="A mesh file (ply, obj, stl, glb, off ...)."),
          gripper: str = typer.Option("robotiq-2f85", help="robotiq-2f85 or franka."),
          n: int = typer.Option(100, min=1, max=10_000, help="Proposals wanted."),
          seed: int = typer.Option(0, min=0, help="Sampling seed (same seed, same proposals)."),
          units: Units = typer.Option(Units.m, help="The file's length unit (poses come out in metres)."),
          table: bool = typer.Option(False, "--table", help="A support table at the mesh's lowest z: grasps and "
                                                            "their 10 cm pre-grasps stay above it."),
          as_json: bool = typer.Option(False, "--json", help="Print JSON (pose 4x4, width, opening, score, gripper) "
                                                             "instead of a table.")) -> None:
    """Plan collision-free antipodal grasps on MESH (the same scout.grasp.propose the robot runtime calls): poses
    in the mesh file's axes, in metres; x closes the fingers, z approaches, the origin lies between the pads."""
    from scout.grasp import get_gripper, propose

    grip = get_gripper(gripper)  # an unknown gripper is one line before the mesh is read
    loaded = load_grasp_mesh(mesh, units.value)
    table_z = float(loaded.bounds[0, 2]) if table else None
    grasps = propose(loaded, grip, n=n, seed=seed, table_z=table_z)
    if as_json:
        doc = {"mesh": str(mesh), "units": "m", "frame": "the mesh file's axes, scaled to metres",
               "gripper": grip.name, "n": n, "seed": seed, "table_z": table_z, "grasps": [g.to_json() for g in grasps]}
        sys.stdout.write(json.dumps(doc, indent=1) + "\n")
    else:
        _print_table(grasps)
    if not grasps:
        err.print(f"no collision-free antipodal grasp for the {grip.name} on {mesh} (wider than the "
                  f"{grip.max_width * 1000:g} mm stroke everywhere, or too thin or broken to grasp)")


def _vector(v) -> str:
    return "[" + ", ".join(f"{x:+.4f}" for x in v) + "]"


def _print_table(grasps) -> None:
    """One row per grasp at the table's natural width (never cut): position, approach and closing axes, sizes."""
    import pyarrow as pa

    from cli.output import print_table

    rows = [{"#": i, "position": _vector(g.pose[:3, 3]), "approach z": _vector(g.pose[:3, 2]),
             "closing x": _vector(g.pose[:3, 0]), "width": f"{g.width:.4f}", "opening": f"{g.opening:.4f}",
             "score": f"{g.score:.3f}"} for i, g in enumerate(grasps)]
    names = ["#", "position", "approach z", "closing x", "width", "opening", "score"]
    table = pa.Table.from_pylist(rows) if rows else pa.table({n: pa.array([], pa.string()) for n in names})
    print_table(table, f"{len(grasps)} grasps (metres; x closes, z approaches)")
