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

# Per-stage training lengths (each stage's frame thinning is data.frame_stride) and precision: null =
# trainer.precision; auto = bf16-mixed where the hardware has bf16 and the trainer asks for 32-true (the ResNet's
# training step 2.6x faster on an AMX CPU with channels_last; docs/BENCHMARKS.md), else trainer.precision.
stages:
  representation:
    max_epochs: 15
    precision: null
  classifier:
    max_epochs: 4
    precision: auto

# Baselines scored on the same latents as the configured clustering, logged as cluster/nmi_<name> (they never
# become pseudo labels). Those needing feature keys the representation lacks are listed in metrics.json's
# skipped_baselines. `baselines=null` turns them off. n_clusters: null = the scene's class count.
baselines:
  audio_em: {_target_: terrain.clustering.FrameClustering, method: em, feature_keys: [audio], n_clusters: null, random_state: "${seed}"}
  visual_em: {_target_: terrain.clustering.FrameClustering, method: em, feature_keys: [visual], n_clusters: null, random_state: "${seed}"}
  audio_visual_em: {_target_: terrain.clustering.FrameClustering, method: em, feature_keys: [audio, visual], n_clusters: null, random_state: "${seed}"}
  audio_kmeans: {_target_: terrain.clustering.FrameClustering, method: kmeans, feature_keys: [audio], n_clusters: null, random_state: "${seed}"}
  visual_kmeans: {_target_: terrain.clustering.FrameClustering, method: kmeans, feature_keys: [visual], n_clusters: null, random_state: "${seed}"}
  audio_visual_kmeans: {_target_: terrain.clustering.FrameClustering, method: kmeans, feature_keys: [audio, visual], n_clusters: null, random_state: "${seed}"}
  # the clustering of experiment=<name> (tests/test_configs.py checks they agree)
  ours_unscaled: {_target_: terrain.clustering.FeatureSwitchingClustering, scale: none, components_per_cluster: 1, n_init: 1, n_clusters: null, random_state: "${seed}"}
  ours: {_target_: terrain.clustering.FeatureSwitchingClustering, scale: median, components_per_cluster: 4, n_init: 3, n_clusters: null, random_state: "${seed}"}
  ours_no_switch: {_target_: terrain.clustering.FeatureSwitchingClustering, switching: false, scale: median, components_per_cluster: 4, n_init: 3, n_clusters: null, random_state: "${seed}"}
  ours_plus:
    _target_: terrain.clustering.ConsensusClustering
    components_per_cluster: [4, 6, 8]
    n_seeds: 3
    min_cluster_share: 0.05
    anchor_frames: 30
    n_clusters: null
    random_state: "${seed}"
    n_jobs: ${if_null:${threads},-1}
    estimator: {_target_: terrain.clustering.FeatureSwitchingClustering, scale: median, proposal: audio_visual, n_init: 1, min_cluster_share: 0.05, visual_keys: [visual, image_stats], visual_selection: all, audio_keys: [audio], audio_fallback_keys: [mfcc], min_audio_agreement: 50, lag_frames: auto, deciders: auto, min_structure_ratio: 0.6, structure_floor: 0.25, structure_measure: silhouette, max_em_frames: 6000, max_sequences: 1000, n_clusters: null}

# After every epoch (checkpoints/<stage>.ckpt, with the random generators' states): what `resume` continues from.
save_checkpoints: true
# resume=<run dir>: continue a killed run in its own directory, from its last finished stage and the last epoch of
# the running one (the run's overrides are read from <run dir>/.hydra/overrides.yaml; docs/RELIABILITY.md).
resume: null
# Threads per run: torch's intra-op threads and the clustering stage's (baselines and consensus members fitted at
# once); null = every core. Parallel sweeps on one machine: hydra/launcher=local threads=1 (n_jobs x threads <= cores).
threads: null
# The value train() returns, for sweepers: any key of metrics.json written with "/" (cluster/nmi, test/accuracy).
optimized_metric: cluster/nmi
