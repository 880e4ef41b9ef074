"""Input checks shared by the clustering steps (scikit-learn style: fail early, say what is wrong)."""

from __future__ import annotations

import numpy as np

from terrain.checks import is_int


def as_features(X, name: str = "X", n_rows: int | None = None) -> np.ndarray:
    X = np.asarray(X, dtype=np.float64)
    if X.ndim != 2 or X.shape[0] == 0 or X.shape[1] == 0:
        raise ValueError(f"{name} must be a non-empty 2-D array (n_samples, n_features), got shape {X.shape}")
    if not np.isfinite(X).all():
        raise ValueError(f"{name} contains NaN or Inf")
    if n_rows is not None and X.shape[0] != n_rows:
        raise ValueError(f"{name} has {X.shape[0]} rows, expected {n_rows} (one per frame)")
    return X


def as_labels(labels, name: str = "labels") -> np.ndarray:
    labels = np.asarray(labels)
    if labels.ndim != 1 or labels.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D array, got shape {labels.shape}")
    if not np.issubdtype(labels.dtype, np.integer):
        raise ValueError(f"{name} must be integers, got {labels.dtype}")
    return labels


def _is_positive_int(value) -> bool:
    return is_int(value) and value >= 1


def check_positive_int(value, name: str) -> None:
    if not _is_positive_int(value):
        raise ValueError(f"{name} must be a positive int, got {value!r}")


def check_positive_int_or_none(value, name: str) -> None:
    if value is not None and not _is_positive_int(value):
        raise ValueError(f"{name} must be a positive int or None, got {value!r}")
