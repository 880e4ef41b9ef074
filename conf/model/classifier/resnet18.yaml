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
