# Labels are VaDE's own: argmax of the mixture posterior q(c|x).
_target_: terrain.clustering.PosteriorArgmax
key: vade_posterior
n_clusters: null
