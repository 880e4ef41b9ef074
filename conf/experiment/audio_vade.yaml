# @package _global_
# Baseline (paper Tables I/II): VaDE on audio; labels = argmax q(c|x).
defaults:
  - override /model/representation: vade
  - override /clustering: vade

experiment_name: audio_vade
model:
  representation:
    modalities: [audio]
