"""Camera-only predict throughput (decode + crop + normalise + classify + CSV), frames per second.

    .venv/bin/python bench/predict_speed.py [--repeats 5] [--backbones resnet50 resnet18] [--frames 900]

Uses classifiers with random weights (speed does not depend on them) and a synthetic video of --frames frames
(192x144, as the synthetic scenes); reports the median over --repeats runs per backbone and their ratio.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
from pathlib import Path

import lightning as L
import numpy as np
import torch

from terrain.datamodules.scene import write_split
from terrain.models import TerrainClassifier
from terrain.predict import predict


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--frames", type=int, default=900)
    ap.add_argument("--backbones", nargs="+", default=["resnet50", "resnet18"])
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        frames = [rng.integers(0, 255, (144, 192, 3), dtype=np.uint8) for _ in range(args.frames)]
        write_split(tmp / "clip", frames, np.zeros((22050, 1), np.float32) + 0.1, 22050, 30.0)
        results = {}
        for backbone in args.backbones:
            model = TerrainClassifier(4, backbone=backbone, preprocessing={
                "crop_size": 128, "image_size": 128, "image_mean": [0.5] * 3, "image_std": [0.25] * 3})
            trainer = L.Trainer(logger=False, enable_checkpointing=False, enable_progress_bar=False,
                                enable_model_summary=False)
            trainer.strategy.connect(model)
            ckpt = tmp / f"{backbone}.ckpt"
            trainer.save_checkpoint(ckpt)
            fps = [predict(ckpt, tmp / "clip" / "video.mp4", tmp / "out.csv", progress=False)["frames_per_s"]
                   for _ in range(args.repeats)]
            results[backbone] = statistics.median(fps)
    print(f"torch threads: {torch.get_num_threads()}; frames: {args.frames}; repeats: {args.repeats}")
    print("| backbone | median frames/s |")
    print("|---|---|")
    for backbone, fps in results.items():
        print(f"| {backbone} | {fps:.1f} |")
    if len(results) == 2:
        a, b = results.values()
        print(f"ratio {list(results)[1]}/{list(results)[0]}: {b / a:.2f}")


if __name__ == "__main__":
    main()
