"""Shared fixtures: tiny synthetic scenes and a writer for hand-made recorded splits."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("OMP_NUM_THREADS", "2")

from terrain.datamodules.scene import write_scene_info, write_split  # noqa: E402
from terrain.synthetic import generate_scene  # noqa: E402


@pytest.fixture(scope="session")
def data_dir(tmp_path_factory) -> Path:
    """A data directory shared by the session: scenes and the feature cache are made once."""
    return tmp_path_factory.mktemp("data")


@pytest.fixture(scope="session")
def tiny_scene(data_dir) -> Path:
    """The tiny synthetic GHC scene (240 train / 150 test frames) where `scene=GHC` with size tiny looks for it."""
    from terrain.synthetic import synthetic_scene_dir

    return generate_scene(synthetic_scene_dir(data_dir, "GHC", "tiny", 0), "GHC", size="tiny", seed=0)


def make_recorded_split(root: Path, n_frames: int = 60, fps: float = 30.0, rate: int = 22050, channels: int = 1,
                        audio_s: float | None = None, classes=("A", "B"), frames_folder: bool = True,
                        labels: list[str] | None = None, size=(160, 160), audio: np.ndarray | None = None) -> Path:
    """Write a small scene in the documented format with a noise signal and plain-colour frames."""
    rng = np.random.default_rng(0)
    root.mkdir(parents=True, exist_ok=True)
    write_scene_info(root, root.name, fps, classes)
    if audio is None:
        n = int(round((audio_s if audio_s is not None else n_frames / fps) * rate))
        audio = (0.1 * rng.standard_normal((n, channels))).astype(np.float32)
    frames = [np.full((size[1], size[0], 3), (i * 5) % 256, dtype=np.uint8) for i in range(n_frames)]
    if labels is None:
        labels = [classes[(i * len(classes)) // n_frames] for i in range(n_frames)]
    for split in ("train", "test"):
        write_split(root / split, frames, audio, rate, fps, labels=labels, as_frames_folder=frames_folder)
    return root
