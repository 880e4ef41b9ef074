# Baseline: EM on each frame's latent features (modalities: [audio], [visual] or [audio, visual] concatenated).
_target_: terrain.clustering.FrameClustering
method: em
modalities: [audio]
n_clusters: null
covariance_type: full
max_clusters: 10
