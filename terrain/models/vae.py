"""VAE LightningModules: AudioVAE (MFCCs), VisualVAE (images) and AudioVisualVAE (both, one fit).

All three are one training step over a dict of per-modality GaussianVAEs; the modalities never share
parameters, so training them together equals training them apart, but costs one pass over the data and lets the
pseudo-label callback see both encoders in one fit.
"""

from __future__ import annotations

from typing import Sequence

import torch

from terrain.models.components import (ConvDecoder, ConvEncoder, GaussianVAE, MLPDecoder, MLPEncoder,
                                       random_quarter_turns)
from terrain.models.losses import elbo_loss
from terrain.models.representation import MODALITY_KEYS, OptimizerFactory, RepresentationModule


def audio_vae_net(input_dim: int = 26, hidden: Sequence[int] = (128, 64), latent_dim: int = 16) -> GaussianVAE:
    return GaussianVAE(MLPEncoder(input_dim, hidden, latent_dim), MLPDecoder(latent_dim, hidden, input_dim))


def visual_vae_net(image_size: int = 128, channels: Sequence[int] = (16, 32, 64, 128), latent_dim: int = 16) -> GaussianVAE:
    return GaussianVAE(ConvEncoder(image_size, channels, latent_dim), ConvDecoder(image_size, channels, latent_dim))


class VAEModule(RepresentationModule):
    """Negative ELBO summed over modalities; logs ``{stage}/loss`` and ``{stage}/{modality}_recon|kl``.

    ``image_turns`` (not in the paper): the visual VAE trains on each image turned by a random number of quarters
    (terrain.models.components.random_quarter_turns); validation and encoding see the frames as they are. The
    turns are drawn from a generator of their own (seeded from torch's initial seed, which Lightning's seeding
    sets), so that the option changes the visual inputs only: the audio VAE, the batch order and every other
    draw are as without it."""

    def __init__(self, nets: dict[str, GaussianVAE], optimizer: OptimizerFactory | None = None, beta: float = 1.0,
                 kl_warmup_epochs: int = 0, image_turns: bool = False):
        super().__init__(nets, optimizer)
        self.beta, self.kl_warmup_epochs, self.image_turns = beta, kl_warmup_epochs, image_turns
        self._turn_generator: torch.Generator | None = None

    def _generator(self) -> torch.Generator:
        if self._turn_generator is None:
            self._turn_generator = torch.Generator().manual_seed(torch.initial_seed())
        return self._turn_generator

    def _turned(self, images: torch.Tensor) -> torch.Tensor:
        return random_quarter_turns(images, self._generator())

    # the turns' generator travels with the checkpoint, so that a resumed fit draws the turns an uninterrupted
    # one would (re-seeded, it would repeat the first epochs' turns)
    def on_save_checkpoint(self, checkpoint: dict) -> None:
        if self.image_turns:
            checkpoint["image_turns_generator"] = self._generator().get_state()

    def on_load_checkpoint(self, checkpoint: dict) -> None:
        state = checkpoint.get("image_turns_generator")
        if self.image_turns and state is not None:
            self._generator().set_state(state.cpu())  # a CPU generator, wherever map_location put the state

    def _beta(self) -> float:
        # KL warm-up keeps the encoder from collapsing onto the prior before the decoder is useful
        if self.kl_warmup_epochs <= 0:
            return self.beta
        return self.beta * min(1.0, (self.current_epoch + 1) / self.kl_warmup_epochs)

    def losses(self, batch: dict) -> dict[str, torch.Tensor]:
        terms: dict[str, torch.Tensor] = {}
        total = 0.0
        for modality, net in self.nets.items():
            x = batch[MODALITY_KEYS[modality]]
            if modality == "visual" and self.image_turns and self.training:
                x = self._turned(x)
            recon, mu, logvar = net(x)
            elbo = elbo_loss(x, recon, mu, logvar, self._beta())
            terms[f"{modality}_recon"], terms[f"{modality}_kl"] = elbo["recon"], elbo["kl"]
            total = total + elbo["loss"]
        terms["loss"] = total
        return terms

    @torch.no_grad()
    def encode(self, batch: dict) -> dict[str, torch.Tensor]:
        """Posterior means per modality."""
        return {m: net.encode(batch[MODALITY_KEYS[m]]) for m, net in self.nets.items()}

    @torch.no_grad()
    def reconstruct(self, batch: dict, modality: str) -> torch.Tensor:
        net = self.nets[modality]
        return net.decoder(net.encode(batch[MODALITY_KEYS[modality]]))


class AudioVAE(VAEModule):
    """Fully connected VAE over the standardised 26 MFCCs."""

    def __init__(self, input_dim: int = 26, hidden: Sequence[int] = (128, 64), latent_dim: int = 16,
                 optimizer: OptimizerFactory | None = None, beta: float = 1.0, kl_warmup_epochs: int = 0):
        super().__init__({"audio": audio_vae_net(input_dim, hidden, latent_dim)}, optimizer, beta, kl_warmup_epochs)
        self.save_hyperparameters(ignore=["optimizer"])


class VisualVAE(VAEModule):
    """Convolutional VAE over standardised RGB crops."""

    def __init__(self, image_size: int = 128, channels: Sequence[int] = (16, 32, 64, 128), latent_dim: int = 16,
                 optimizer: OptimizerFactory | None = None, beta: float = 1.0, kl_warmup_epochs: int = 0,
                 image_turns: bool = False):
        super().__init__({"visual": visual_vae_net(image_size, channels, latent_dim)}, optimizer, beta,
                         kl_warmup_epochs, image_turns)
        self.save_hyperparameters(ignore=["optimizer"])


class AudioVisualVAE(VAEModule):
    """The audio and the visual VAE of the paper, trained in one fit."""

    def __init__(self, audio: dict | None = None, visual: dict | None = None, optimizer: OptimizerFactory | None = None,
                 beta: float = 1.0, kl_warmup_epochs: int = 0, image_turns: bool = False):
        super().__init__({"audio": audio_vae_net(**(audio or {})), "visual": visual_vae_net(**(visual or {}))},
                         optimizer, beta, kl_warmup_epochs, image_turns)
        self.save_hyperparameters(ignore=["optimizer"])
