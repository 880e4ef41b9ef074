"""A Gaussian VAE (Kingma & Welling 2014) around any encoder returning (mu, logvar) and any decoder."""

from __future__ import annotations

import torch
from torch import nn


class GaussianVAE(nn.Module):
    def __init__(self, encoder: nn.Module, decoder: nn.Module):
        super().__init__()
        self.encoder, self.decoder = encoder, decoder

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        mu, logvar = self.encoder(x)
        z = mu + torch.randn_like(mu) * torch.exp(0.5 * logvar) if self.training else mu
        return self.decoder(z), mu, logvar

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        """Posterior means: the latent features the clustering uses."""
        return self.encoder(x)[0]
