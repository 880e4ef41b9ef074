# The paper's two VAEs, trained in one fit. Equal latent sizes do not put eq. 3's two distances on one scale
# (the visual posterior means spread several times wider): the clusterers scale them first (clustering.scale;
# docs/MODELS.md).
_target_: terrain.models.AudioVisualVAE
audio:
  input_dim: ${data.features.n_mfcc}
  hidden: [128, 64]
  latent_dim: 16
visual:
  image_size: ${data.features.image_size}
  channels: [16, 32, 64, 128]
  latent_dim: 16
beta: 1.0
kl_warmup_epochs: 3
image_turns: false  # (not in the paper) train the visual VAE on frames turned by random quarters
optimizer:
  _target_: torch.optim.Adam
  _partial_: true
  lr: 1.0e-3
