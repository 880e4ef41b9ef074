# As the paper: ResNet50 on 128x128 crops, trained from scratch on pseudo labels (no weights are downloaded;
# weights_path may name a local state_dict, e.g. ImageNet weights saved with torch.save).
_target_: terrain.models.TerrainClassifier
backbone: resnet50
weights_path: null
augment: true
rotation: quarter  # none | quarter (exact 90° turns) | any (any angle, resampled): the floor is crossed at any
# heading; quarter chosen on development pairs by a weak margin (+3.0 over 10 noisy pairs: docs/RESULTS.md)
# The camera's light on its pixel values: each training image's brightness scaled within 1 +- exposure, each
# channel within 1 +- white_balance (auto-exposure, daylight, lamps). Chosen on 9 development pairs by the rule
# stated before them (+3.7 mean paired difference, sd 3.1; 7 of 9 higher: docs/RESULTS.md); 0 = off, as before.
exposure: 0.3
white_balance: 0.1
optimizer:
  _target_: torch.optim.AdamW
  _partial_: true
  lr: 1.0e-3
  weight_decay: 1.0e-4
# One cycle over the whole fit (warm-up, then annealing to ~0; it sets the rate, so optimizer.lr is unused, and
# cycles AdamW's beta1 0.85-0.95). On GHC pseudo labels of training seed 3: test accuracy 75.8 +- 1.7 % over 3
# classifier seeds vs 68.3 +- 4.6 % at a constant rate; not significant on 3 pairs (docs/RESULTS.md).
# scheduler: null = the optimizer's constant rate.
scheduler:
  _target_: torch.optim.lr_scheduler.OneCycleLR
  _partial_: true
  max_lr: 1.0e-3
