"""Test doubles: models that misbehave on purpose, for the fault tests (they stand in for broken real models)."""

from __future__ import annotations

import json
import sys
import textwrap
from pathlib import Path

import trimesh

from scout.reconstruct.contract import ModelKind, ModelSpec, ViewInput, ViewpointModel

# name -> (recipe timeout_s, the command's Python code; sys.argv[1] is {out}): external programs gone wrong
COMMANDS = {
    "double-crashes": (60, "import sys; sys.stderr.write('Segmentation fault (core dumped)\\n'); sys.exit(139)"),
    "double-hangs": (2, "import time; time.sleep(600)"),
    "double-writes-nothing": (60, "pass"),
    "double-writes-garbage": (60, "import sys; open(sys.argv[1], 'wb').write(b'ply\\nformat binary_little_endian 1.0\\n'"
                                  " + bytes(range(256)) * 64)"),
    "double-writes-1e7-faces": (120, textwrap.dedent("""
        import sys, numpy as np
        n = 10_000_000
        header = ("ply\\nformat binary_little_endian 1.0\\nelement vertex 3\\nproperty float x\\nproperty float y\\n"
                  "property float z\\nelement face %d\\nproperty list uchar int vertex_indices\\nend_header\\n" % n)
        faces = np.zeros(n, dtype=[("k", "u1"), ("v", "<i4", (3,))])
        faces["k"], faces["v"] = 3, (0, 1, 2)
        with open(sys.argv[1], "wb") as out:
            out.write(header.encode())
            np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]], "<f4").tofile(out)
            faces.tofile(out)
        """)),
    # 8 s: on a loaded machine the interpreter alone took more than 3 s to start writing
    "double-floods-stdout": (8, "import sys\nwhile True: sys.stdout.write('x' * 65536)"),
    "double-allocates": (60, "chunks = []\nwhile True: chunks.append(bytearray(32 * 2**20))"),
}
REASONS = {
    "double-crashes": ("failed", "command exited with code 139; output tail: Segmentation fault"),
    "double-hangs": ("timeout", "timed out after 2 s and was killed"),
    "double-writes-nothing": ("failed", "exited cleanly but wrote no mesh"),
    "double-writes-garbage": ("failed", "wrote an unusable mesh"),
    "double-writes-1e7-faces": ("failed", "10,000,000 faces (> 5,000,000)"),
    "double-floods-stdout": ("timeout", "timed out after 8 s and was killed; output tail: xxxx"),
    "double-allocates": ("failed", "over the memory limit of"),
}
MEMORY_LIMIT_MB = 1500


def write_recipes(folder: Path) -> list[Path]:
    """One recipe per misbehaving program (each a `python -c` command line, as a real model's would be)."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, (timeout, code) in COMMANDS.items():
        path = folder / f"{name}.toml"
        command = ", ".join(json.dumps(arg) for arg in ("{python}", "-c", code, "{out}"))  # JSON strings are TOML's
        path.write_text(f'name = "{name}"\nversion = "1"\ncommand = [{command}]\ntimeout_s = {timeout}\n')
        paths.append(path)
    return paths


class PrintsThenBox(ViewpointModel):
    """Test double: an in-process model that prints 8 MB on its stdout, then returns a box (its prints must not
    reach the runner's protocol)."""

    spec = ModelSpec(name="double-prints", version="1", kind=ModelKind.VIEWPOINT_DEPENDENT,
                     inputs=("rgb", "K", "cam_to_world"), declared_costs={}, timeout_s=60.0)

    def reconstruct(self, view: ViewInput, seed: int = 0) -> trimesh.Trimesh:
        for _ in range(128):
            print("\x00\x00\x00\x10{not a frame}" + "y" * 65536)
        sys.stdout.flush()
        return trimesh.creation.box([0.05, 0.05, 0.05])


def in_process_doubles() -> list[ViewpointModel]:
    return [PrintsThenBox()]
