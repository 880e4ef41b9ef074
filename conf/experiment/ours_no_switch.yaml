# @package _global_
# Paper Table II "ours w/o feature switching": sequences and scaling as ours, but the two modalities' distances are
# combined as a concatenation would (sqrt(Da^2 + Dv^2), each median-scaled as in ours) instead of eq. 3's minimum.
# With ours_unscaled's clustering (scale none) this is one Euclidean distance on [z_audio, z_visual].
defaults:
  - override /model/representation: audio_visual_vae
  - override /clustering: ours

experiment_name: ours_no_switch
clustering:
  switching: false
