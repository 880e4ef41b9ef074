# A lighter backbone for laptops; otherwise as resnet50.yaml.
# weights_path may name a local state_dict, e.g. ImageNet weights saved with torch.save).
_target_: terrain.models.TerrainClassifier
backbone: resnet18
weights_path: null
augment: true
optimizer:
  _target_: torch.optim.AdamW
  _partial_: true
  lr: 1.0e-3
  weight_decay: 1.0e-4
# one cycle over the whole fit (warm-up, then annealing to ~0): on development pseudo labels (GHC scene seed 3)
# test accuracy 75.8 +- 1.7 % over 3 classifier seeds vs 68.3 +- 4.6 % at a constant rate (docs/RESULTS.md)
scheduler:
  _target_: torch.optim.lr_scheduler.OneCycleLR
  _partial_: true
  max_lr: 1.0e-3
