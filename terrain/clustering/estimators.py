"""The clusterers the pipeline configures: scikit-learn-like (parameters in __init__, fit -> labels_).

``fit`` takes a mapping of per-frame latent features, ``{"audio": (N, da), "visual": (N, dv)}``, in time order.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from terrain.clustering._validation import as_features
from terrain.clustering.affinity import SCALES, concat_distance, switching_distance
from terrain.clustering.agglomerative import LINKAGES, agglomerate
from terrain.clustering.mixture import fit_gmm, fit_kmeans
from terrain.clustering.sequences import merge_short_sequences, sequence_ids, sequence_means

MODALITIES = ("audio", "visual")


def _check_n_clusters(n_clusters) -> None:
    if n_clusters != "auto" and not (isinstance(n_clusters, (int, np.integer)) and n_clusters >= 1):
        raise ValueError(f"n_clusters must be a positive int or 'auto', got {n_clusters!r}")


def _features(features: Mapping[str, np.ndarray], modalities: Sequence[str]) -> list[np.ndarray]:
    missing = [m for m in modalities if m not in features]
    if missing:
        raise ValueError(f"features lack modalities {missing}; got {sorted(features)}")
    arrays = [as_features(features[m], f"features[{m!r}]") for m in modalities]
    if len({len(a) for a in arrays}) != 1:
        raise ValueError(f"modalities have different frame counts: {[len(a) for a in arrays]}")
    return arrays


class FeatureSwitchingClustering:
    """The paper's method: EM on z_audio per frame, sequences = runs of equal label (eq. 1), sequence means of
    z_audio and z_visual (eq. 2), affinity min(audio, visual) distance (eq. 3), agglomerative clustering, and the
    sequence labels given back to the frames.

    switching=False is the paper's "w/o feature switching" (Euclidean distance on [za, zv]).
    scale="median" (not in the paper) normalises each modality's distances by their median before combining.
    min_sequence_frames > 1 (not in the paper) merges EM flicker shorter than that into its neighbours.
    anchor_frames > 0 (not in the paper): only sequences of at least that many frames enter the agglomerative
    step; shorter ones (stops, chatter, flicker) then join the cluster they are closest to on average, so that an
    outlier sequence cannot take a cluster of its own.
    """

    modalities = ("audio", "visual")

    def __init__(self, n_clusters: int | str = 4, n_sequence_components: int | str | None = None,
                 covariance_type: str = "full", linkage: str = "average", switching: bool = True, scale: str = "none",
                 min_sequence_frames: int = 1, anchor_frames: int = 0, max_clusters: int = 10,
                 random_state: int = 0):
        _check_n_clusters(n_clusters)
        if n_sequence_components is not None:
            _check_n_clusters(n_sequence_components)
        if linkage not in LINKAGES:
            raise ValueError(f"linkage must be one of {LINKAGES}, got {linkage!r}")
        if scale not in SCALES:
            raise ValueError(f"scale must be one of {SCALES}, got {scale!r}")
        self.n_clusters, self.n_sequence_components = n_clusters, n_sequence_components
        self.covariance_type, self.linkage, self.switching, self.scale = covariance_type, linkage, switching, scale
        self.min_sequence_frames, self.max_clusters, self.random_state = min_sequence_frames, max_clusters, random_state
        self.anchor_frames = anchor_frames

    def fit(self, features: Mapping[str, np.ndarray]) -> "FeatureSwitchingClustering":
        za, zv = _features(features, self.modalities)
        components = self.n_sequence_components or self.n_clusters
        self.audio_labels_ = fit_gmm(za, components, self.covariance_type, self.random_state, self.max_clusters)
        smoothed = merge_short_sequences(self.audio_labels_, self.min_sequence_frames)
        self.sequence_ids_ = sequence_ids(smoothed)
        ma, mv = sequence_means(za, self.sequence_ids_), sequence_means(zv, self.sequence_ids_)
        D = switching_distance(ma, mv, self.scale) if self.switching else concat_distance(ma, mv, self.scale)
        counts = np.bincount(self.sequence_ids_)
        anchors = counts >= self.anchor_frames
        if anchors.sum() < 2:  # too few long sequences: every sequence is an anchor
            anchors[:] = True
        labels = np.empty(len(counts), dtype=np.int64)
        labels[anchors] = agglomerate(D[np.ix_(anchors, anchors)], self.n_clusters, self.linkage, counts[anchors],
                                      self.max_clusters)
        if (~anchors).any():
            ks = np.unique(labels[anchors])
            to_clusters = np.stack([D[np.ix_(~anchors, anchors & (labels == k))].mean(1) for k in ks], axis=1)
            labels[~anchors] = ks[to_clusters.argmin(1)]
        self.sequence_labels_ = labels
        self.labels_ = self.sequence_labels_[self.sequence_ids_]
        self.n_sequences_ = len(counts)
        self.n_clusters_ = int(self.labels_.max()) + 1
        return self

    def fit_predict(self, features: Mapping[str, np.ndarray]) -> np.ndarray:
        return self.fit(features).labels_


class FrameClustering:
    """Baselines: EM or K-means on each frame's latent features, of one modality or both concatenated."""

    METHODS = ("em", "kmeans")

    def __init__(self, method: str = "em", modalities: Sequence[str] = ("audio",), n_clusters: int | str = 4,
                 covariance_type: str = "full", max_clusters: int = 10, random_state: int = 0):
        if method not in self.METHODS:
            raise ValueError(f"method must be one of {self.METHODS}, got {method!r}")
        unknown = set(modalities) - set(MODALITIES)
        if not modalities or unknown:
            raise ValueError(f"modalities must be a non-empty subset of {MODALITIES}, got {list(modalities)}")
        _check_n_clusters(n_clusters)
        self.method, self.modalities, self.n_clusters = method, tuple(modalities), n_clusters
        self.covariance_type, self.max_clusters, self.random_state = covariance_type, max_clusters, random_state

    def fit(self, features: Mapping[str, np.ndarray]) -> "FrameClustering":
        X = np.hstack(_features(features, self.modalities))
        if self.method == "em":
            self.labels_ = fit_gmm(X, self.n_clusters, self.covariance_type, self.random_state, self.max_clusters)
        else:
            self.labels_ = fit_kmeans(X, self.n_clusters, self.random_state, self.max_clusters)
        self.labels_ = np.unique(self.labels_, return_inverse=True)[1].astype(np.int64)  # ids 0..K-1, no gaps
        self.n_clusters_ = int(self.labels_.max()) + 1
        return self

    def fit_predict(self, features: Mapping[str, np.ndarray]) -> np.ndarray:
        return self.fit(features).labels_


class PosteriorArgmax:
    """Labels from a model's own cluster posteriors (VaDE): argmax over ``features[key]`` (N, K)."""

    def __init__(self, key: str = "vade_posterior", n_clusters: int | str | None = None, random_state: int = 0):
        self.key = key
        self.modalities = (key,)
        self.n_clusters, self.random_state = n_clusters, random_state  # set by the model; kept for a uniform API

    def fit(self, features: Mapping[str, np.ndarray]) -> "PosteriorArgmax":
        (posterior,) = _features(features, self.modalities)
        self.labels_ = np.unique(posterior.argmax(1), return_inverse=True)[1].astype(np.int64)
        self.n_clusters_ = int(self.labels_.max()) + 1
        return self

    def fit_predict(self, features: Mapping[str, np.ndarray]) -> np.ndarray:
        return self.fit(features).labels_
