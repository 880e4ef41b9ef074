"""Why pseudo labels are what they are: measurements logged with every run.

* ``sequence_ceiling_nmi``: the best NMI any merge of the audio sequences can reach (each sequence labelled by its
  majority class). A low ceiling means the errors come from sequence proposal, not from the merge (eq. 3).
* ``true_run_merge_nmi`` (terrain.clustering.estimators, as it refits the clusterer): what the merge makes of pure
  sequences (the ground truth's runs). Low, and eq. 3 itself joins or splits terrains, whatever the sequences.
* ``visual_share``: the share of sequence pairs whose eq. 3 distance is the visual one. Near 0 or 1, feature
  switching has degenerated into one modality.
* ``merge_errors``: which pairs of sequences the merge gets wrong (different terrain in one cluster, one terrain in
  two clusters) and which modality's distance decided eq. 3's minimum for them.
"""

from __future__ import annotations

import numpy as np

from terrain.clustering._validation import as_labels
from terrain.clustering.metrics import nmi


def sequence_class_table(labels_true, sequence_ids) -> np.ndarray:
    """(n_sequences, n_classes): the frames of each ground-truth class in each sequence; its argmax over axis 1
    is each sequence's majority class.

    >>> sequence_class_table([0, 1, 1, 0], [0, 0, 0, 1]).tolist()
    [[1, 2], [1, 0]]
    """
    t, s = as_labels(labels_true, "labels_true"), as_labels(sequence_ids, "sequence_ids")
    if len(t) != len(s):
        raise ValueError(f"labels_true and sequence_ids differ in length: {len(t)} vs {len(s)}")
    if t.min() < 0 or s.min() < 0:
        raise ValueError("labels_true and sequence_ids must be non-negative")
    # a row per sequence id: a stray huge id would ask for terabytes (class ids index the scene's class list)
    if s.max() >= len(s):
        raise ValueError(f"sequence_ids go up to {int(s.max())} for {len(s)} frames: they must be below the frame "
                         "count")
    table = np.zeros((int(s.max()) + 1, int(t.max()) + 1), dtype=np.int64)
    np.add.at(table, (s, t), 1)
    return table


def sequence_ceiling_nmi(labels_true, sequence_ids) -> float:
    """NMI (x100) of giving every frame its sequence's majority ground-truth class.

    >>> sequence_ceiling_nmi([0, 1, 0, 1], [0, 0, 1, 1])  # each sequence mixes both classes equally
    0.0
    >>> sequence_ceiling_nmi([0, 0, 1, 1], [0, 0, 1, 2])  # pure sequences: a merge can be perfect
    100.0
    """
    t, s = as_labels(labels_true, "labels_true"), as_labels(sequence_ids, "sequence_ids")
    return nmi(t, sequence_class_table(t, s).argmax(1)[s])


def visual_share(audio_distances: np.ndarray, visual_distances: np.ndarray) -> float:
    """Share of sequence pairs (i < j) where the visual distance is strictly the smaller one, i.e. vision
    decides eq. 3's minimum. NaN for fewer than two sequences.

    >>> visual_share(np.array([[0, 1, 4], [1, 0, 2], [4, 2, 0.]]), np.array([[0, 3, 1], [3, 0, 5], [1, 5, 0.]]))
    0.3333333333333333
    """
    Da, Dv = np.asarray(audio_distances, dtype=np.float64), np.asarray(visual_distances, dtype=np.float64)
    if Da.shape != Dv.shape or Da.ndim != 2 or Da.shape[0] != Da.shape[1]:
        raise ValueError(f"two square distance matrices of one shape needed, got {Da.shape} and {Dv.shape}")
    upper = np.triu_indices(len(Da), k=1)
    if len(upper[0]) == 0:
        return float("nan")
    return float((Dv[upper] < Da[upper]).mean())


def merge_errors(labels_true, sequence_ids, sequence_labels, audio_distances, visual_distances,
                 sequences=None) -> dict[str, float]:
    """The merge's errors on sequence pairs, each pair weighted by frames x frames, every sequence taken as its
    majority ground-truth class:

    * ``wrong_merge_pairs``: share of all pairs that are of different classes yet in one cluster;
    * ``wrong_merge_visual_share``: of those, the share whose eq. 3 minimum is the visual distance (the rest:
      the audio distance is the smaller). Average linkage joins clusters, not pairs, so this says which modality
      called the pair alike, a proxy for which one made the merge;
    * ``wrong_split_pairs`` / ``wrong_split_visual_share``: the same for pairs of one class in two clusters.

    ``sequences`` (default: all): the sequences the distance matrices are between (the estimator's reference
    set: the pairs counted are among them). Shares are NaN where there is no such pair.

    >>> d = np.array([[0, 1, 5], [1, 0, 5], [5, 5, 0.]])
    >>> merge_errors([0, 0, 1, 1, 1, 1], [0, 0, 1, 1, 2, 2], [0, 0, 1], d, d.T * 0.5)["wrong_merge_visual_share"]
    1.0
    """
    table = sequence_class_table(labels_true, sequence_ids)  # checks the lengths and that ids are non-negative
    Da, Dv = np.asarray(audio_distances, dtype=np.float64), np.asarray(visual_distances, dtype=np.float64)
    rows = np.arange(len(Da)) if sequences is None else np.asarray(sequences)
    clusters = np.asarray(sequence_labels)
    if len(clusters) != len(table):
        raise ValueError(f"{len(clusters)} sequence labels for {len(table)} sequences")
    if Da.shape != Dv.shape or Da.shape != (len(rows), len(rows)):
        raise ValueError(f"distance matrices {Da.shape} / {Dv.shape} do not match {len(rows)} sequences")
    if len(np.unique(rows)) != len(rows) or rows.min() < 0 or rows.max() >= len(clusters):
        raise ValueError(f"sequences must be distinct indices into the {len(clusters)} sequences")
    majority, frames = table.argmax(1)[rows], table.sum(1)[rows].astype(np.float64)
    upper = np.triu_indices(len(rows), k=1)
    weight = (frames[:, None] * frames[None, :])[upper]
    same_class = (majority[:, None] == majority[None, :])[upper]
    joined = (clusters[rows][:, None] == clusters[rows][None, :])[upper]
    visual = (Dv < Da)[upper]
    out = {}
    for name, mask in (("wrong_merge", joined & ~same_class), ("wrong_split", ~joined & same_class)):
        w = weight[mask]
        out[f"{name}_pairs"] = float(w.sum() / weight.sum()) if weight.sum() else float("nan")
        out[f"{name}_visual_share"] = float((w * visual[mask]).sum() / w.sum()) if w.sum() else float("nan")
    return out
