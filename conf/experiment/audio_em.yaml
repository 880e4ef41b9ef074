# @package _global_
# Baseline (Table I): EM on z_audio per frame.
defaults:
  - override /model/representation: audio_vae
  - override /clustering: em

experiment_name: audio_em
clustering:
  modalities: [audio]
