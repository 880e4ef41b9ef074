"""How much cluster structure a modality's frames have, measured without labels (not in the paper).

Eq. 3's minimum lets either modality join two sequences. A modality without terrain structure (a vibration channel
that hardly depends on the floor, say) then joins sequences at random, however good the other one is. Its frames
show it: K-means on them finds no well-separated groups. The score is the silhouette of a K-means clustering of
the standardised frames (-1..1; near 0: no groups), fitted and scored on at most ``max_rows`` evenly spread frames
(neighbouring frames at 30 fps are near duplicates; the silhouette is quadratic in the rows).
"""

from __future__ import annotations

import numpy as np
from sklearn.metrics import silhouette_score

from terrain.clustering._validation import as_features
from terrain.clustering.affinity import standardise
from terrain.clustering.mixture import fit_kmeans


def cluster_structure(X: np.ndarray, n_clusters: int, random_state: int = 0, max_rows: int = 3000) -> float:
    """Silhouette of K-means (``n_clusters``) on the per-column standardised rows of X (module docstring).

    >>> rng = np.random.default_rng(0)
    >>> groups = np.repeat(np.eye(3) * 10, 100, axis=0) + rng.normal(size=(300, 3))
    >>> cluster_structure(groups, 3) > 0.7 > cluster_structure(rng.normal(size=(300, 3)), 3)
    True
    """
    X = as_features(X, "X")
    rows = X[np.unique(np.linspace(0, len(X) - 1, min(max_rows, len(X))).astype(int))]
    if len(rows) <= n_clusters:
        raise ValueError(f"cluster_structure needs more than n_clusters={n_clusters} rows, got {len(rows)}")
    if np.ptp(rows, axis=0).max() == 0:  # every row alike: no structure at all
        return 0.0
    rows = standardise(rows)  # its global 1 / sqrt(columns) changes neither K-means nor the silhouette
    labels = fit_kmeans(rows, n_clusters, random_state)
    if len(np.unique(labels)) < 2:  # too few distinct rows for two groups
        return 0.0
    return float(silhouette_score(rows, labels))
