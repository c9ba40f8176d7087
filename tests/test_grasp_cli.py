"""`scout grasp MESH`: JSON that parses into 4x4 poses, the same grasps for the same seed, a table, and one clear
line for a bad mesh, a missing file or an unknown gripper; `scout metrics list` shows the opt-in grasp metrics."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from scout.catalog.ycb_pip import ycb_pip_dir


@pytest.fixture(scope="module")
def box_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("grasp") / "box.ply"
    trimesh.creation.box((50, 60, 200)).export(path)  # millimetres: two sides fit the 85 mm stroke
    return path


def test_json_grasps_on_a_ycb_scan_parse_and_repeat_by_seed(scout_cli):
    can = f"{ycb_pip_dir()}/005_tomato_soup_can.stl"
    code, out, err = scout_cli("grasp", can, "--n", "8", "--seed", "3", "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert doc["gripper"] == "robotiq-2f85" and doc["units"] == "m" and len(doc["grasps"]) == 8
    for g in doc["grasps"]:
        pose = np.asarray(g["pose"])
        assert pose.shape == (4, 4) and np.allclose(pose[3], [0, 0, 0, 1])
        assert np.allclose(pose[:3, :3] @ pose[:3, :3].T, np.eye(3), atol=1e-6)  # a rotation
        assert 0 < g["width"] <= g["opening"] <= 0.085 and 0 <= g["score"] <= 1
    again = json.loads(scout_cli("grasp", can, "--n", "8", "--seed", "3", "--json")[1])
    other = json.loads(scout_cli("grasp", can, "--n", "8", "--seed", "4", "--json")[1])
    assert again["grasps"] == doc["grasps"] and other["grasps"] != doc["grasps"]


def test_units_franka_table_and_the_table_output(scout_cli, box_file):
    code, out, err = scout_cli("grasp", str(box_file), "--units", "mm", "--gripper", "franka", "--n", "5", "--table",
                               "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert doc["gripper"] == "franka" and doc["table_z"] == pytest.approx(-0.1)
    widths = [g["width"] for g in doc["grasps"]]  # metres: across the 50 or 60 mm sides (tilted in the friction cone)
    assert len(widths) == 5 and all(0.0499 < w < 0.066 for w in widths)
    assert all(np.asarray(g["pose"])[2, 3] > -0.1 for g in doc["grasps"])  # above the table
    code, out, _ = scout_cli("grasp", str(box_file), "--units", "mm", "--n", "3")
    assert code == 0 and "3 grasps" in out and "approach z" in out


@pytest.mark.parametrize("argv, message", [
    (("--gripper", "nope"), "unknown gripper 'nope'; known: robotiq-2f85, franka"),
    (("--n", "0"), "--n"),
])
def test_bad_options_are_one_line(scout_cli, box_file, argv, message):
    code, out, err = scout_cli("grasp", str(box_file), *argv)
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1 and out == ""


def test_bad_meshes_are_one_line(scout_cli, tmp_path):
    junk, flat = tmp_path / "junk.ply", tmp_path / "flat.ply"
    junk.write_text("not a mesh\n")
    trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [2, 0, 0]], [[0, 1, 2]], process=False).export(flat)  # zero area
    for path, message in ((junk, f"cannot read mesh {junk}"), (tmp_path / "absent.obj", "does not exist"),
                          (flat, "has no usable triangle")):
        code, out, err = scout_cli("grasp", str(path), "--json")
        assert code == 2 and message in err and len(err.strip().splitlines()) == 1 and out == "", err


def test_metrics_list_marks_the_grasp_metrics_opt_in(scout_cli, data_dir):
    code, out, err = scout_cli("--data-dir", str(data_dir), "metrics", "list", "--format", "json")
    assert code == 0, err
    rows = {r["metric"]: r for r in json.loads(out)}
    assert rows["grasp_collision"]["opt-in"] and rows["grasp_success"]["opt-in"]
    assert rows["grasp_collision"]["direction"] == "lower" and not rows["dcd"]["opt-in"]
