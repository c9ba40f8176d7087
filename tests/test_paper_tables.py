"""`scout tables`: the paper-layout Markdown tables from a warehouse of real rows (test_report's toy warehouse),
each number checked against the rows it comes from."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
from scipy import stats

from test_report import LATEST, build_test_warehouse

REPO = Path(__file__).resolve().parents[1]


def _row(markdown: str, label: str, after: str) -> list[str]:
    """The cells of the first table row labelled ``label`` after the heading ``after``."""
    section = markdown[markdown.index(after):]
    line = next(ln for ln in section.splitlines() if ln.startswith(f"| {label} |"))
    return [cell.strip() for cell in line.strip("|").split("|")][1:]


def test_tables_hold_the_runs_regret_aiq_tests_and_policy(tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    wh = build_test_warehouse(data)
    out = tmp_path / "tables"
    run = subprocess.run([sys.executable, "-m", "cli", "--data-dir", str(data), "tables", "--out", str(out)],
                         cwd=REPO, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    page = (out / "toy-dcd.md").read_text()
    assert LATEST in page and "3 seeds" in page  # the latest run, not the older one
    assert "[dcd on toy](toy-dcd.md)" in (out / "index.md").read_text()

    regrets = {(r, s, sub): v for r, s, sub, v in wh.rows(
        "SELECT router, seed, subspace, regret FROM evaluations WHERE run_id = ? AND regret IS NOT NULL", [LATEST])}
    seeds = sorted({s for _, s, _ in regrets})
    scout = np.array([regrets[("scout", s, "c0")] for s in seeds])
    knn = np.array([regrets[("knn", s, "c0")] for s in seeds])
    base = np.mean([regrets[("mean", s, "c0")] for s in seeds])
    cells = _row(page, "scout", "## Normalized regret")
    assert cells[0] == f"{scout.mean() / base:.3f} ± {scout.std() / np.sqrt(len(scout)) / base:.3f}"
    p_knn = float(_row(page, "knn", "## Normalized regret")[3])  # p (scout <) C0
    assert p_knn == float(f"{stats.ttest_rel(scout, knn, alternative='less').pvalue:.2g}")
    assert _row(page, "oracle", "## Normalized regret")[3] == "–"  # nothing to test against the oracle

    aiq = {(r, s): v for r, s, v in wh.rows(
        "SELECT router, seed, aiq FROM evaluations WHERE run_id = ? AND subspace = 'latency'", [LATEST])}
    a = np.array([aiq[("scout", s)] for s in seeds])
    b = np.array([aiq[("knn", s)] for s in seeds])
    row = _row(page, "knn", "## AIQ")
    assert row[0] == f"{b.mean():.3f} ± {b.std() / np.sqrt(len(b)):.3f}"
    assert float(row[2]) == float(f"{stats.ttest_rel(a, b, alternative='greater').pvalue:.2g}")

    # the toy scout picks lathe on cans and bottles below 80°; the truly best on a can is always lathe
    assert _row(page, "Can", "## Policy")[1:] == ["lathe (67%)", "lathe (100%)"]
    assert _row(page, "Box", "## Policy")[1:] == ["support-extrude (100%)", "support-extrude (100%)"]
    for name in re.findall(r"\]\((figures/[^)]+\.png)\)", page):
        assert (out / name).stat().st_size > 1000
    assert len(re.findall(r"\]\((figures/[^)]+\.png)\)", page)) == 2


def test_tables_without_evaluations_say_so(tmp_path):
    data = tmp_path / "data"
    run = subprocess.run([sys.executable, "-m", "cli", "--data-dir", str(data), "init"], cwd=REPO,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    run = subprocess.run([sys.executable, "-m", "cli", "--data-dir", str(data), "tables", "--out",
                          str(tmp_path / "t")], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert "no evaluation run" in (tmp_path / "t" / "index.md").read_text()
