"""The `scout` command as a user meets it: listings that never cut a name when piped or at a narrow terminal,
one red line (exit 2) for bad input before Prefect or Dask start, and `train` right after `score`."""

from __future__ import annotations

import csv
import io
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from scout.errors import InvalidInputError
from warehouse import Warehouse

REPO = Path(__file__).resolve().parents[1]
LONG = "a-dataset-name-far-longer-than-any-narrow-terminal-is-wide"


def scout(data_dir: Path, *args: str, columns: int = 30, timeout: int = 600,
          services: dict | None = None) -> subprocess.CompletedProcess:
    """`python -m cli` with stdout and stderr piped, a 30-column terminal size, and no outside Prefect API (so a
    run would start its own server under <data_dir>/prefect) unless ``services`` (warm_services) gives one."""
    env = {k: v for k, v in os.environ.items() if k not in ("PREFECT_API_URL", "SCOUT_DASK_ADDRESS")}
    env.update(COLUMNS=str(columns), PYTHONPATH=str(REPO), **(services or {}))
    return subprocess.run([sys.executable, "-m", "cli", "--data-dir", str(data_dir), *args], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=timeout)


def one_error_line(proc: subprocess.CompletedProcess, *needles: str) -> str:
    """The one line of stderr that is not a stage's progress line ('  stage: done/total ...')."""
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip() and not line.startswith("  ")]
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


@pytest.fixture(scope="module")
def listed(tmp_path_factory) -> Path:
    data_dir = tmp_path_factory.mktemp("cli") / "data"
    wh = Warehouse(data_dir)
    wh.insert("datasets", [{"dataset": LONG, "source": "folder", "root_uri": None, "params": {}}])
    wh.insert("objects", [{"object_id": "o1", "dataset": LONG, "name": "broken-object-with-a-long-name",
                           "valid": False, "error": "no faces"}])
    return data_dir


def test_models_list_piped_through_grep_shows_whole_names(listed):
    from scout.reconstruct.registry import list_models

    out = scout(listed, "models", "list").stdout
    grep = subprocess.run(["grep", "support-extrude"], input=out, capture_output=True, text=True)
    assert grep.returncode == 0 and "│ support-extrude " in grep.stdout and "…" not in out
    for spec in list_models():
        assert f"│ {spec.name} " in out, spec.name
    rows = list(csv.DictReader(io.StringIO(scout(listed, "models", "list", "--format", "csv").stdout)))
    assert [r["model"] for r in rows] == [s.name for s in list_models()]
    as_json = json.loads(scout(listed, "models", "list", "--format", "json").stdout)
    assert {r["model"]: r["runs"] for r in as_json} == {s.name: 0 for s in list_models()}


@pytest.mark.parametrize("args", [("datasets", "list"), ("status",), ("sql", "SELECT dataset FROM datasets"),
                                  ("metrics", "list")])
def test_every_listing_keeps_its_cells_whole_in_every_format(listed, args):
    table = scout(listed, *args)
    assert table.returncode == 0, table.stderr
    assert "…" not in table.stdout
    if args[0] != "metrics":
        assert LONG in table.stdout
    if args == ("status",):
        assert "broken-object-with-a-long-name" in table.stdout and "no faces" in table.stdout
    else:
        rows = list(csv.DictReader(io.StringIO(scout(listed, *args, "--format", "csv").stdout)))
        parsed = json.loads(scout(listed, *args, "--format", "json").stdout)
        assert rows and [list(r) for r in rows] == [list(r) for r in parsed]  # the same columns
        key = next(iter(parsed[0]))
        assert [r[key] for r in rows] == [str(r[key]) for r in parsed]  # the same rows
    if args[0] == "metrics":
        params = json.loads(scout(listed, *args, "--format", "json").stdout)[0]["params"]
        assert json.loads(params)["n_points"] == 2048  # the whole JSON, not its first 80 characters


def test_status_json_holds_both_tables(listed):
    status = json.loads(scout(listed, "status", "--format", "json").stdout)
    assert status["stage_counts"][0]["dataset"] == LONG and status["invalid_objects"][0]["error"] == "no faces"


def test_usage_errors_and_query_errors_are_one_red_line(listed):
    one_error_line(scout(listed, "no-such-command"), "No such command", "scout --help")
    one_error_line(scout(listed, "sql", "SELECT 1", "--format", "xml"), "--format", "scout sql --help")
    query = scout(listed, "sql", "SELEC 1")  # DuckDB's own message goes on to point at the error under the query
    assert query.returncode == 2 and query.stderr.startswith('error: query failed: Parser Error: syntax error at or near "SELEC"')
    assert "Traceback" not in query.stderr
    one_error_line(scout(listed, "evaluate", "--seeds", "5x"), "--seeds")


