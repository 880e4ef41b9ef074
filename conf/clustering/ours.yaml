# The paper's method (eq. 1-3). n_clusters: null = the scene's class count, "auto" = discovered, or an int.
_target_: terrain.clustering.FeatureSwitchingClustering
n_clusters: null
n_sequence_components: null  # EM components for sequence detection; null = n_clusters
covariance_type: full
linkage: average
switching: true
scale: none
min_sequence_frames: 1  # EM runs shorter than this are merged into a neighbour (1 = off)
anchor_frames: 0        # sequences shorter than this join the nearest long one after clustering (0 = off)
max_clusters: 10
random_state: ${seed}
