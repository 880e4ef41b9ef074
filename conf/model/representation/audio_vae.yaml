_target_: terrain.models.AudioVAE
input_dim: ${data.features.n_mfcc}
hidden: [128, 64]
latent_dim: 16
beta: 1.0
kl_warmup_epochs: 3
optimizer:
  _target_: torch.optim.Adam
  _partial_: true
  lr: 1.0e-3
