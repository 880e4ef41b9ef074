_target_: terrain.models.VisualVAE
image_size: ${data.features.image_size}
channels: [16, 32, 64, 128]
latent_dim: 16
beta: 1.0
kl_warmup_epochs: 3
image_turns: false  # (not in the paper) train on frames turned by random quarters
optimizer:
  _target_: torch.optim.Adam
  _partial_: true
  lr: 1.0e-3
