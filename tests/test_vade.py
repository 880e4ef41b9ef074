"""VaDE: the loss, the pretraining -> mixture initialisation switch, and labels from its posteriors."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from terrain.clustering import PosteriorArgmax
from terrain.models import VaDE
from terrain.models.vade import vade_loss


def test_vade_kl_matches_a_monte_carlo_estimate():
    """KL part = E_q[log q(z)q(c|x) - log p(z|c)p(c)], estimated by sampling z and c."""
    torch.manual_seed(0)
    mu, logvar = torch.tensor([[0.5, -1.0]]), torch.tensor([[-1.0, -0.5]])
    log_pi = torch.log(torch.tensor([0.3, 0.7]))
    mu_c, logvar_c = torch.tensor([[0.0, 0.0], [1.0, -1.0]]), torch.tensor([[0.0, 0.0], [-0.5, 0.2]])
    kl, gamma = vade_loss(mu, mu, logvar, log_pi, mu_c, logvar_c)
    # the analytic expectation with gamma fixed at the mean equals sampling z ~ q(z|x) with that gamma
    z = mu + torch.randn(200000, 2) * torch.exp(0.5 * logvar)
    normal = torch.distributions.Normal
    log_q_z = normal(mu, torch.exp(0.5 * logvar)).log_prob(z).sum(1)
    log_p = torch.stack([normal(mu_c[c], torch.exp(0.5 * logvar_c[c])).log_prob(z).sum(1) + log_pi[c] for c in range(2)], 1)
    mc = (log_q_z + (gamma * torch.log(gamma)).sum(1) - (gamma * log_p).sum(1)).mean()
    assert float(kl) == pytest.approx(float(mc), abs=0.02)
    assert gamma.sum().item() == pytest.approx(1.0) and math.isfinite(float(kl))


def test_bad_arguments():
    with pytest.raises(ValueError, match="modalities must be a non-empty subset"):
        VaDE(modalities=["lidar"])
    with pytest.raises(ValueError, match="VaDE needs a fixed cluster count"):
        VaDE(n_clusters="auto")


def test_posterior_argmax_labels():
    P = np.array([[0.9, 0.1, 0.0], [0.2, 0.0, 0.8], [0.1, 0.0, 0.9]])
    assert PosteriorArgmax().fit_predict({"vade_posterior": P}).tolist() == [0, 1, 1]  # ids without gaps
    with pytest.raises(ValueError, match=r"features lack modalities \['vade_posterior'\]"):
        PosteriorArgmax().fit({"audio": P})


def test_pretraining_then_mixture_initialisation(data_dir, tiny_scene):
    import lightning as L

    from terrain.datamodules import TerrainDataModule

    L.seed_everything(0)
    dm = TerrainDataModule({"name": "GHC", "synthetic": {"size": "tiny", "seed": 0}}, data_dir=str(data_dir),
                           cache_dir=str(data_dir / "cache"), batch_size=32, frame_stride=2, progress=False)
    model = VaDE(modalities=["audio", "visual"], n_clusters=4, visual={"channels": [8, 16, 32, 32]}, pretrain_epochs=1)
    mu_before = model.mu_c.detach().clone()
    trainer = L.Trainer(max_epochs=2, logger=False, enable_checkpointing=False, enable_progress_bar=False,
                        enable_model_summary=False)
    trainer.fit(model, datamodule=dm)
    assert model.pretrained and not torch.allclose(model.mu_c.detach(), mu_before)
    out = model.encode(next(iter(dm.frames_dataloader("train"))))
    assert out["z"].shape[1] == 32 and torch.allclose(out["vade_posterior"].sum(1), torch.ones(len(out["z"])))
