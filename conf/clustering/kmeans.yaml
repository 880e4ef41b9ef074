# Baseline: K-means on each frame's latent features (feature_keys: [audio], [visual] or [audio, visual]).
_target_: terrain.clustering.FrameClustering
method: kmeans
feature_keys: [audio]
n_clusters: null
max_clusters: 10
random_state: ${seed}
