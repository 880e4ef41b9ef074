"""Agglomerative clustering on a precomputed distance matrix, with an optional automatic cluster count."""

from __future__ import annotations

import numpy as np
from scipy.cluster.hierarchy import cut_tree, fcluster
from scipy.cluster.hierarchy import linkage as linkage_tree
from scipy.spatial.distance import squareform
from sklearn.cluster import AgglomerativeClustering

from terrain.checks import is_finite_number, is_int
from terrain.clustering import quiet

# ward needs Euclidean features, not a precomputed matrix. "frame_average": average linkage in which each item
# counts by its weight (a sequence by its frames), i.e. average linkage over the frames themselves.
LINKAGES = ("average", "complete", "single", "frame_average")


def frame_average_tree(D: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """The linkage tree (scipy's format) of average linkage with weighted items: two clusters' distance is the
    weight-weighted mean of their items' distances, so an item of weight w acts as w copies of itself at
    distance 0 from each other. With unit weights it is scipy's ``method="average"`` (up to the order of tied
    merges, which both break validly).

    Built by the nearest-neighbour chain (weighted average linkage is reducible, so the chain finds the same
    merges as the greedy order in O(n^2) distance updates), then sorted by height as scipy does.

    >>> D = np.array([[0, 1, 4.], [1, 0, 2], [4, 2, 0]])
    >>> frame_average_tree(D, np.array([1.0, 1.0, 1.0]))[1].tolist()  # item 2 joins {0, 1} at (4 + 2) / 2
    [2.0, 3.0, 3.0, 3.0]
    >>> frame_average_tree(D, np.array([1.0, 3.0, 1.0]))[1].tolist()  # item 1 counts thrice: (4 + 3 x 2) / 4
    [2.0, 3.0, 2.5, 3.0]
    """
    n = len(D)
    weights = np.asarray(weights, dtype=np.float64)
    if weights.shape != (n,) or not np.isfinite(weights).all() or (weights <= 0).any():
        raise ValueError(f"weights must be {n} finite, positive numbers (one per item), got shape {weights.shape}")
    work = np.array(D, dtype=np.float64)
    np.fill_diagonal(work, np.inf)
    size = weights.copy()
    active = np.ones(n, dtype=bool)
    merges: list[tuple[int, int, float]] = []  # (slot, slot, height): a cluster lives in its first item's slot
    chain: list[int] = []
    while len(merges) < n - 1:
        if not chain:
            chain.append(int(np.flatnonzero(active)[0]))
        while True:
            a = chain[-1]
            b = int(np.argmin(work[a]))
            if len(chain) > 1 and work[a, chain[-2]] <= work[a, b]:
                b = chain[-2]  # ties go back along the chain, so that it ends
            if len(chain) > 1 and b == chain[-2]:
                break
            chain.append(b)
        a, b = chain.pop(), chain.pop()
        a, b = min(a, b), max(a, b)
        merges.append((a, b, float(work[a, b])))
        joined = (size[a] * work[a] + size[b] * work[b]) / (size[a] + size[b])
        work[a], work[:, a] = joined, joined
        work[b], work[:, b] = np.inf, np.inf
        work[a, a] = np.inf
        size[a] += size[b]
        active[b] = False
    # scipy's order and numbering: merges by height, each new cluster numbered n, n + 1, ...
    parent = np.arange(n)

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    node = np.arange(n)  # the tree's id of the cluster each root stands for
    count = np.ones(n)
    tree = np.empty((n - 1, 4))
    for step, (a, b, height) in enumerate(sorted(merges, key=lambda m: m[2])):
        ra, rb = root(a), root(b)
        x, y = sorted((node[ra], node[rb]))
        tree[step] = (x, y, height, count[ra] + count[rb])
        parent[rb] = ra
        node[ra], count[ra] = n + step, count[ra] + count[rb]
    return tree


def _tree(D: np.ndarray, linkage: str, weights: np.ndarray) -> np.ndarray:
    if linkage == "frame_average":
        return frame_average_tree(D, weights)
    return linkage_tree(squareform(D, checks=False), method=linkage)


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


def agglomerate(D, n_clusters: int | str, linkage: str = "average", weights=None, max_clusters: int = 10,
                min_cluster_share: float = 0.0) -> np.ndarray:
    """Cluster labels 0..K-1 for the items of a symmetric distance matrix.

    ``n_clusters="auto"``: K in 2..max_clusters maximising the silhouette of the items weighted by ``weights``
    (frame counts). Silhouette needs no distribution model and works on any dissimilarity, which the min() of
    eq. 3 is (it is not a metric).

    ``min_cluster_share`` > 0: no cluster may hold less than that share of the total weight. The tree is cut
    finer (K, K+1, ... clusters) until K clusters reach the share; those K are the clusters, and every item of
    the lighter ones joins the kept cluster it is closest to on average. An outlier far from everything (a
    stop, a stretch of chatter) is merged last by any linkage, so cutting at K would give it a cluster of its
    own. See :func:`share_bounded_labels`.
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
    if not is_finite_number(min_cluster_share) or not 0.0 <= min_cluster_share < 1.0:
        raise ValueError(f"min_cluster_share must be in [0, 1), got {min_cluster_share!r}")
    if n == 1:
        return np.zeros(1, dtype=np.int64)
    if n_clusters == "auto":  # with a share bound, only the K for which it can hold
        best, best_score = None, -np.inf
        for k in range(2, min(max_clusters, n - 1) + 1):
            labels = share_bounded_labels(D, k, linkage, weights, min_cluster_share) if min_cluster_share > 0 \
                else _fit(D, k, linkage, weights)
            score = weighted_silhouette(D, labels, weights) if labels is not None else -np.inf
            if score > best_score:
                best, best_score = labels, score
        if best is None and min_cluster_share > 0 and n > 2:
            quiet.warn(f"min_cluster_share={min_cluster_share}: no K in 2..{max_clusters} gives clusters that "
                       "heavy; one cluster", stacklevel=2)
        return best if best is not None else np.zeros(n, dtype=np.int64)
    if not is_int(n_clusters) or n_clusters < 1:
        raise ValueError(f"n_clusters must be a positive int or 'auto', got {n_clusters!r}")
    k = min(int(n_clusters), n)
    if min_cluster_share == 0 or k == 1:
        return _fit(D, k, linkage, weights)
    labels = share_bounded_labels(D, k, linkage, weights, min_cluster_share)
    if labels is None:
        quiet.warn(f"min_cluster_share={min_cluster_share}: no cut of the tree has {k} clusters that heavy "
                   f"({k} x {min_cluster_share} > 1, or a few items outweigh the rest); the plain cut at {k} "
                   "is used and may have lighter clusters", stacklevel=2)
        return _fit(D, k, linkage, weights)
    return labels


def share_bounded_labels(D: np.ndarray, k: int, linkage: str, weights: np.ndarray,
                         min_share: float) -> np.ndarray | None:
    """K clusters from the coarsest cut of the linkage tree at which K clusters each hold >= ``min_share`` of the
    weight, or None if no cut has them (:func:`agglomerate` then warns and cuts at K, or with ``"auto"`` skips
    that K). The K heaviest clusters of that cut are kept, and the items of the others join the kept cluster with
    the least (unweighted) mean distance to them. Clusters are numbered in scipy's tree order, which may differ
    from the unbounded cut's numbering (scikit-learn's); the partitions are what matter. Where merge heights tie,
    scipy's ``maxclust`` cut can have fewer clusters than asked; the search then goes on to finer cuts.

    >>> D = np.array([[0, 1, 9, 9, 20], [1, 0, 9, 9, 20], [9, 9, 0, 1, 15], [9, 9, 1, 0, 15], [20, 20, 15, 15, 0.]])
    >>> agglomerate(D, 2).tolist()  # the far item takes a cluster by itself
    [0, 0, 0, 0, 1]
    >>> share_bounded_labels(D, 2, "average", np.ones(5), 0.3).tolist()
    [0, 0, 1, 1, 1]
    """
    weights = np.asarray(weights, dtype=np.float64)
    if k * min_share > 1:
        return None
    tree = _tree(D, linkage, weights)
    heavy = min_share * weights.sum() * (1 - 1e-9)  # a cluster of exactly the share counts (float rounding)
    for cut in range(k, len(D) + 1):
        labels = fcluster(tree, cut, criterion="maxclust") - 1
        mass = np.bincount(labels, weights=weights)
        if (mass >= heavy).sum() >= k:
            break
    else:  # a few items outweigh the rest
        return None
    kept = np.sort(np.argsort(-mass, kind="stable")[:k])
    mean_distance = np.stack([D[:, labels == c].mean(1) for c in kept], axis=1)
    out = np.searchsorted(kept, labels)
    light = ~np.isin(labels, kept)
    out[light] = mean_distance[light].argmin(1)
    return out.astype(np.int64)


def _fit(D: np.ndarray, k: int, linkage: str, weights: np.ndarray) -> np.ndarray:
    if k == 1:
        return np.zeros(len(D), dtype=np.int64)
    if linkage == "frame_average":  # scikit-learn has no weighted items: the tree after n - k merges (with tied
        # heights, fcluster's maxclust cut can leave fewer than k)
        return cut_tree(frame_average_tree(D, weights), n_clusters=k).ravel().astype(np.int64)
    model = AgglomerativeClustering(n_clusters=k, metric="precomputed", linkage=linkage)
    return model.fit_predict(D).astype(np.int64)


def join_nearest(distance, rows: np.ndarray, anchor_labels: np.ndarray, block: int = 256) -> np.ndarray:
    """Labels for ``rows`` outside an agglomerative step: each joins the cluster whose members (the anchors,
    labelled ``anchor_labels``) it is closest to on average. ``distance(rows)`` gives the (len(rows), n_anchors)
    block; blocks of ``block`` rows keep memory at O(block x anchors) (and in cache: at 100k frames this join is
    a large part of a fit's time, docs/BENCHMARKS.md)."""
    ks, which = np.unique(anchor_labels, return_inverse=True)
    mean_of = np.zeros((len(anchor_labels), len(ks)))  # (anchors, clusters): block @ mean_of = mean per cluster
    mean_of[np.arange(len(anchor_labels)), which] = 1.0
    mean_of /= mean_of.sum(axis=0)
    out = np.empty(len(rows), dtype=np.int64)
    for start in range(0, len(rows), block):
        out[start:start + block] = ks[(distance(rows[start:start + block]) @ mean_of).argmin(1)]
    return out
