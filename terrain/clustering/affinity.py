"""Distances between sequences: feature switching (eq. 3) and the concatenation it replaces."""

from __future__ import annotations

import numpy as np
from scipy.spatial.distance import cdist
from scipy.stats import rankdata

from terrain.clustering._validation import as_features

# How two latent spaces are put on one footing before eq. 3 takes the minimum of their distances:
#   none    raw Euclidean distances (the paper's literal eq. 3)
#   median  each matrix divided by its median off-diagonal distance
#   rank    each off-diagonal distance replaced by its rank among them, in (0, 1]
#   zscore  (applied to the latents by FeatureSwitchingClustering) every latent dimension standardised over the
#           frames and divided by sqrt(dimensions): unit expected squared distance per modality
SCALES = ("none", "median", "rank", "zscore")
MATRIX_SCALES = ("none", "median", "rank")
RANK_BINS = 2 ** 16  # of the table that ranks non-reference distances (DistanceScale): 512 KB, in cache


def pairwise_distances(X, scale: str = "none") -> np.ndarray:
    """Euclidean distance matrix of the rows of X, scaled as ``scale`` says (one of MATRIX_SCALES)."""
    X = as_features(X)
    D = cdist(X, X)
    if scale not in MATRIX_SCALES:
        raise ValueError(f"scale must be one of {MATRIX_SCALES} for a distance matrix, got {scale!r}")
    off = ~np.eye(len(D), dtype=bool)
    if scale == "median":
        med = np.median(D[off]) if off.any() else 0.0
        D = D / med if med > 0 else D
    elif scale == "rank" and off.any():
        D = D.copy()
        D[off] = rankdata(D[off]) / off.sum()
    return D


def standardise(X) -> np.ndarray:
    """Every column to zero mean and unit variance over the rows, divided by sqrt(columns) (``scale="zscore"``).

    >>> round(float((standardise([[0.0, 10.0], [2.0, 30.0]]) ** 2).sum(1).mean()), 6)  # squared norm per row
    1.0
    """
    X = as_features(X)
    return (X - X.mean(0)) / (X.std(0) + 1e-12) / np.sqrt(X.shape[1])


def combine_distances(da: np.ndarray, dv: np.ndarray, *, switching: bool) -> np.ndarray:
    """Two modalities' (scaled) distances as one: eq. 3's minimum, or without switching sqrt(da^2 + dv^2), which
    for unscaled distances is the Euclidean distance over the concatenation [za, zv]."""
    return np.minimum(da, dv) if switching else np.sqrt(da ** 2 + dv ** 2)


def switching_distance(za, zv, scale: str = "none") -> np.ndarray:
    """d(Si, Sj) = min(||za_i - za_j||, ||zv_i - zv_j||): two sequences are close if either modality says so.

    >>> switching_distance([[0.0], [1.0], [10.0]], [[0.0], [5.0], [2.0]]).tolist()
    [[0.0, 1.0, 2.0], [1.0, 0.0, 3.0], [2.0, 3.0, 0.0]]
    """
    return combine_distances(*_modality_distances(za, zv, scale), switching=True)


def concat_distance(za, zv, scale: str = "none") -> np.ndarray:
    """The paper's "w/o feature switching": one Euclidean distance over [za, zv] (with ``scale``, over the two
    modalities' scaled distances, combined as a concatenation would combine them)."""
    return combine_distances(*_modality_distances(za, zv, scale), switching=False)


def _modality_distances(za, zv, scale: str) -> tuple[np.ndarray, np.ndarray]:
    za, zv = as_features(za, "za"), as_features(zv, "zv")
    if len(za) != len(zv):
        raise ValueError(f"za and zv must have one row per sequence each, got {len(za)} and {len(zv)}")
    return pairwise_distances(za, scale), pairwise_distances(zv, scale)


