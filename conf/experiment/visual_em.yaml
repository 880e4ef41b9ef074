# @package _global_
# Baseline (Table I): EM on z_visual per frame.
defaults:
  - override /model/representation: visual_vae
  - override /clustering: em

experiment_name: visual_em
clustering:
  modalities: [visual]
