"""VaDE: the loss, the pretraining -> mixture initialisation switch, and labels from its posteriors."""

from __future__ import annotations


import numpy as np
import pytest
import torch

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


def test_gamma_is_the_bayes_posterior_of_each_frame():
    """γ_ic = π_c N(z_i; μ_c, σ²_c) / Σ_k π_k N(z_i; μ_k, σ²_k), row by row (a softmax over the batch axis, or
    a missing prior or variance term, gives other numbers)."""
    z = torch.tensor([[0.5, -1.0], [2.0, 0.3], [-1.0, -1.5]])
    log_pi = torch.log(torch.tensor([0.2, 0.5, 0.3]))
    mu_c = torch.tensor([[0.0, 0.0], [1.0, -1.0], [2.0, 1.0]])
    logvar_c = torch.tensor([[0.0, 0.0], [-0.5, 0.2], [0.3, -0.3]])
    _, gamma = vade_loss(z, z, torch.zeros_like(z), log_pi, mu_c, logvar_c)
    normal = torch.distributions.Normal(mu_c[None], torch.exp(0.5 * logvar_c)[None])
    joint = log_pi.exp()[None] * normal.log_prob(z[:, None]).sum(-1).exp()
    torch.testing.assert_close(gamma, joint / joint.sum(1, keepdim=True))


def test_bad_arguments():
    with pytest.raises(ValueError, match="modalities must be a non-empty subset"):
        VaDE(modalities=["lidar"])
    with pytest.raises(ValueError, match="VaDE needs a fixed cluster count .* set model.representation.n_clusters"):
        VaDE(n_clusters="auto")
    with pytest.raises(ValueError, match="VaDE needs a fixed cluster count .* got n_clusters=True"):
        VaDE(n_clusters=True)
    # a NumPy count is taken, as a Python int: a weights_only checkpoint load refuses NumPy scalars
    assert type(VaDE(n_clusters=np.int64(3)).hparams.n_clusters) is int


def test_mixture_is_initialised_from_a_seeded_gmm_on_the_pretrained_encoder(data_dir, tiny_scene):
    """After the pretraining epochs, π, μ_c, σ²_c are exactly a seeded diagonal GMM fitted on the encoded train
    frames, and the posteriors VaDE then reports are that GMM's (Adam steps alone would not give either)."""
    import lightning as L
    from sklearn.mixture import GaussianMixture

    from terrain.callbacks import encode_split
    from terrain.datamodules import TerrainDataModule

    L.seed_everything(0)
    dm = TerrainDataModule({"name": "GHC", "synthetic": {"size": "tiny", "seed": 0}}, data_dir=str(data_dir),
                           cache_dir=str(data_dir / "cache"), batch_size=32, frame_stride=2, progress=False)
    model = VaDE(modalities=["audio", "visual"], n_clusters=4, visual={"channels": [8, 16, 32, 32]},
                 pretrain_epochs=1, init_seed=7)
    calls = []
    init = model.init_mixture
    model.init_mixture = lambda: (calls.append(model.current_epoch), init())[1]
    trainer = L.Trainer(max_epochs=1, logger=False, enable_checkpointing=False, enable_progress_bar=False,
                        enable_model_summary=False)
    trainer.fit(model, datamodule=dm)
    assert calls == [] and not model.pretrained  # epoch 0 pretrains only
    z = encode_split(model, dm, "train")["z"]
    model.init_mixture()
    gmm = GaussianMixture(4, covariance_type="diag", reg_covar=1e-4, random_state=7).fit(z)
    np.testing.assert_allclose(torch.softmax(model.log_pi, 0).detach().numpy(), gmm.weights_, rtol=1e-5)
    np.testing.assert_allclose(model.mu_c.detach().numpy(), gmm.means_, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(model.logvar_c.exp().detach().numpy(), gmm.covariances_, rtol=1e-4)
    posterior = encode_split(model, dm, "train")["vade_posterior"]
    np.testing.assert_allclose(posterior, gmm.predict_proba(z), atol=1e-4)
    # in a longer fit the hook runs the initialisation once, at the first epoch after pretraining
    trainer = L.Trainer(max_epochs=3, logger=False, enable_checkpointing=False, enable_progress_bar=False,
                        enable_model_summary=False)
    fresh = VaDE(modalities=["audio"], n_clusters=3, pretrain_epochs=1)
    seen = []
    fresh_init = fresh.init_mixture
    fresh.init_mixture = lambda: (seen.append(fresh.current_epoch), fresh_init())[1]
    trainer.fit(fresh, datamodule=dm)
    assert seen == [1] and fresh.pretrained


def test_kl_warm_up_ramps_the_kl_part_after_pretraining(monkeypatch):
    """w = kl_warmup_epochs: weight 1/w, 2/w, ... 1 from the first epoch after pretraining; the loss is
    recon + weight * kl (a ramp counted from epoch 0, or applied to recon, would not give these)."""
    from terrain.models.vade import VaDE

    epoch = [0]
    monkeypatch.setattr(VaDE, "current_epoch", property(lambda self: epoch[0]))
    model = VaDE(modalities=["audio"], n_clusters=3, pretrain_epochs=2, kl_warmup_epochs=3)
    model.pretrained = True
    batch = {"mfcc": torch.randn(8, 26), "index": torch.arange(8)}
    weights = []
    for epoch[0] in (2, 3, 4, 5):
        terms = model.losses(batch)
        weights.append(model.kl_weight())
        torch.testing.assert_close(terms["loss"], terms["recon"] + model.kl_weight() * terms["kl"])
    assert weights == pytest.approx([1 / 3, 2 / 3, 1.0, 1.0])
    assert VaDE(modalities=["audio"], n_clusters=3, kl_warmup_epochs=0).kl_weight() == 1.0
    with pytest.raises(ValueError, match=r"kl_warmup_epochs must be a whole number >= 0, got -1"):
        VaDE(modalities=["audio"], n_clusters=3, kl_warmup_epochs=-1)
