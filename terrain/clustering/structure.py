"""How much cluster structure a modality's frames have, measured without labels (not in the paper).

Eq. 3's minimum lets either modality join two sequences. A modality without terrain structure (a vibration channel
that hardly depends on the floor, say) then joins sequences at random, however good the other one is. Its frames
show it: K-means on them finds no well-separated groups. The score starts from the silhouette of a K-means
clustering of the standardised frames (-1..1), fitted and scored on at most ``max_rows`` evenly spread frames
(neighbouring frames at 30 fps are near duplicates; the silhouette is quadratic in the rows).

``measure="gain"`` subtracts the silhouette of a Gaussian reference with the frames' own covariance (the same
rows and columns, no groups; after the gap statistic's idea, Tibshirani, Walther and Hastie 2001): K-means finds
some silhouette in any data, more in few columns than in many (0.10-0.26 on the development latents), and the gain
was meant to compare modalities of different widths. It gated the wrong modality on a development scene (its
audio had a gain of 0.08 and alone scores 82 NMI; docs/RESULTS.md, "The gate's measure"), so the shipped
``ours_plus`` compares the silhouette alone, with a floor (terrain.clustering.FeatureSwitchingClustering).
"""

from __future__ import annotations

import numpy as np
from sklearn.metrics import silhouette_score

from terrain.clustering._validation import as_features
from terrain.clustering.affinity import standardise
from terrain.clustering.mixture import fit_kmeans

MEASURES = ("silhouette", "gain")


def cluster_structure(X: np.ndarray, n_clusters: int, random_state: int = 0, max_rows: int = 3000,
                      measure: str = "silhouette") -> float:
    """Cluster structure of the rows of X: the K-means silhouette, or its gain over a Gaussian reference.

    >>> rng = np.random.default_rng(0)
    >>> groups = np.repeat(np.eye(3) * 10, 100, axis=0) + rng.normal(size=(300, 3))
    >>> cluster_structure(groups, 3) > 0.7 > cluster_structure(rng.normal(size=(300, 3)), 3)
    True
    >>> cluster_structure(groups, 3, measure="gain") > 0.5
    True
    >>> abs(cluster_structure(rng.normal(size=(300, 3)), 3, measure="gain")) < 0.05  # no groups: ~0
    True
    """
    if measure not in MEASURES:
        raise ValueError(f"measure must be one of {MEASURES}, got {measure!r}")
    X = as_features(X, "X")
    rows = X[np.unique(np.linspace(0, len(X) - 1, min(max_rows, len(X))).astype(int))]
    if len(rows) <= n_clusters:
        raise ValueError(f"cluster_structure needs more than n_clusters={n_clusters} rows, got {len(rows)}")
    if np.ptp(rows, axis=0).max() == 0:  # every row alike: no structure at all
        return 0.0
    rows = standardise(rows)  # its global 1 / sqrt(columns) changes neither K-means nor the silhouette
    score = _kmeans_silhouette(rows, n_clusters, random_state)
    if measure == "silhouette":
        return score
    reference = np.random.default_rng(random_state).multivariate_normal(
        np.zeros(rows.shape[1]), np.cov(rows, rowvar=False), size=len(rows), method="eigh")
    return score - _kmeans_silhouette(reference, n_clusters, random_state)


def _kmeans_silhouette(rows: np.ndarray, n_clusters: int, random_state: int) -> float:
    labels = fit_kmeans(rows, n_clusters, random_state)
    if len(np.unique(labels)) < 2:  # too few distinct rows for two groups
        return 0.0
    return float(silhouette_score(rows, labels))
