"""Distances between sequences: feature switching (eq. 3) and the concatenation it replaces."""

from __future__ import annotations

import numpy as np
from scipy.spatial.distance import cdist

from terrain.clustering._validation import as_features

SCALES = ("none", "median")


def pairwise_distances(X, scale: str = "none") -> np.ndarray:
    """Euclidean distance matrix; ``scale="median"`` divides by the median off-diagonal distance, which puts two
    latent spaces on one footing before eq. 3 takes their minimum."""
    X = as_features(X)
    D = cdist(X, X)
    if scale == "median":
        off = D[~np.eye(len(D), dtype=bool)]
        med = np.median(off) if off.size else 0.0
        D = D / med if med > 0 else D
    elif scale != "none":
        raise ValueError(f"scale must be one of {SCALES}, got {scale!r}")
    return D


def switching_distance(za, zv, scale: str = "none") -> np.ndarray:
    """d(Si, Sj) = min(||za_i - za_j||, ||zv_i - zv_j||): two sequences are close if either modality says so.

    >>> switching_distance([[0.0], [1.0], [10.0]], [[0.0], [5.0], [2.0]]).tolist()
    [[0.0, 1.0, 2.0], [1.0, 0.0, 3.0], [2.0, 3.0, 0.0]]
    """
    za, zv = as_features(za, "za"), as_features(zv, "zv")
    if len(za) != len(zv):
        raise ValueError(f"za and zv must have one row per sequence each, got {len(za)} and {len(zv)}")
    return np.minimum(pairwise_distances(za, scale), pairwise_distances(zv, scale))


def concat_distance(za, zv, scale: str = "none") -> np.ndarray:
    """The paper's "w/o feature switching": one Euclidean distance over [za, zv]."""
    za, zv = as_features(za, "za"), as_features(zv, "zv")
    if len(za) != len(zv):
        raise ValueError(f"za and zv must have one row per sequence each, got {len(za)} and {len(zv)}")
    if scale == "none":
        return pairwise_distances(np.hstack([za, zv]))
    # with scaling, combine the scaled per-modality distances the way a concatenation would
    return np.sqrt(pairwise_distances(za, scale) ** 2 + pairwise_distances(zv, scale) ** 2)
