# @package _global_
# Paper Table II "ours w/o feature switching": sequences as ours, one Euclidean distance on [z_audio, z_visual].
defaults:
  - override /model/representation: audio_visual_vae
  - override /clustering: ours

experiment_name: ours_no_switch
clustering:
  switching: false
