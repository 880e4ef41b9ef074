# Baseline: EM on each frame's latent features (feature_keys: [audio], [visual] or [audio, visual] concatenated).
_target_: terrain.clustering.FrameClustering
method: em
feature_keys: [audio]
n_clusters: null
covariance_type: full
max_em_frames: 10000     # time bound: above it the EM is fitted on every n-th frame (null = all)
max_clusters: 10
random_state: ${seed}
