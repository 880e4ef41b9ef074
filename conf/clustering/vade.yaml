# Labels are VaDE's own: argmax of the mixture posterior q(c|x). The cluster count is VaDE's mixture size
# (model.representation.n_clusters).
_target_: terrain.clustering.PosteriorArgmax
key: vade_posterior
