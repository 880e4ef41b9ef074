# VaDE (Jiang et al. 2017) with autoencoder pretraining and a seeded GMM initialisation, inside the module.
# modalities: [audio] | [visual] | [audio, visual] (one latent [z_audio, z_visual] under one mixture prior).
_target_: terrain.models.VaDE
modalities: [audio]
n_clusters: null          # mixture size; null = the scene's class count (set by terrain.train)
audio:
  input_dim: ${data.features.n_mfcc}
  hidden: [128, 64]
  latent_dim: 16
visual:
  image_size: ${data.features.image_size}
  channels: [16, 32, 64, 128]
  latent_dim: 16
pretrain_epochs: 5
kl_warmup_epochs: 0     # epochs over which the KL part ramps up after pretraining (0: the paper's VaDE)
init_seed: ${seed}
optimizer:
  _target_: torch.optim.Adam
  _partial_: true
  lr: 1.0e-3
