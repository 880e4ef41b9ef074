"""Clustering of per-frame latent features into pseudo labels: numpy / scikit-learn / scipy only (no torch).

Each step stands alone (``sequences``, ``affinity``, ``agglomerative``, ``mixture``, ``lag``, ``structure``);
``estimators`` composes them into the clusterers the configs name; ``metrics`` evaluates and ``diagnostics``
explains.
"""

from terrain.clustering.affinity import combine_distances, concat_distance, pairwise_distances, switching_distance
from terrain.clustering.agglomerative import agglomerate, weighted_silhouette
from terrain.clustering.consensus import ConsensusClustering
from terrain.clustering.diagnostics import merge_errors, sequence_ceiling_nmi, visual_share
from terrain.clustering.estimators import (FeatureSwitchingClustering, FrameClustering, PosteriorArgmax,
                                          true_run_merge_nmi)
from terrain.clustering.lag import LagEstimate, estimate_lag, shift_earlier
from terrain.clustering.metrics import HungarianMap, nmi
from terrain.clustering.mixture import fit_gmm, fit_kmeans
from terrain.clustering.sequences import merge_short_sequences, sequence_bounds, sequence_ids, sequence_means
from terrain.clustering.structure import cluster_structure, deciders_by_structure

__all__ = [
    "combine_distances", "concat_distance", "pairwise_distances", "switching_distance", "agglomerate", "weighted_silhouette",
    "ConsensusClustering", "FeatureSwitchingClustering", "FrameClustering", "PosteriorArgmax", "HungarianMap",
    "nmi", "fit_gmm",
    "fit_kmeans", "merge_short_sequences", "sequence_bounds", "sequence_ids", "sequence_means", "sequence_ceiling_nmi",
    "true_run_merge_nmi", "visual_share", "merge_errors", "LagEstimate", "estimate_lag", "shift_earlier",
    "cluster_structure", "deciders_by_structure",
]
