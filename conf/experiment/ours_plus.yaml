# @package _global_
# Our variant: the paper's method plus what it does not have, chosen on development scenes only (7 paper-preset
# scenes at scene seed 1 x training seeds 0 and 1, and the two semi-real scenes; bench/select_variant.py,
# docs/RESULTS.md): sequences proposed by both latents (a weak audio channel cannot cut them alone), 6 EM
# components per terrain type (over-segmenting), and no cluster below 5 % of the frames (an outlier stretch
# cannot take a cluster). The camera-wheel lag estimate is not in it: on the development scenes it hurt.
defaults:
  - override /model/representation: audio_visual_vae
  - override /clustering: ours

experiment_name: ours_plus
clustering:
  scale: median
  proposal: audio_visual
  components_per_cluster: 6
  n_init: 3
  min_cluster_share: 0.05
