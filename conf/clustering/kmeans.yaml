# Baseline: K-means on each frame's latent features (modalities: [audio], [visual] or [audio, visual]).
_target_: terrain.clustering.FrameClustering
method: kmeans
modalities: [audio]
n_clusters: null
max_clusters: 10
