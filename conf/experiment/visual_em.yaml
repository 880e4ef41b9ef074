# @package _global_
# Baseline (paper Tables I/II): EM on each frame's z_visual.
defaults:
  - override /model/representation: visual_vae
  - override /clustering: em

experiment_name: visual_em
clustering:
  feature_keys: [visual]
