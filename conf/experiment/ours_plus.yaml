# @package _global_
# Our variant: median-scaled feature switching with one EM component per terrain type (chosen on development
# scenes with bench/select_variant.py before the discovery work; see docs/RESULTS.md). Its redefinition with what
# the paper lacks (camera-wheel lag, sequences proposed by both modalities, outlier anchoring) is pending: on the
# development scenes none of those additions beat `ours` yet (docs/RESULTS.md, "Choices the paper leaves open").
defaults:
  - override /model/representation: audio_visual_vae
  - override /clustering: ours

experiment_name: ours_plus
clustering:
  scale: median
  components_per_cluster: 1
  n_init: 1
