"""VaDE (Jiang et al., IJCAI 2017): a VAE whose prior is a Gaussian mixture; cluster = argmax q(c | x).

On audio, visual, or both: with both, each modality has its own encoder/decoder and the latent is the
concatenation [z_audio, z_visual] under one mixture prior.

The public VaDE code cannot be reproduced without its pretraining step, and results swing with the mixture's
initialisation, so both are part of this module:

1. epochs < ``pretrain_epochs``: a plain autoencoder (reconstruction of the posterior mean only);
2. at epoch ``pretrain_epochs``: a diagonal GaussianMixture (scikit-learn, seeded) fitted on the encoded train
   frames initialises π, μ_c, σ²_c (on rank 0, then broadcast);
3. afterwards: the VaDE ELBO, its KL part weighted up from 0 to 1 over ``kl_warmup_epochs`` (0: at once, as
   the paper's). Without the ramp the mixture, now fitted on sampled z, can follow posterior noise wider than the
   encoder's spread of the frames and collapse onto one component (audio VaDE: RESULTS.md).

``encode`` returns the latent means under ``"z"`` and the cluster posteriors under ``"vade_posterior"``; the
clusterer :class:`terrain.clustering.PosteriorArgmax` turns the latter into labels (torch-free).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
import torch
from sklearn.mixture import GaussianMixture
from torch import nn

from terrain.checks import is_int
from terrain.inference import map_batches
from terrain.models.losses import gaussian_recon
from terrain.models.representation import MODALITY_KEYS, OptimizerFactory, RepresentationModule
from terrain.models.vae import audio_vae_net, visual_vae_net


def vade_loss(z: torch.Tensor, mu: torch.Tensor, logvar: torch.Tensor, log_pi: torch.Tensor, mu_c: torch.Tensor,
              logvar_c: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The KL part of VaDE's negative ELBO (averaged over the batch), and γ = q(c|x) (batch, K).

    γ is evaluated at the sampled z, as in the paper; the reconstruction term is added by the caller.
    """
    log_p_z_c = -0.5 * (math.log(2 * math.pi) + logvar_c[None] + (z[:, None] - mu_c[None]) ** 2 / logvar_c.exp()[None]).sum(-1)
    log_gamma = torch.log_softmax(log_pi[None] + log_p_z_c, dim=1)
    gamma = log_gamma.exp()
    var, var_c = logvar.exp(), logvar_c.exp()
    # E_q[log p(z|c)] under the Gaussian posterior, weighted by γ
    e_log_p_z = -0.5 * (gamma * (math.log(2 * math.pi) + logvar_c[None] + var[:, None] / var_c[None]
                                 + (mu[:, None] - mu_c[None]) ** 2 / var_c[None]).sum(-1)).sum(1)
    e_log_p_c = (gamma * log_pi[None]).sum(1)
    e_log_q_z = -0.5 * (math.log(2 * math.pi) + 1 + logvar).sum(1)
    e_log_q_c = (gamma * log_gamma).sum(1)
    kl = e_log_q_z + e_log_q_c - e_log_p_z - e_log_p_c
    return kl.mean(), gamma