class DistanceScale:
    """The map from raw Euclidean distances to ``scale``d ones (one of MATRIX_SCALES), fitted on the pairwise
    distances of a reference set of rows, so that distances from any row to that set are scaled as the set's own
    matrix is by :func:`pairwise_distances` (ranks with rankdata's average for ties).

    Ranks of the set's own matrix (``same_rows``), and all ranks where the set has at most RANK_BINS distances,
    are exact. Beyond that, other distances (the join's blocks) are ranked by a table of the exact ranks at
    RANK_BINS + 1 evenly spaced distances from the reference's smallest to its largest, linearly interpolated:
    never further from the exact rank than ``rank_error_`` (the largest rank step between neighbouring table
    entries, 0 where exact: ~1e-4 on bench/clustering_scale.py's latents; far outliers in the reference loosen
    it). A search of millions of reference distances per query made rank scaling the clustering stage's cost at
    100k frames (docs/BENCHMARKS.md).

    >>> ref = np.array([[0.0], [1.0], [3.0]])
    >>> scale = DistanceScale("median").fit(ref)
    >>> scale.transform(cdist(ref, ref)).tolist() == pairwise_distances(ref, "median").tolist()
    True
    """

    def __init__(self, scale: str = "none"):
        if scale not in MATRIX_SCALES:
            raise ValueError(f"scale must be one of {MATRIX_SCALES} for a distance matrix, got {scale!r}")
        self.scale = scale

    def fit(self, X) -> "DistanceScale":
        X = as_features(X)
        D = cdist(X, X)
        off = D[~np.eye(len(D), dtype=bool)]
        self.median_ = float(np.median(off)) if off.size else 0.0
        self.sorted_ = np.sort(off) if self.scale == "rank" else None
        self.rank_error_, self.table_ranks_ = 0.0, None
        if self.scale == "rank" and off.size > RANK_BINS and self.sorted_[-1] > self.sorted_[0]:
            self.table_start_, self.table_stop_ = float(self.sorted_[0]), float(self.sorted_[-1])
            self.table_step_ = (self.table_stop_ - self.table_start_) / RANK_BINS
            self.table_ranks_ = self._exact_ranks(np.linspace(self.table_start_, self.table_stop_, RANK_BINS + 1))
            self.rank_error_ = float(np.diff(self.table_ranks_).max())  # the exact rank is monotone in between
        return self

    def _table_ranks(self, D: np.ndarray) -> np.ndarray:
        t = (D - self.table_start_) / self.table_step_
        i = np.clip(np.floor(t), 0, RANK_BINS - 1).astype(np.int64)
        t -= i  # the position within bin i
        lower = self.table_ranks_[i]
        ranks = lower + t * (self.table_ranks_[i + 1] - lower)
        n = len(self.sorted_)  # beyond the reference's range: the exact ranks of such values
        ranks[D < self.table_start_] = 0.5 / n
        ranks[D > self.table_stop_] = (2 * n + 1) / 2.0 / n
        return ranks

    def _exact_ranks(self, sorted_queries: np.ndarray) -> np.ndarray:
        left = np.searchsorted(self.sorted_, sorted_queries, side="left")
        right = np.searchsorted(self.sorted_, sorted_queries, side="right")
        return (left + 1 + right) / 2.0 / len(self.sorted_)

    def transform(self, D: np.ndarray, same_rows: bool = False) -> np.ndarray:
        """``same_rows``: D is the reference set's own matrix, whose diagonal stays 0 (as pairwise_distances)."""
        if self.scale == "median":
            return D / self.median_ if self.median_ > 0 else D
        if self.scale == "rank" and len(self.sorted_):
            D = np.asarray(D, dtype=np.float64)
            if not same_rows and self.table_ranks_ is not None:
                return self._table_ranks(D)
            # the queries searched in sorted order: each search starts where the last ended, in cache
            flat = D.ravel()
            order = np.argsort(flat)  # ties share one rank: their order does not matter
            ranks = np.empty_like(flat)
            ranks[order] = self._exact_ranks(flat[order])
            ranks = ranks.reshape(D.shape)
            if same_rows:
                np.fill_diagonal(ranks, 0.0)
            return ranks
        return D
