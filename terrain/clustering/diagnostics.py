"""Why pseudo labels are what they are: measurements logged with every run.

* ``sequence_ceiling_nmi``: the best NMI any merge of the audio sequences can reach (each sequence labelled by its
  majority class). A low ceiling means the errors come from sequence proposal, not from the merge (eq. 3).
* ``visual_share``: the share of sequence pairs whose eq. 3 distance is the visual one. Near 0 or 1, feature
  switching has degenerated into one modality.
"""

from __future__ import annotations

import numpy as np

from terrain.clustering._validation import as_labels
from terrain.clustering.metrics import nmi


def sequence_ceiling_nmi(labels_true, sequence_ids) -> float:
    """NMI (x100) of giving every frame its sequence's majority ground-truth class.

    >>> sequence_ceiling_nmi([0, 1, 0, 1], [0, 0, 1, 1])  # each sequence mixes both classes equally
    0.0
    >>> sequence_ceiling_nmi([0, 0, 1, 1], [0, 0, 1, 2])  # pure sequences: a merge can be perfect
    100.0
    """
    t, s = as_labels(labels_true, "labels_true"), as_labels(sequence_ids, "sequence_ids")
    if len(t) != len(s):
        raise ValueError(f"labels_true and sequence_ids differ in length: {len(t)} vs {len(s)}")
    table = np.zeros((int(s.max()) + 1, int(t.max()) + 1), dtype=np.int64)
    np.add.at(table, (s, t), 1)
    return nmi(t, table.argmax(1)[s])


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