class VaDE(RepresentationModule):
    def __init__(self, modalities: Sequence[str] = ("audio",), n_clusters: int = 4, audio: dict | None = None,
                 visual: dict | None = None, pretrain_epochs: int = 5, optimizer: OptimizerFactory | None = None,
                 init_seed: int = 0, kl_warmup_epochs: int = 0):
        if not is_int(n_clusters) or n_clusters < 1:
            raise ValueError(f"VaDE needs a fixed cluster count (its mixture size), got n_clusters={n_clusters!r}; "
                             "set model.representation.n_clusters to an int (or null for the scene's class count)")
        unknown = set(modalities) - set(MODALITY_KEYS)
        if not modalities or unknown:
            raise ValueError(f"modalities must be a non-empty subset of {sorted(MODALITY_KEYS)}, got {list(modalities)}")
        if not is_int(kl_warmup_epochs) or kl_warmup_epochs < 0:
            raise ValueError(f"kl_warmup_epochs must be a whole number >= 0, got {kl_warmup_epochs!r}")
        # Python ints in the hyperparameters: a weights_only checkpoint load refuses NumPy scalars
        n_clusters, kl_warmup_epochs = int(n_clusters), int(kl_warmup_epochs)
        builders = {"audio": lambda: audio_vae_net(**(audio or {})), "visual": lambda: visual_vae_net(**(visual or {}))}
        super().__init__({m: builders[m]() for m in modalities}, optimizer)
        self.save_hyperparameters(ignore=["optimizer"])
        dim = sum(net.encoder.mu.out_features for net in self.nets.values())
        self.log_pi = nn.Parameter(torch.full((n_clusters,), -math.log(n_clusters)))
        self.mu_c = nn.Parameter(torch.randn(n_clusters, dim) * 0.1)
        self.logvar_c = nn.Parameter(torch.zeros(n_clusters, dim))
        self.pretrained = False

    def _encode(self, batch: dict) -> tuple[torch.Tensor, torch.Tensor]:
        mus, logvars = zip(*(net.encoder(batch[MODALITY_KEYS[m]]) for m, net in self.nets.items()))
        return torch.cat(mus, 1), torch.cat(logvars, 1)

    def _split(self, z: torch.Tensor) -> dict[str, torch.Tensor]:
        """The concatenated latent, cut back into each modality's part."""
        sizes = [net.encoder.mu.out_features for net in self.nets.values()]
        return dict(zip(self.nets.keys(), torch.split(z, sizes, dim=1)))

    def _recon(self, batch: dict, z: torch.Tensor) -> torch.Tensor:
        return sum(gaussian_recon(batch[MODALITY_KEYS[m]], self.nets[m].decoder(part))
                   for m, part in self._split(z).items())

    def on_train_epoch_start(self) -> None:
        if self.current_epoch >= self.hparams.pretrain_epochs and not self.pretrained:
            self.init_mixture()

    @torch.no_grad()
    def init_mixture(self) -> None:
        """Fit a seeded diagonal GMM on the encoded train frames; its parameters initialise the prior."""
        params = None
        if self.trainer.is_global_zero:
            z = map_batches(self, self.trainer.datamodule.frames_dataloader("train"),
                            lambda b: {"z": self._encode(b)[0]})["z"]
            gmm = GaussianMixture(self.hparams.n_clusters, covariance_type="diag", reg_covar=1e-4,
                                  random_state=self.hparams.init_seed).fit(z)
            params = (np.log(gmm.weights_), gmm.means_, np.log(gmm.covariances_))
        params = self.trainer.strategy.broadcast(params, src=0)
        for p, v in zip((self.log_pi, self.mu_c, self.logvar_c), params):
            p.data.copy_(torch.as_tensor(v, dtype=p.dtype))
        self.pretrained = True

    def kl_weight(self) -> float:
        """The KL part's weight in the epoch under way: 1 / w, 2 / w ... 1 over the first w epochs after
        pretraining (w = ``kl_warmup_epochs``), 1 without a warm-up."""
        w = self.hparams.kl_warmup_epochs
        if w <= 0:
            return 1.0
        return min(1.0, (self.current_epoch - self.hparams.pretrain_epochs + 1) / w)

    def losses(self, batch: dict) -> dict[str, torch.Tensor]:
        mu, logvar = self._encode(batch)
        if not self.pretrained:
            recon = self._recon(batch, mu)  # autoencoder pretraining
            return {"pretrain_recon": recon, "loss": recon}
        z = mu + torch.randn_like(mu) * torch.exp(0.5 * logvar) if self.training else mu
        recon = self._recon(batch, z)
        kl, _ = vade_loss(z, mu, logvar, torch.log_softmax(self.log_pi, 0), self.mu_c, self.logvar_c)
        return {"recon": recon, "kl": kl, "loss": recon + self.kl_weight() * kl}

    @torch.no_grad()
    def encode(self, batch: dict) -> dict[str, torch.Tensor]:
        mu, logvar = self._encode(batch)
        if not self.pretrained:  # before the mixture exists (e.g. an epoch-0 check), posteriors are uniform
            gamma = torch.full((len(mu), self.hparams.n_clusters), 1.0 / self.hparams.n_clusters, device=mu.device)
        else:
            _, gamma = vade_loss(mu, mu, logvar, torch.log_softmax(self.log_pi, 0), self.mu_c, self.logvar_c)
        return {"z": mu, "vade_posterior": gamma}

    @torch.no_grad()
    def reconstruct(self, batch: dict, modality: str) -> torch.Tensor:
        return self.nets[modality].decoder(self._split(self._encode(batch)[0])[modality])

    def on_save_checkpoint(self, checkpoint: dict) -> None:
        checkpoint["vade_pretrained"] = self.pretrained

    def on_load_checkpoint(self, checkpoint: dict) -> None:
        self.pretrained = checkpoint.get("vade_pretrained", False)
