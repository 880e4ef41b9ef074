"""VAE LightningModules: AudioVAE (MFCCs), VisualVAE (images) and AudioVisualVAE (both, one fit).

All three are one training step over a dict of per-modality GaussianVAEs; the modalities never share
parameters, so training them together equals training them apart, but costs one pass over the data and lets the
pseudo-label callback see both encoders in one fit.
"""

from __future__ import annotations

from functools import partial
from typing import Callable, Sequence

import lightning as L
import torch
from torch import nn

from terrain.models.components import ConvDecoder, ConvEncoder, GaussianVAE, MLPDecoder, MLPEncoder
from terrain.models.losses import elbo_loss

MODALITY_KEYS = {"audio": "mfcc", "visual": "image"}
OptimizerFactory = Callable[..., torch.optim.Optimizer]


def audio_vae_net(input_dim: int = 26, hidden: Sequence[int] = (128, 64), latent_dim: int = 16) -> GaussianVAE:
    return GaussianVAE(MLPEncoder(input_dim, hidden, latent_dim), MLPDecoder(latent_dim, hidden, input_dim))


def visual_vae_net(image_size: int = 128, channels: Sequence[int] = (16, 32, 64, 128), latent_dim: int = 16) -> GaussianVAE:
    return GaussianVAE(ConvEncoder(image_size, channels, latent_dim), ConvDecoder(image_size, channels, latent_dim))


class VAEModule(L.LightningModule):
    """Negative ELBO summed over modalities; logs ``{stage}/loss`` and ``{stage}/{modality}_recon|kl``."""

    def __init__(self, nets: dict[str, GaussianVAE], optimizer: OptimizerFactory | None = None, beta: float = 1.0,
                 kl_warmup_epochs: int = 0):
        super().__init__()
        unknown = set(nets) - set(MODALITY_KEYS)
        if unknown:
            raise ValueError(f"unknown modalities {sorted(unknown)}; known: {sorted(MODALITY_KEYS)}")
        self.nets = nn.ModuleDict(nets)
        self.optimizer_factory = optimizer or partial(torch.optim.Adam, lr=1e-3)
        self.beta, self.kl_warmup_epochs = beta, kl_warmup_epochs

    @property
    def modalities(self) -> tuple[str, ...]:
        return tuple(self.nets.keys())

    def _beta(self) -> float:
        # KL warm-up keeps the encoder from collapsing onto the prior before the decoder is useful
        if self.kl_warmup_epochs <= 0:
            return self.beta
        return self.beta * min(1.0, (self.current_epoch + 1) / self.kl_warmup_epochs)

    def _step(self, batch: dict, stage: str) -> torch.Tensor:
        total = 0.0
        for modality, net in self.nets.items():
            x = batch[MODALITY_KEYS[modality]]
            recon, mu, logvar = net(x)
            terms = elbo_loss(x, recon, mu, logvar, self._beta())
            self.log(f"{stage}/{modality}_recon", terms["recon"], on_step=False, on_epoch=True, batch_size=len(x),
                     sync_dist=stage != "train")
            self.log(f"{stage}/{modality}_kl", terms["kl"], on_step=False, on_epoch=True, batch_size=len(x),
                     sync_dist=stage != "train")
            total = total + terms["loss"]
        self.log(f"{stage}/loss", total, prog_bar=True, on_step=stage == "train", on_epoch=True,
                 batch_size=len(batch["index"]), sync_dist=stage != "train")
        return total

    def training_step(self, batch: dict, batch_idx: int) -> torch.Tensor:
        return self._step(batch, "train")

    def validation_step(self, batch: dict, batch_idx: int) -> None:
        self._step(batch, "val")

    @torch.no_grad()
    def encode(self, batch: dict) -> dict[str, torch.Tensor]:
        """Posterior means per modality."""
        return {m: net.encode(batch[MODALITY_KEYS[m]]) for m, net in self.nets.items()}

    @torch.no_grad()
    def reconstruct(self, batch: dict, modality: str) -> torch.Tensor:
        net = self.nets[modality]
        return net.decoder(net.encode(batch[MODALITY_KEYS[modality]]))

    def configure_optimizers(self):
        return self.optimizer_factory(self.parameters())


class AudioVAE(VAEModule):
    """Fully connected VAE over the standardised 26 MFCCs."""

    def __init__(self, input_dim: int = 26, hidden: Sequence[int] = (128, 64), latent_dim: int = 16,
                 optimizer: OptimizerFactory | None = None, beta: float = 1.0, kl_warmup_epochs: int = 0):
        super().__init__({"audio": audio_vae_net(input_dim, hidden, latent_dim)}, optimizer, beta, kl_warmup_epochs)
        self.save_hyperparameters(ignore=["optimizer"])


class VisualVAE(VAEModule):
    """Convolutional VAE over standardised RGB crops."""

    def __init__(self, image_size: int = 128, channels: Sequence[int] = (16, 32, 64, 128), latent_dim: int = 16,
                 optimizer: OptimizerFactory | None = None, beta: float = 1.0, kl_warmup_epochs: int = 0):
        super().__init__({"visual": visual_vae_net(image_size, channels, latent_dim)}, optimizer, beta,
                         kl_warmup_epochs)
        self.save_hyperparameters(ignore=["optimizer"])


class AudioVisualVAE(VAEModule):
    """The audio and the visual VAE of the paper, trained in one fit."""

    def __init__(self, audio: dict | None = None, visual: dict | None = None, optimizer: OptimizerFactory | None = None,
                 beta: float = 1.0, kl_warmup_epochs: int = 0):
        super().__init__({"audio": audio_vae_net(**(audio or {})), "visual": visual_vae_net(**(visual or {}))},
                         optimizer, beta, kl_warmup_epochs)
        self.save_hyperparameters(ignore=["optimizer"])
