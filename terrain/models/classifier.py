"""TerrainClassifier: a ResNet trained on images and pseudo labels; at run time the robot needs only its camera."""

from __future__ import annotations

from functools import partial
from typing import Callable, Sequence

import lightning as L
import torch
import torch.nn.functional as F

from terrain.models.components import build_resnet


class TerrainClassifier(L.LightningModule):
    """Cross-entropy on ``batch[label_key]`` (pseudo labels by default).

    ``cluster_names`` names each output (the terrain class the train-split Hungarian map gave that cluster, or
    ``cluster k``); ``preprocessing`` (crop_size, image_size, image_mean, image_std of the train split) travels in
    the checkpoint too, so that predict prepares camera frames exactly as training did.
    """

    def __init__(self, num_classes: int, backbone: str = "resnet50", weights_path: str | None = None,
                 optimizer: Callable[..., torch.optim.Optimizer] | None = None, label_key: str = "pseudo_label",
                 augment: bool = True, cluster_names: Sequence[str] | None = None,
                 preprocessing: dict | None = None):
        super().__init__()
        self.save_hyperparameters(ignore=["optimizer"])
        self.net = build_resnet(backbone, num_classes, weights_path)
        self.optimizer_factory = optimizer or partial(torch.optim.AdamW, lr=1e-3, weight_decay=1e-4)
        self.cluster_names = list(cluster_names) if cluster_names else [f"cluster {k}" for k in range(num_classes)]

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.net(images)

    def _augment(self, x: torch.Tensor) -> torch.Tensor:
        # ground textures have no up or left: flips are free; brightness/contrast jitter covers lighting drift
        if torch.rand(()) < 0.5:
            x = x.flip(-1)
        if torch.rand(()) < 0.5:
            x = x.flip(-2)
        gain = 1 + 0.2 * (torch.rand(len(x), 1, 1, 1, device=x.device) - 0.5)
        shift = 0.2 * (torch.rand(len(x), 1, 1, 1, device=x.device) - 0.5)
        return x * gain + shift

    def training_step(self, batch: dict, batch_idx: int) -> torch.Tensor:
        x, y = batch["image"], batch[self.hparams.label_key]
        logits = self(self._augment(x) if self.hparams.augment else x)
        loss = F.cross_entropy(logits, y)
        self.log("train/loss", loss, prog_bar=True, on_step=True, on_epoch=True, batch_size=len(y))
        self.log("train/acc", (logits.argmax(1) == y).float().mean(), on_step=False, on_epoch=True, batch_size=len(y))
        return loss

    def validation_step(self, batch: dict, batch_idx: int) -> None:
        x, y = batch["image"], batch[self.hparams.label_key]
        logits = self(x)
        self.log("val/loss", F.cross_entropy(logits, y), prog_bar=True, batch_size=len(y), sync_dist=True)
        self.log("val/acc", (logits.argmax(1) == y).float().mean(), prog_bar=True, batch_size=len(y), sync_dist=True)

    def predict_step(self, batch: dict, batch_idx: int) -> dict[str, torch.Tensor]:
        return {"index": batch["index"], "probs": F.softmax(self(batch["image"]), dim=1)}

    def configure_optimizers(self):
        return self.optimizer_factory(self.parameters())
