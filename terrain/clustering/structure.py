"""How much cluster structure a modality's frames have, measured without labels (not in the paper).

Eq. 3's minimum lets either modality join two sequences. A modality without terrain structure (a vibration channel
that hardly depends on the floor, say) then joins sequences at random, however good the other one is. Its frames
show it: K-means on them finds no well-separated groups. The score starts from the silhouette of a K-means
clustering of the standardised frames (-1..1), fitted and scored on at most ``max_rows`` evenly spread frames
(neighbouring frames at 30 fps are near duplicates; the silhouette is quadratic in the rows).

``measure="agreement"`` is the mean NMI (0..1) between K-means fits from single starts with different seeds
(stability, after Ben-Hur, Elisseeff and Guyon 2002): groups that are there are found from any start; a partition
of frames without groups depends on where it started. Like the silhouette it measures groups, not whether they are
terrain. Measured on development runs against the silhouette by bench/structure_measures.py.

``measure="gain"`` subtracts the silhouette of a Gaussian reference with the frames' own covariance (the same
rows and columns, no groups; after the gap statistic's idea, Tibshirani, Walther and Hastie 2001): K-means finds
some silhouette in any data, more in few columns than in many (0.10-0.26 on the development latents), and the gain
was meant to compare modalities of different widths. It gated the wrong modality on a development scene (its
audio had a gain of 0.08 and alone scores 82 NMI; docs/RESULTS.md, "The gate's measure"), so the shipped
``ours_plus`` compares the silhouette alone, with a floor (terrain.clustering.FeatureSwitchingClustering).
"""

from __future__ import annotations

from itertools import combinations

import numpy as np
from sklearn.cluster import KMeans
from sklearn.metrics import normalized_mutual_info_score, silhouette_score

from terrain.clustering._validation import as_features
from terrain.clustering.affinity import standardise
from terrain.clustering.mixture import fit_kmeans

MEASURES = ("silhouette", "gain", "agreement")
AGREEMENT_STARTS = 8


def cluster_structure(X: np.ndarray, n_clusters: int, random_state: int = 0, max_rows: int = 3000,
                      measure: str = "silhouette") -> float:
    """Cluster structure of the rows of X: the K-means silhouette, its gain over a Gaussian reference, or the
    agreement of K-means fits from different starts.

    >>> rng = np.random.default_rng(0)
    >>> groups = np.repeat(np.eye(3) * 10, 100, axis=0) + rng.normal(size=(300, 3))
    >>> cluster_structure(groups, 3) > 0.7 > cluster_structure(rng.normal(size=(300, 3)), 3)
    True
    >>> cluster_structure(groups, 3, measure="gain") > 0.5
    True
    >>> abs(cluster_structure(rng.normal(size=(300, 3)), 3, measure="gain")) < 0.05  # no groups: ~0
    True
    >>> cluster_structure(groups, 3, measure="agreement") > 0.99 > 0.5 > cluster_structure(
    ...     rng.normal(size=(3000, 16)), 3, measure="agreement")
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
    if measure == "agreement":
        return _restart_agreement(rows, n_clusters, random_state)
    score = _kmeans_silhouette(rows, n_clusters, random_state)
    if measure == "silhouette":
        return score
    reference = np.random.default_rng(random_state).multivariate_normal(
        np.zeros(rows.shape[1]), np.cov(rows, rowvar=False), size=len(rows), method="eigh")
    return score - _kmeans_silhouette(reference, n_clusters, random_state)


def deciders_by_structure(structure: dict[str, float], min_ratio: float, floor: float | None = None) -> str:
    """Which modalities decide eq. 3 given each one's cluster structure: the stronger alone where it has some
    (> 0) and the weaker has under ``min_ratio`` times it and under ``floor`` (None: no floor), else "both".

    >>> deciders_by_structure({"audio": 0.6, "visual": 0.2}, 0.6)
    'audio'
    >>> deciders_by_structure({"audio": 0.6, "visual": 0.3}, 0.6, floor=0.25)  # 0.3 < 0.36, but above the floor
    'both'
    >>> deciders_by_structure({"audio": 0.6, "visual": 0.2}, 0.6, floor=0.25)
    'audio'
    """
    weaker, stronger = sorted(structure, key=structure.get)
    bound = min(np.inf if floor is None else floor, min_ratio * structure[stronger])
    return stronger if 0 < structure[stronger] and structure[weaker] < bound else "both"


def _kmeans_silhouette(rows: np.ndarray, n_clusters: int, random_state: int) -> float:
    labels = fit_kmeans(rows, n_clusters, random_state)
    if len(np.unique(labels)) < 2:  # too few distinct rows for two groups
        return 0.0
    return float(silhouette_score(rows, labels))


def _restart_agreement(rows: np.ndarray, n_clusters: int, random_state: int) -> float:
    fits = [KMeans(n_clusters, n_init=1, random_state=random_state + i).fit_predict(rows)
            for i in range(AGREEMENT_STARTS)]
    return float(np.mean([normalized_mutual_info_score(a, b) for a, b in combinations(fits, 2)]))
