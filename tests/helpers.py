"""Helpers shared by the tests (imported as `helpers`; fixtures stay in conftest.py)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
from hydra import compose, initialize_config_dir

from terrain.datamodules.scene import write_scene_info, write_split

ROOT = Path(__file__).resolve().parents[1]
CONF = str(ROOT / "conf")


def make_cfg(tmp: Path, data_dir: Path, *overrides: str, config: str = "train"):
    """The composed config of a run writing into ``tmp/run`` and reading scenes from ``data_dir``."""
    with initialize_config_dir(CONF, version_base="1.3"):
        return compose(config, overrides=[
            f"paths.root_dir={tmp}", f"paths.data_dir={data_dir}", f"paths.log_dir={tmp}/logs",
            f"paths.output_dir={tmp}/run", *overrides])


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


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


def check_test_predictions_match(run: Path, metrics: dict) -> None:
    """test_predictions.csv names every test frame once, in order, and its (label, predicted) pairs are the
    confusion matrix that metrics.json's test scores come from."""
    rows = read_csv(run / "test_predictions.csv")
    assert [int(r["frame"]) for r in rows] == list(range(metrics["n_test_frames"]))
    table = np.zeros((len(metrics["classes"]),) * 2, int)
    np.add.at(table, ([metrics["classes"].index(r["label"]) for r in rows],
                      [metrics["classes"].index(r["predicted"]) for r in rows]), 1)
    assert table.tolist() == metrics["test"]["confusion"]