@pytest.fixture(scope="module")
def scored(tmp_path_factory) -> Path:
    """The report test's toy warehouse: 3 valid objects with dcd and iou scores of 3 models, no features."""
    sys.path.insert(0, str(REPO / "tests"))
    from test_report import build_test_warehouse

    data_dir = tmp_path_factory.mktemp("scored") / "data"
    build_test_warehouse(data_dir)
    return data_dir


@pytest.mark.parametrize("args, needles", [
    (("generate", "--dataset", "nope"), ("unknown dataset 'nope'", "toy")),
    (("reconstruct", "--models", "lathe,nope"), ("unknown models ['nope']",)),
    (("features", "--extractor", "nope"), ("unknown feature extractor 'nope'",)),
    (("train", "--router", "nope"), ("unknown router 'nope'",)),
    (("train", "--metric", "nope"), ("unknown metric 'nope'",)),
    (("train",), ("5-fold cross-validation", "3 objects")),
    (("evaluate", "--routers", "mean,nope"), ("unknown router 'nope'",)),
    (("evaluate", "--metric", "dcd"), ("3 objects have dcd scores", "too few for the evaluation split")),
    (("pipeline", "--stages", "generate,nope"), ("unknown stages ['nope']",)),
])
def test_bad_input_is_refused_before_prefect_starts(scored, args, needles):
    one_error_line(scout(scored, *args), *needles)
    assert not list((scored / "prefect").glob("*.db"))  # no Prefect server was started for it


def test_train_after_score_computes_the_features_first_and_a_failing_flow_prints_one_line(scored, warm_services):
    wh = Warehouse(scored, read_only=True)
    assert wh.rows("SELECT count(*) FROM features") == [(0,)]
    # passes the checks, fails inside the flow (run on a warm API and cluster, as against a lasting one)
    failed = scout(scored, "train", "--router", "always:nope", services=warm_services)
    line = one_error_line(failed, "always: model 'nope' is not one of the columns")
    assert "Traceback" not in failed.stdout + failed.stderr and "Error logging to API" not in failed.stderr, line
    assert "9 views lack handcrafted features; computing them first" in failed.stdout
    assert wh.rows("SELECT count(*) FROM features") == [(9,)]  # stored by the features stage of that run
    trained = scout(scored, "train", "--router", "mean", services=warm_services)
    assert trained.returncode == 0, trained.stderr
    assert "computing them first" not in trained.stdout and "train: mean on dcd -> " in trained.stdout
    artifact = Path(trained.stdout.split(" -> ")[1].split(" (run ")[0].strip())
    assert (artifact / "router.json").is_file()


def test_progress_draws_a_bar_on_a_terminal_and_eta_lines_otherwise():
    import logging

    from flows.collect import Progress

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    screen = Terminal()
    bar = Progress("score", 4, "reconstructions", stream=screen)
    for _ in range(4):
        bar.advance(1)
    bar.close()
    assert "score" in screen.getvalue() and "4/4" in screen.getvalue() and "reconstructions" in screen.getvalue()

    lines: list[str] = []
    handler = logging.Handler()
    handler.emit = lambda record: lines.append(record.getMessage())
    logging.getLogger("scout.progress").addHandler(handler)
    try:
        piped = Progress("score", 4, "reconstructions", every_s=3600, stream=io.StringIO())
        for _ in range(4):
            piped.advance(1)
        piped.close()
    finally:
        logging.getLogger("scout.progress").removeHandler(handler)
    assert len(lines) == 2  # the first update, then the end (the interval is an hour)
    assert lines[0].startswith("  score: 1/4 reconstructions  elapsed 0:00:00  ETA")
    assert lines[1].startswith("  score: 4/4 reconstructions") and lines[1].endswith("ETA 0:00:00")


def test_option_parsers_and_inputs_moved_out_of_the_cli(tmp_path):
    from scout.features.inputs import load_mask
    from scout.render.depth_image import depth_to_gray
    from scout.routing.scanner_option import parse_extra_scanners, parse_fixed_scanner

    assert parse_extra_scanners(["laser=0.0,289", "cheap=0.2"]) == {
        "laser": {"score": 0.0, "costs": {"latency_s": 289.0}}, "cheap": {"score": 0.2, "costs": {}}}
    assert parse_extra_scanners(None) is None
    with pytest.raises(InvalidInputError, match="name=score"):
        parse_extra_scanners(["laser=fast"])
    assert [parse_fixed_scanner(t) for t in (None, "perfect", "none", "0.25")] == [None, "perfect", "none", 0.25]
    with pytest.raises(InvalidInputError, match="--scanner"):
        parse_fixed_scanner("great")

    rgb = np.zeros((4, 5, 3), np.uint8)
    rgb[1:3, 2:4] = 200
    Image.fromarray(rgb).save(tmp_path / "mask.png")
    mask = load_mask(tmp_path / "mask.png")
    assert mask.shape == (4, 5) and mask.sum() == 4 and mask[1, 2]
    depth = np.array([[0.0, 1.0], [2.0, 3.0]])
    assert depth_to_gray(depth).tolist() == [[0, 255], [127, 0]]
