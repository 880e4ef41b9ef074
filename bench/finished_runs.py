"""The finished runs below some directories, as the bench/ diagnostics read them (one way for all of them)."""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any, Iterator

import numpy as np
import torch
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

import terrain  # noqa: F401  (registers the configs' resolvers)
from terrain.callbacks import encode_split
from terrain.inference import map_batches
from terrain.models import AudioVisualVAE


def turned_mean(encode, batches, module) -> np.ndarray:
    """``encode(images)`` averaged over each batch's images and their three quarter turns, rows in batch order."""
    def pooled(batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        images = batch["image"]
        if images.shape[-1] != images.shape[-2]:
            raise ValueError(f"quarter turns need square frames, got {tuple(images.shape[-2:])}")
        return {"turned": torch.stack([encode(torch.rot90(images, k, (2, 3))) for k in range(4)]).mean(0)}

    return map_batches(module, batches, pooled)["turned"]


@dataclass
class FinishedRun:
    path: Path  # the run directory
    metrics: dict[str, Any]  # its metrics.json
    cfg: DictConfig  # the configuration it ran with, resolved at run time
    datamodule: Any  # its data, set up
    checkpoint: Path  # checkpoints/representation.ckpt

    @property
    def label(self) -> str:
        """``<scene> seed<N> s<training seed>`` for a synthetic scene (synthetic_scene_dir names end in seed<N>),
        ``<scene> s<training seed>`` for a recorded one."""
        scene_seed = self.datamodule.scene.root.name.rsplit("_", 1)[-1]
        seed_part = f" {scene_seed}" if re.fullmatch(r"seed\d+", scene_seed) else ""
        return f"{self.datamodule.scene.name}{seed_part} s{int(self.cfg.seed)}"

    @cached_property
    def representation(self) -> AudioVisualVAE:
        """The run's AudioVisualVAE, read once."""
        return AudioVisualVAE.load_from_checkpoint(self.checkpoint, weights_only=True)

    def train_features(self) -> dict[str, np.ndarray]:
        """The train split encoded by the run's AudioVisualVAE (and the frames' image statistics)."""
        return encode_split(self.representation, self.datamodule, "train")

    def turned_visual(self) -> np.ndarray:
        """(n_frames, latent) z_visual of every train frame as the mean of the visual encoder's posterior means
        over the crop and its three quarter turns: the same for a frame and for that frame turned by a quarter."""
        model = self.representation
        return turned_mean(model.nets["visual"].encode, self.datamodule.frames_dataloader("train"), model)


def synthetic_runs(roots: list[str], split: str = "train") -> Iterator[tuple[FinishedRun, Any]]:
    """Every finished run below ``roots`` on a synthetic scene, with that split's route
    (terrain.synthetic.split_route); a recorded scene has none, and is told as skipped."""
    from terrain.synthetic import split_route

    for run in finished_runs(roots):
        route = split_route(run.datamodule.scene.root, split)
        if route is None:
            print(f"(skipped {run.path}: {run.datamodule.scene.name} is a recorded scene, it has no route)")
            continue
        yield run, route


def finished_runs(roots: list[str]) -> Iterator[FinishedRun]:
    """Every run below ``roots`` with checkpoints/representation.ckpt and metrics.json, in path order."""
    for root in roots:
        for ckpt in sorted(Path(root).rglob("checkpoints/representation.ckpt")):
            run = ckpt.parent.parent
            metrics = json.loads((run / "metrics.json").read_text())
            cfg = OmegaConf.create(metrics["config"])
            dm = instantiate(cfg.data, progress=False)
            dm.setup()
            yield FinishedRun(run, metrics, cfg, dm, ckpt)
