# Baseline: EM on each frame's latent features (feature_keys: [audio], [visual] or [audio, visual] concatenated).
_target_: terrain.clustering.FrameClustering
method: em
feature_keys: [audio]
n_clusters: null
covariance_type: full
max_clusters: 10
random_state: ${seed}
