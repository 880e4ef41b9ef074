"""Sequences (the paper's eq. 1 and 2): maximal runs of equal per-frame audio labels, and their mean features."""

from __future__ import annotations

import numpy as np

from terrain.clustering._validation import as_features, as_labels


def sequence_ids(frame_labels, recording_ids=None) -> np.ndarray:
    """Sequence index of every frame: a new sequence starts wherever the label changes (eq. 1), and where a new
    recording (drive) starts: no sequence runs across two drives.

    >>> sequence_ids([2, 2, 0, 0, 0, 2]).tolist()
    [0, 0, 1, 1, 1, 2]
    >>> sequence_ids([2, 2, 2, 2], recording_ids=[0, 0, 1, 1]).tolist()
    [0, 0, 1, 1]
    """
    labels = as_labels(frame_labels, "frame_labels")
    change = labels[1:] != labels[:-1]
    if recording_ids is not None:
        recordings = as_labels(recording_ids, "recording_ids")
        if len(recordings) != len(labels):
            raise ValueError(f"recording_ids has {len(recordings)} entries for {len(labels)} frames")
        change |= recordings[1:] != recordings[:-1]
    return np.concatenate([[0], np.cumsum(change)]).astype(np.int64)


def recording_blocks(recording_ids, n_frames: int) -> list[slice]:
    """The frames of each recording as contiguous slices (one slice when ``recording_ids`` is None).

    >>> recording_blocks([0, 0, 1], 3)
    [slice(0, 2, None), slice(2, 3, None)]
    """
    if recording_ids is None:
        return [slice(0, n_frames)]
    ids = as_labels(recording_ids, "recording_ids")
    starts = np.flatnonzero(np.r_[True, ids[1:] != ids[:-1]])
    return [slice(int(a), int(b)) for a, b in zip(starts, np.r_[starts[1:], len(ids)])]


def sequence_bounds(frame_labels) -> np.ndarray:
    """(n_sequences, 2) array of [start, end) frame indices.

    >>> sequence_bounds([2, 2, 0, 0, 0, 2]).tolist()
    [[0, 2], [2, 5], [5, 6]]
    """
    ids = sequence_ids(frame_labels)
    starts = np.flatnonzero(np.r_[True, ids[1:] != ids[:-1]])
    return np.stack([starts, np.r_[starts[1:], len(ids)]], axis=1)


def sequence_means(X, ids) -> np.ndarray:
    """Mean feature of each sequence (eq. 2): row s is the mean of X over the frames with ids == s.

    >>> sequence_means([[0.0], [2.0], [10.0]], [0, 0, 1]).tolist()
    [[1.0], [10.0]]
    """
    ids = as_labels(ids, "ids")
    X = as_features(X, n_rows=len(ids))
    n = int(ids.max()) + 1
    counts = np.bincount(ids, minlength=n).astype(np.float64)
    if (counts == 0).any():
        raise ValueError("sequence ids must be 0..n-1 with no gaps")
    sums = np.zeros((n, X.shape[1]))
    np.add.at(sums, ids, X)
    return sums / counts[:, None]


def merge_short_sequences(frame_labels, min_frames: int) -> np.ndarray:
    """Relabel runs shorter than ``min_frames`` with the label of the longer neighbouring run (flicker filter).

    >>> merge_short_sequences([0, 0, 0, 1, 2, 2], 2).tolist()
    [0, 0, 0, 0, 2, 2]
    """
    labels = as_labels(frame_labels, "frame_labels").copy()
    if min_frames <= 1:
        return labels
    while True:
        bounds = sequence_bounds(labels)
        lengths = bounds[:, 1] - bounds[:, 0]
        short = np.flatnonzero(lengths < min_frames)
        if len(short) == 0 or len(bounds) == 1:
            return labels
        s = short[np.argmin(lengths[short])]
        left = lengths[s - 1] if s > 0 else -1
        right = lengths[s + 1] if s + 1 < len(bounds) else -1
        donor = s - 1 if left >= right else s + 1
        labels[bounds[s, 0]:bounds[s, 1]] = labels[bounds[donor, 0]]
