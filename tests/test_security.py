"""Issue 17's security half: hostile names and paths reach an external program as literal arguments; names that try
path traversal are refused everywhere; pickles disguised as artifacts or .npz files are never unpickled.
(Router artifacts: tests/test_router_artifact.py; servers on loopback and artifact paths inside the artifact root, on a
real pipeline: tests/test_faults.py.)"""

from __future__ import annotations

import json
import pickle
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from scout.errors import InvalidInputError, UnsafeNameError
from warehouse import Warehouse

HOSTILE = ["with space", "it's \"quoted\"", "a;b", "$(touch PWNED)", "`touch PWNED`", "--force", "-rf", "x|y&z"]
TETRAHEDRON_OBJ = "v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0 0 0.1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"


class Payload:
    """Unpickling it creates ``marker``: proof that something ran pickle.load on data."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (self.marker,))


def test_the_external_adapter_passes_hostile_names_and_paths_as_literal_arguments(tmp_path, monkeypatch):
    """A real program echoes its argv; the temp dir, an environment value and the recipe's own arguments are hostile."""
    from scout.reconstruct.contract import ViewInput
    from scout.reconstruct.external import recipe_model

    hostile_tmp = tmp_path / "tmp $(touch PWNED) `touch PWNED` it's; -x"
    hostile_tmp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(hostile_tmp))  # the adapter's work dir is made in here
    monkeypatch.setenv("SCOUT_HOSTILE", "--delete-everything; $(touch PWNED)")
    echo = tmp_path / "echo_argv.py"
    echo.write_text("import json, sys\nargs = sys.argv[1:]\n"
                    f"open(args[-1], 'w').write({TETRAHEDRON_OBJ!r})\n"
                    "json.dump(args, open(args[-2], 'w'))\n")
    record = tmp_path / "argv.json"
    command = [sys.executable, str(echo), *HOSTILE, "{image}", "{env:SCOUT_HOSTILE}", str(record), "{out}"]
    recipe = tmp_path / "hostile.toml"
    recipe.write_text(f'name = "hostile"\nversion = "1"\ncommand = {json.dumps(command)}\n'
                      'output = "{workdir}/mesh.obj"\n')
    view = ViewInput(rgb=np.full((16, 16, 3), 200, np.uint8), K=np.array([[20.0, 0, 8], [0, 20.0, 8], [0, 0, 1]]),
                     cam_to_world=np.eye(4))
    mesh = recipe_model(recipe).reconstruct(view)
    assert len(mesh.faces) == 4
    argv = json.loads(record.read_text())
    assert argv[:len(HOSTILE)] == HOSTILE  # each one argument, unchanged
    image, env_value = argv[len(HOSTILE):len(HOSTILE) + 2]
    assert Path(image).name == "image.png" and str(hostile_tmp) in image
    assert env_value == "--delete-everything; $(touch PWNED)"
    assert not list(tmp_path.rglob("PWNED")) and not (Path.cwd() / "PWNED").exists()  # no shell ever ran


@pytest.mark.parametrize("name", ["../../etc", "..", "a/b", "<script>", "x;rm -rf", ".hidden", "with space"])
def test_traversal_names_are_refused_as_dataset_names_everywhere(tmp_path, name):
    from flows.catalog import add_dataset
    from warehouse.npz.io import import_npz

    wh = Warehouse(tmp_path / "data")
    with pytest.raises(UnsafeNameError):
        add_dataset(wh, "builtin", name=name, objects=1)
    with pytest.raises(UnsafeNameError):
        import_npz(wh, tmp_path / "never-read.npz", name, "dcd")
    assert wh.rows("SELECT count(*) FROM datasets") == [(0,)]
    assert sorted(p.name for p in (tmp_path / "data" / "artifacts").iterdir()) == []  # no folder was made for it


