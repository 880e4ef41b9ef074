# @package _global_
# Optuna over the clustering and latent sizes, maximising the NMI of the pseudo labels:
#   python -m terrain.train -m hparams_search=nmi_optuna experiment=ours scene=GHC
# train() returns ${optimized_metric}; the classifier stage is skipped (NMI does not need it).
defaults:
  - override /hydra/sweeper: optuna

optimized_metric: cluster/nmi
stages:
  classifier:
    max_epochs: 0

hydra:
  mode: MULTIRUN
  sweeper:
    _target_: hydra_plugins.hydra_optuna_sweeper.optuna_sweeper.OptunaSweeper
    storage: null
    study_name: terrain_nmi
    n_jobs: 1
    direction: maximize
    n_trials: 20
    sampler:
      _target_: optuna.samplers.TPESampler
      seed: 1234
      n_startup_trials: 5
    params:
      clustering.linkage: choice(average, complete)
      clustering.scale: choice(none, median, rank)
      clustering.n_sequence_components: choice(4, 8, 12)
      clustering.anchor_frames: choice(0, 15, 30)
      model.representation.audio.latent_dim: choice(8, 16)
      model.representation.visual.latent_dim: choice(8, 16, 32)
