# @package _global_
# Baseline (paper Tables I/II): EM on each frame's z_audio.
defaults:
  - override /model/representation: audio_vae
  - override /clustering: em

experiment_name: audio_em
clustering:
  feature_keys: [audio]
