# @package _global_
# Baseline (paper Tables I/II): K-means on each frame's z_visual.
defaults:
  - override /model/representation: visual_vae
  - override /clustering: kmeans

experiment_name: visual_kmeans
clustering:
  feature_keys: [visual]
