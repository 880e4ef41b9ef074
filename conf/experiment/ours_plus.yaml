# @package _global_
# Our variant: the paper's method plus what it does not have, chosen on development scenes only (7 paper-preset
# scenes at scene seed 1 x training seeds 0 and 1, and the two semi-real scenes; bench/select_variant.py,
# docs/RESULTS.md): conf/clustering/ours_plus.yaml. The camera-wheel lag estimate is not in it: on the
# development scenes it hurt.
defaults:
  - override /model/representation: audio_visual_vae
  - override /clustering: ours_plus

experiment_name: ours_plus
