"""Evaluation of pseudo labels: NMI (x100, as the paper's tables) and the Hungarian map cluster -> class.

The classifier's test scores (accuracy, precision / recall / F1, confusion) are torchmetrics' in
TerrainClassifier.test_step: this package stays torch-free.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment
from sklearn.metrics import normalized_mutual_info_score

from terrain.clustering._validation import as_labels


def nmi(labels_true, labels_pred) -> float:
    """Normalised mutual information x 100 (arithmetic normalisation, scikit-learn's default).

    >>> nmi([0, 0, 1, 1], [5, 5, 3, 3]), nmi([0, 0, 1, 1], [0, 1, 0, 1])
    (100.0, 0.0)
    """
    t, p = as_labels(labels_true, "labels_true"), as_labels(labels_pred, "labels_pred")
    if len(t) != len(p):
        raise ValueError(f"labels_true and labels_pred differ in length: {len(t)} vs {len(p)}")
    return 100.0 * float(normalized_mutual_info_score(t, p))


class HungarianMap:
    """Cluster id -> class index, fitted on the train split's ground truth only.

    One-to-one by the Hungarian algorithm on the contingency table; when there are more clusters than classes, the
    clusters left over take their majority class (so no frame is left unnamed). ``majority_`` is the many-to-one
    map (every cluster to its own majority class), a diagnostic only: the test accuracy under it, beside the one
    under ``mapping_``, tells a loss from two terrains joined or one split (the names) from one of generalisation.
    """

    def fit(self, labels_true, labels_pred, n_classes: int | None = None) -> "HungarianMap":
        t, p = as_labels(labels_true, "labels_true"), as_labels(labels_pred, "labels_pred")
        if len(t) != len(p):
            raise ValueError(f"labels_true and labels_pred differ in length: {len(t)} vs {len(p)}")
        n_classes = n_classes or int(t.max()) + 1
        n_clusters = int(p.max()) + 1
        table = np.zeros((n_clusters, n_classes), dtype=np.int64)
        np.add.at(table, (p, t), 1)
        rows, cols = linear_sum_assignment(-table)
        majority = table.argmax(axis=1).astype(np.int64)
        mapping = majority.copy()
        mapping[rows] = cols
        self.mapping_ = mapping.astype(np.int64)
        self.majority_ = majority
        self.table_ = table
        return self

    def transform(self, labels_pred) -> np.ndarray:
        p = as_labels(labels_pred, "labels_pred")
        if p.max() >= len(self.mapping_):
            raise ValueError(f"cluster id {int(p.max())} was not seen when the map was fitted")
        return self.mapping_[p]
