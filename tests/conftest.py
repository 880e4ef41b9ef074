"""Shared fixtures: tiny synthetic scenes made once per session. Helpers are in tests/helpers.py."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("OMP_NUM_THREADS", "2")

from terrain.synthetic import generate_scene, synthetic_scene_dir  # noqa: E402


@pytest.fixture(scope="session")
def data_dir(tmp_path_factory) -> Path:
    """A data directory shared by the session: scenes and the feature cache are made once."""
    return tmp_path_factory.mktemp("data")


@pytest.fixture(scope="session")
def tiny_scene(data_dir) -> Path:
    """The tiny synthetic GHC scene (240 train / 150 test frames) where `scene=GHC` with size tiny looks for it."""
    return generate_scene(synthetic_scene_dir(data_dir, "GHC", "tiny", 0), "GHC", size="tiny", seed=0)
