"""Shared fixtures: an isolated data directory per test, offline Prefect settings, EGL rendering."""

from __future__ import annotations

import os

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
os.environ.setdefault("DO_NOT_TRACK", "1")
os.environ.setdefault("PREFECT_SERVER_ANALYTICS_ENABLED", "false")

import pytest


@pytest.fixture
def data_dir(tmp_path):
    path = tmp_path / "scout-data"
    path.mkdir()
    return path
