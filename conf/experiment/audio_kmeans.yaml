# @package _global_
# Baseline (paper Tables I/II): K-means on each frame's z_audio.
defaults:
  - override /model/representation: audio_vae
  - override /clustering: kmeans

experiment_name: audio_kmeans
clustering:
  feature_keys: [audio]
