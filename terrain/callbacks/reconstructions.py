"""Logs VAE reconstructions (images, MFCC vectors) to TensorBoard after each validation epoch."""

from __future__ import annotations

import lightning as L
import numpy as np
import torch
import torchvision
from lightning.pytorch.loggers import TensorBoardLogger

from terrain.inference import evaluating


class ReconstructionLogger(L.Callback):
    def __init__(self, n_images: int = 8):
        self.n_images = n_images

    def on_validation_epoch_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        if trainer.sanity_checking or not trainer.is_global_zero or not isinstance(trainer.logger, TensorBoardLogger):
            return
        dm = trainer.datamodule
        picks = np.linspace(0, dm.n_frames("train") - 1, self.n_images).astype(int)  # spread over the whole route
        batch = {k: v.to(pl_module.device) for k, v in dm.frames_batch("train", picks).items()}
        writer, step = trainer.logger.experiment, trainer.global_step
        with evaluating(pl_module):
            if "visual" in pl_module.modalities:
                prep = dm.preprocessing
                mean = torch.as_tensor(prep.image_mean, device=pl_module.device).view(1, 3, 1, 1)
                std = torch.as_tensor(prep.image_std, device=pl_module.device).view(1, 3, 1, 1)
                recon = pl_module.reconstruct(batch, "visual")
                grid = torch.cat([batch["image"], recon]) * std + mean
                writer.add_image("val/visual_reconstruction",
                                 torchvision.utils.make_grid(grid.clamp(0, 1), nrow=len(recon)), step)
            if "audio" in pl_module.modalities:
                recon = pl_module.reconstruct(batch, "audio")
                pair = torch.stack([batch["mfcc"], recon], dim=1).flatten(0, 1)  # rows: input, recon, input, ...
                img = (pair - pair.min()) / (pair.max() - pair.min() + 1e-8)
                writer.add_image("val/audio_reconstruction", img[None], step)
