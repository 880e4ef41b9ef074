"""Losses as pure functions."""

from __future__ import annotations

import torch
import torch.nn.functional as F


def kl_standard_normal(mu: torch.Tensor, logvar: torch.Tensor) -> torch.Tensor:
    """KL(q(z|x) || N(0, I)), summed over latent dimensions, averaged over the batch."""
    return (-0.5 * (1 + logvar - mu.pow(2) - logvar.exp())).sum(dim=1).mean()


def gaussian_recon(x: torch.Tensor, recon: torch.Tensor) -> torch.Tensor:
    """Negative log-likelihood of a unit-variance Gaussian decoder up to a constant: 0.5 * squared error, summed
    over the data dimensions, averaged over the batch (inputs are standardised, so unit variance is apt)."""
    return 0.5 * F.mse_loss(recon, x, reduction="none").flatten(1).sum(dim=1).mean()


def elbo_loss(x: torch.Tensor, recon: torch.Tensor, mu: torch.Tensor, logvar: torch.Tensor,
              beta: float = 1.0) -> dict[str, torch.Tensor]:
    """Negative ELBO = reconstruction NLL + beta * KL."""
    rec = gaussian_recon(x, recon)
    kl = kl_standard_normal(mu, logvar)
    return {"loss": rec + beta * kl, "recon": rec, "kl": kl}
