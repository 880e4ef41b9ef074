# @package _global_
# Baseline (paper Tables I/II): VaDE on visual; labels = argmax q(c|x).
defaults:
  - override /model/representation: vade
  - override /clustering: vade

experiment_name: visual_vade
model:
  representation:
    modalities: [visual]
