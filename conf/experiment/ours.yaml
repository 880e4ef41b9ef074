# @package _global_
# The paper's method: audio + visual VAEs, sequence detection by audio EM, feature switching, ResNet50.
defaults:
  - override /model/representation: audio_visual_vae
  - override /clustering: ours

experiment_name: ours
