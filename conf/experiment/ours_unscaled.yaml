# @package _global_
# Ablation: the paper's method read literally: raw Euclidean distances in eq. 3 (no scaling between the two
# latent spaces) and as many sequence-EM components as terrain types, one EM start. What `ours` was until the
# choices in conf/clustering/ours.yaml were set on development scenes.
defaults:
  - override /model/representation: audio_visual_vae
  - override /clustering: ours

experiment_name: ours_unscaled
clustering:
  scale: none
  components_per_cluster: 1
  n_init: 1
