# @package _global_
# Baseline (paper Tables I/II): K-means on each frame's concatenated [z_audio, z_visual].
defaults:
  - override /model/representation: audio_visual_vae
  - override /clustering: kmeans

experiment_name: audio_visual_kmeans
clustering:
  feature_keys: [audio, visual]
