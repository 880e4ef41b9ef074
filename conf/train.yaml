# Composition root of `python -m terrain.train`. Groups follow lightning-hydra-template's taxonomy.
defaults:
  - _self_
  - paths: default
  - hydra: default
  - scene: GHC
  - data: default
  - model: default
  - clustering: ours
  - trainer: cpu
  - callbacks: default
  - logger: tensorboard
  - experiment: null
  - debug: null
  - hparams_search: null

task_name: train
experiment_name: ours  # experiment files set this; it names the run in metrics.json and reports
seed: 0

# Per-stage training lengths and frame thinning (neighbouring frames at 30 fps are near duplicates).
stages:
  representation:
    max_epochs: 15
    frame_stride: 2
  classifier:
    max_epochs: 4
    frame_stride: 3

save_checkpoints: true
# The value train() returns, for sweepers: any key of metrics.json written with "/" (cluster/nmi, test/accuracy).
optimized_metric: cluster/nmi
