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
# Size of the synthetic scenes: tiny | default (the CPU main job) | paper (about 8,000 frames per split, GPUs).
scene_size: default

# Per-stage training lengths and frame thinning (neighbouring frames at 30 fps are near duplicates).
stages:
  representation:
    max_epochs: 15
    frame_stride: 2
  classifier:
    max_epochs: 4
    frame_stride: 3

# Baselines scored on the same latents as the configured clustering, logged as cluster/nmi_<name> (they never
# become pseudo labels). Those needing a modality the representation lacks are skipped. `baselines={}` turns off.
baselines:
  audio_em: {_target_: terrain.clustering.FrameClustering, method: em, modalities: [audio], n_clusters: null}
  visual_em: {_target_: terrain.clustering.FrameClustering, method: em, modalities: [visual], n_clusters: null}
  audio_visual_em: {_target_: terrain.clustering.FrameClustering, method: em, modalities: [audio, visual], n_clusters: null}
  audio_kmeans: {_target_: terrain.clustering.FrameClustering, method: kmeans, modalities: [audio], n_clusters: null}
  visual_kmeans: {_target_: terrain.clustering.FrameClustering, method: kmeans, modalities: [visual], n_clusters: null}
  audio_visual_kmeans: {_target_: terrain.clustering.FrameClustering, method: kmeans, modalities: [audio, visual], n_clusters: null}
  ours_no_switch: {_target_: terrain.clustering.FeatureSwitchingClustering, switching: false, n_clusters: null}
  ours_plus: {_target_: terrain.clustering.FeatureSwitchingClustering, scale: median, n_clusters: null}

save_checkpoints: true
# torch's intra-op threads per run; null = torch's default (every core). Parallel sweeps on one machine:
# hydra/launcher=local threads=1 (n_jobs x threads <= cores).
threads: null
# The value train() returns, for sweepers: any key of metrics.json written with "/" (cluster/nmi, test/accuracy).
optimized_metric: cluster/nmi
