"""`python -m terrain.predict ckpt_path=<classifier.ckpt> input=<video | frames/ | scene split dir>`

Camera only, as on the robot: every frame is cropped and normalised as in training (the parameters travel in the
checkpoint), classified, and written as ``frame,label,cluster,confidence`` to ``output`` (atomically). Reports
frames per second, decoding included.
"""

from __future__ import annotations

import csv
import io
import logging
import time
from pathlib import Path
from typing import Iterator

import hydra
import numpy as np
import torch
from omegaconf import DictConfig

from terrain.datamodules.features import FeatureConfig, crop_resize
from terrain.datamodules.scene import IMAGE_SUFFIXES, SceneFormatError, iter_frames, read_scene_info, video_source
from terrain.io import atomic_path
from terrain.models import TerrainClassifier

log = logging.getLogger(__name__)


def frame_source(path: Path) -> tuple[Path, float | None]:
    """A video file, a frames/ folder, or a split directory of a scene (its scene.yaml gives the fps)."""
    if not path.exists():
        raise SceneFormatError(f"{path}: input missing (a video file, a frames/ folder or a scene split directory)")
    if path.is_file():
        return path, None
    if any(p.suffix.lower() in IMAGE_SUFFIXES for p in path.iterdir()):
        return path, None
    fps = read_scene_info(path.parent).fps if (path.parent / "scene.yaml").is_file() else None
    return video_source(path), fps


def batches(frames: Iterator[np.ndarray], cfg: FeatureConfig, mean: torch.Tensor, std: torch.Tensor, size: int,
            source: Path) -> Iterator[torch.Tensor]:
    buf = []
    for frame in frames:
        buf.append(crop_resize(frame, cfg, source))
        if len(buf) == size:
            yield _to_tensor(buf, mean, std)
            buf = []
    if buf:
        yield _to_tensor(buf, mean, std)


def _to_tensor(buf: list[np.ndarray], mean: torch.Tensor, std: torch.Tensor) -> torch.Tensor:
    x = torch.from_numpy(np.stack(buf)).permute(0, 3, 1, 2).float().div_(255.0)
    return (x - mean) / std


@torch.no_grad()
def predict(ckpt_path: str | Path, input_path: str | Path, output: str | Path, batch_size: int = 64,
            device: str = "cpu") -> dict:
    ckpt_path = Path(ckpt_path)
    if not ckpt_path.is_file():
        raise FileNotFoundError(f"{ckpt_path}: checkpoint missing")
    model = TerrainClassifier.load_from_checkpoint(ckpt_path, map_location=device, weights_only=False)
    model.eval()
    prep = model.hparams.get("preprocessing")
    if not prep:
        raise ValueError(f"{ckpt_path}: the checkpoint has no preprocessing parameters (trained by terrain.train?)")
    cfg = FeatureConfig(crop_size=prep["crop_size"], image_size=prep["image_size"])
    mean = torch.tensor(prep["image_mean"]).view(1, 3, 1, 1)
    std = torch.tensor(prep["image_std"]).view(1, 3, 1, 1)
    source, fps = frame_source(Path(input_path))
    rows = []
    start = time.perf_counter()
    for x in batches(iter_frames(source, fps), cfg, mean, std, batch_size, source):
        probs = torch.softmax(model(x.to(device)), dim=1).cpu().numpy()
        rows.extend(probs)
    seconds = time.perf_counter() - start
    probs = np.stack(rows)
    names = model.cluster_names
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["frame", "label", "cluster", "confidence"])
    for i, p in enumerate(probs):
        k = int(p.argmax())
        w.writerow([i, names[k], k, f"{p[k]:.4f}"])
    with atomic_path(output) as tmp:
        tmp.write_text(buf.getvalue())
    summary = {"frames": len(probs), "seconds": seconds, "frames_per_s": len(probs) / seconds, "output": str(output)}
    log.info("labelled %d frames in %.2f s (%.1f frames/s) -> %s", len(probs), seconds, summary["frames_per_s"], output)
    return summary


@hydra.main(version_base="1.3", config_path="../conf", config_name="predict")
def main(cfg: DictConfig) -> None:
    torch.set_num_threads(cfg.get("threads") or torch.get_num_threads())
    summary = predict(cfg.ckpt_path, cfg.input, cfg.output, cfg.batch_size, cfg.device)
    print(f"{summary['frames']} frames, {summary['frames_per_s']:.1f} frames/s -> {summary['output']}")


if __name__ == "__main__":
    main()
