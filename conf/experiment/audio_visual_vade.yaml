# @package _global_
# Baseline (paper Tables I/II): VaDE on audio and visual, one concatenated latent; labels = argmax q(c|x).
defaults:
  - override /model/representation: vade
  - override /clustering: vade

experiment_name: audio_visual_vade
model:
  representation:
    modalities: [audio, visual]
