# @package _global_
# Our variant: the paper's method plus what it does not have (the camera-wheel lag, outlier handling, a consensus
# over restarts, a gate on a modality without cluster structure), chosen on development scenes only (the 7
# paper-preset scenes at scene seeds 1-3 and the two semi-real scenes; bench/select_variant.py, docs/RESULTS.md):
# conf/clustering/ours_plus.yaml.
defaults:
  - override /model/representation: audio_visual_vae
  - override /clustering: ours_plus

experiment_name: ours_plus
