# @package _global_
# Baseline (paper Tables I/II): EM on each frame's concatenated [z_audio, z_visual].
defaults:
  - override /model/representation: audio_visual_vae
  - override /clustering: em

experiment_name: audio_visual_em
clustering:
  feature_keys: [audio, visual]