@pytest.mark.parametrize("bad", ["../../etc", "<script>alert(1)</script>", "a b", "..", "x/../../y"])
def test_npz_object_names_that_are_not_safe_import_nothing(tmp_path, bad):
    """The issue's finding: object names `../../etc` or `<script>` imported from an npz (the folder loader refuses)."""
    from warehouse.npz.io import NpzImportError, import_npz

    names = np.array([f"{bad}_flash2", "good_flash2", "other_surround2"])
    path = tmp_path / "names.npz"
    np.savez(path, y_all=np.full((3, 4), 0.5), all_embeddings=np.ones((3, 4), np.float32), all_metadata=names)
    wh = Warehouse(tmp_path / "data")
    with pytest.raises(NpzImportError, match="not safe names"):
        import_npz(wh, path, "named", "dcd")
    assert wh.rows("SELECT count(*) FROM objects") == [(0,)]


def test_folder_names_that_try_traversal_become_invalid_rows_never_paths(tmp_path):
    from fixtures_catalog import write_texture, write_textured_obj

    from scout.catalog.folder import folder_records

    root = tmp_path / "meshes"
    write_textured_obj(root / "...obj", map_kd="t.png")  # stem '..'
    write_textured_obj(root / "$(touch PWNED).obj", map_kd="t.png")
    write_textured_obj(root / "fine.obj", map_kd="t.png")
    write_texture(root / "t.png")
    records = {r.name: r for r in folder_records(root, "d")}
    assert records["fine"].valid
    unsafe = sorted(r.source_meta["unsafe_name"] for r in records.values() if r.name.startswith("unsafe-"))
    assert unsafe == ["$(touch PWNED)", ".."] and not list(tmp_path.rglob("PWNED"))


def test_artifact_paths_stay_inside_the_store(tmp_path):
    from tasks.artifacts import ArtifactStore

    store = ArtifactStore(tmp_path / "artifacts")
    for parts in (("..", "x.png"), ("views", "../../etc/passwd"), ("/abs",), ("a", ".hidden")):
        with pytest.raises(UnsafeNameError):
            store.write_bytes(parts, b"x")
    uri = store.write_bytes(("views", "ok.png"), b"x")
    assert (tmp_path / "artifacts").resolve() in Path(uri.removeprefix("file://")).resolve().parents


def test_recipes_that_try_traversal_are_refused(tmp_path):
    from scout.reconstruct.external import RecipeError, load_recipe

    for body in ('name = "../evil"\nversion = "1"\ncommand = ["p", "{out}"]\n',
                 'name = "ok"\nversion = "1"\ncommand = ["p", "{out}"]\noutput = "{workdir}/{../../x}"\n'):
        (tmp_path / "r.toml").write_text(body)
        with pytest.raises(RecipeError):
            load_recipe(tmp_path / "r.toml")


def test_a_pickle_disguised_as_an_npz_or_an_array_artifact_is_never_unpickled(tmp_path):
    from tasks.artifacts import read_npy
    from tasks.evaluate import load_eval_data
    from warehouse.npz.format import NpzFormatError, read_scout_npz

    marker = tmp_path / "unpickled"
    pickled_npz = tmp_path / "release.npz"
    np.savez(pickled_npz, y_all=np.zeros((1, 4)), all_embeddings=np.zeros((1, 2)),
             all_metadata=np.array([Payload(marker)], dtype=object))
    with pytest.raises(NpzFormatError, match="pickle"):
        read_scout_npz(pickled_npz)
    raw = tmp_path / "eval.npz"
    raw.write_bytes(pickle.dumps(Payload(marker)))  # a bare pickle under an artifact's name
    with pytest.raises((ValueError, OSError, InvalidInputError)):
        load_eval_data(raw.as_uri())
    np.save(tmp_path / "depth.npy", np.array([Payload(marker)], dtype=object), allow_pickle=True)
    with pytest.raises(ValueError, match="pickle"):
        read_npy((tmp_path / "depth.npy").as_uri())
    assert not marker.exists()
