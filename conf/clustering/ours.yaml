# The paper's method (eq. 1-3). n_clusters: null = the scene's class count, "auto" = discovered, or an int.
# Two choices the paper leaves open are set to what worked on development scenes (docs/RESULTS.md, "A fourth
# development seed: the paper's open choices on 30 development runs"): each modality's sequence distances divided
# by their median before eq. 3's minimum, and 4 EM components per terrain type (3 restarts).
# experiment=ours_unscaled is the literal reading (scale none, one component per type).
_target_: terrain.clustering.FeatureSwitchingClustering
n_clusters: null
n_sequence_components: null  # EM components for sequence detection; null = components_per_cluster x n_clusters
components_per_cluster: 4
n_init: 3                # restarts of the sequence EM
covariance_type: full
proposal: audio          # latents that propose sequences: audio (the paper) | audio_visual
linkage: average
switching: true
scale: median            # none | median | rank | zscore: how the two latents' distances meet in eq. 3
lag_frames: 0            # audio frame t + lag pairs with camera frame t; "auto" = estimated from the data
max_lag_frames: 90
min_sequence_frames: 1   # EM runs shorter than this are merged into a neighbour (1 = off)
anchor_frames: 0         # sequences shorter than this join the nearest long one after clustering (0 = off)
min_cluster_share: 0.0   # no cluster below this share of the frames: the tree is cut finer, light clusters join (0 = off)
max_sequences: 2000      # memory bound: at most this many (the longest) sequences enter eq. 3's matrix
max_em_frames: 10000     # time bound: above it the sequence EM is fitted on every n-th frame (null = all)
visual_keys: [visual]    # eq. 3's visual side: [visual] (z_visual) or [visual, image_stats] (+ colour/texture statistics)
max_clusters: 10
random_state: ${seed}
