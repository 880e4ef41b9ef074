# @package _global_
# Our variant: the paper's method with each modality's sequence distances divided by their median before the
# minimum of eq. 3 (the two VAEs' latent spaces are not on one scale). Chosen on development scenes
# (scene.synthetic.seed=1) with bench/select_variant.py, among scaling, sequence smoothing, outlier anchoring,
# more EM components and linkage: the simplest variant within noise of the best; see docs/RESULTS.md.
defaults:
  - override /model/representation: audio_visual_vae
  - override /clustering: ours

experiment_name: ours_plus
clustering:
  scale: median
