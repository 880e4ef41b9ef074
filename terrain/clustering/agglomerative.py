"""Agglomerative clustering on a precomputed distance matrix, with an optional automatic cluster count."""

from __future__ import annotations

import numpy as np
from sklearn.cluster import AgglomerativeClustering

LINKAGES = ("average", "complete", "single")  # ward needs Euclidean features, not a precomputed matrix


def weighted_silhouette(D: np.ndarray, labels: np.ndarray, weights: np.ndarray) -> float:
    """Silhouette of sequences, with each sequence's frame count as its weight in the cluster means and in the
    average. A cluster of one sequence scores 0 (scikit-learn's convention). With unit weights this is
    scikit-learn's ``silhouette_score(D, labels, metric="precomputed")``.
    """
    labels = np.asarray(labels)
    ks = np.unique(labels)
    if len(ks) < 2:
        return -1.0
    w = np.asarray(weights, dtype=np.float64)
    n = len(D)
    own = np.searchsorted(ks, labels)
    member = own[None, :] == np.arange(len(ks))[:, None]  # (K, n)
    sums = (D * w[None, :]) @ member.T.astype(np.float64)  # (n, K): weighted distance sums to each cluster
    size = member @ w  # (K,)
    own_sum = sums[np.arange(n), own]  # the item's own zero self-distance adds nothing
    own_size = size[own] - w
    a = np.where(own_size > 0, own_sum / np.maximum(own_size, 1e-12), 0.0)
    other = sums / size[None, :]
    other[np.arange(n), own] = np.inf
    b = other.min(1)
    s = np.where(own_size > 0, (b - a) / np.maximum(np.maximum(a, b), 1e-12), 0.0)
    return float((s * w).sum() / w.sum())


def agglomerate(D, n_clusters: int | str, linkage: str = "average", weights=None, max_clusters: int = 10) -> np.ndarray:
    """Cluster labels 0..K-1 for the items of a symmetric distance matrix.

    ``n_clusters="auto"``: K in 2..max_clusters maximising the silhouette of the items weighted by ``weights``
    (frame counts). Silhouette needs no distribution model and works on any dissimilarity, which the min() of
    eq. 3 is (it is not a metric).
    """
    D = np.asarray(D, dtype=np.float64)
    if D.ndim != 2 or D.shape[0] != D.shape[1]:
        raise ValueError(f"D must be a square distance matrix, got shape {D.shape}")
    if not np.isfinite(D).all() or (D < 0).any():
        raise ValueError("D must hold finite, non-negative distances")
    if linkage not in LINKAGES:
        raise ValueError(f"linkage must be one of {LINKAGES}, got {linkage!r}")
    n = len(D)
    weights = np.ones(n) if weights is None else np.asarray(weights, dtype=np.float64)
    if n == 1:
        return np.zeros(1, dtype=np.int64)
    if n_clusters == "auto":
        best, best_score = None, -np.inf
        for k in range(2, min(max_clusters, n - 1) + 1):
            labels = _fit(D, k, linkage)
            score = weighted_silhouette(D, labels, weights)
            if score > best_score:
                best, best_score = labels, score
        return best if best is not None else np.zeros(n, dtype=np.int64)
    if not isinstance(n_clusters, (int, np.integer)) or n_clusters < 1:
        raise ValueError(f"n_clusters must be a positive int or 'auto', got {n_clusters!r}")
    return _fit(D, min(int(n_clusters), n), linkage)


def _fit(D: np.ndarray, k: int, linkage: str) -> np.ndarray:
    if k == 1:
        return np.zeros(len(D), dtype=np.int64)
    model = AgglomerativeClustering(n_clusters=k, metric="precomputed", linkage=linkage)
    return model.fit_predict(D).astype(np.int64)
