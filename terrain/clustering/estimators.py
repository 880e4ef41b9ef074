"""The clusterers the pipeline configures, as scikit-learn estimators (``get_params`` / ``set_params`` / ``clone``
work; ``fit`` validates; ``fit_predict`` comes from :class:`~sklearn.base.ClusterMixin`).

``X`` is a mapping of per-frame latent features in time order, keyed by *feature key*: ``{"audio": (N, da),
"visual": (N, dv)}`` from the VAEs (with ``"image_stats": (N, 12)``, the frames' colour and texture statistics,
and ``"mfcc": (N, n_mfcc)``, the standardised MFCCs, from terrain.callbacks.encode_split), ``{"vade_posterior":
(N, K)}`` from VaDE. Each estimator names the keys it needs
in ``feature_keys``; the pseudo-label callback skips a baseline whose keys a representation does not produce.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
from scipy.spatial.distance import cdist
from sklearn.base import BaseEstimator, ClusterMixin, clone
from sklearn.utils.validation import check_is_fitted

from terrain.checks import is_finite_number, is_int
from terrain.clustering._validation import as_features, as_labels, check_positive_int_or_none
from terrain.clustering.affinity import SCALES, DistanceScale, combine_distances, standardise
from terrain.clustering.agglomerative import LINKAGES, agglomerate, join_nearest
from terrain.clustering.diagnostics import visual_share
from terrain.clustering.lag import (LagEstimate, agreement_curve, estimate_lag, kmeans_labels, longest_lag,
                                    shift_earlier, warn_at_search_bound, warn_short_drives)
from terrain.clustering.structure import MEASURES as STRUCTURE_MEASURES, cluster_structure, deciders_by_structure
from terrain.clustering.metrics import nmi
from terrain.clustering.mixture import fit_gmm, fit_kmeans
from terrain.clustering import quiet
from terrain.clustering.sequences import merge_short_sequences, recording_blocks, sequence_ids, sequence_means

LATENT_KEYS = ("audio", "visual")
PROPOSALS = ("audio", "audio_visual")  # latents that propose sequences (eq. 1)
DECIDERS = ("both", "audio", "visual", "auto")  # the modalities whose distance eq. 3's minimum may take
VISUAL_SELECTIONS = ("all", "agreement")  # which of visual_keys' descriptors eq. 3's visual side reads


def _check_n_clusters(n_clusters, name: str = "n_clusters") -> None:
    if n_clusters is None:
        raise ValueError(f"{name} is None: give a positive int or 'auto' (the training pipeline replaces None by "
                         "the scene's class count before fitting)")
    if n_clusters != "auto" and not (is_int(n_clusters) and n_clusters >= 1):
        raise ValueError(f"{name} must be a positive int or 'auto', got {n_clusters!r}")


def _check_enough_frames(n_clusters, n_frames: int) -> None:
    if n_clusters != "auto" and n_clusters > n_frames:
        raise ValueError(f"n_clusters={n_clusters} exceeds the {n_frames} frames to cluster")


def _features(X: Mapping[str, np.ndarray], keys: Sequence[str]) -> list[np.ndarray]:
    if not isinstance(X, Mapping):
        raise TypeError(f"X must be a mapping of feature key -> (n_frames, n_features) array, got {type(X).__name__}")
    missing = [k for k in keys if k not in X]
    if missing:
        raise ValueError(f"X lacks feature keys {missing}; got {sorted(X)}")
    arrays = [as_features(X[k], f"X[{k!r}]") for k in keys]
    if len({len(a) for a in arrays}) != 1:
        raise ValueError(f"feature keys {list(keys)} have different frame counts: {[len(a) for a in arrays]}")
    return arrays


def joined(arrays: Sequence[np.ndarray]) -> np.ndarray:
    """One side of eq. 3 from its descriptors: a lone one as it is; several each standardised (unit expected
    squared norm) and concatenated, so that each weighs alike in the side's distances (``scale="zscore"``
    standardises the joined columns again, where each then weighs by its number of columns)."""
    return arrays[0] if len(arrays) == 1 else np.hstack([standardise(a) for a in arrays])


def eq3_side(descriptors: Sequence[np.ndarray], scale: str) -> np.ndarray:
    """One side of eq. 3 as every step of FeatureSwitchingClustering with this ``scale`` reads it: its
    descriptors :func:`joined`, z-scored with ``scale="zscore"``."""
    side = joined(descriptors)
    return standardise(side) if scale == "zscore" else side


class _SequenceDistance:
    """Eq. 3 (or the concatenation it replaces) between any sequences, scaled as the reference sequences' own
    matrices: ``distance(rows, cols)`` builds only the block asked for."""

    def __init__(self, ma: np.ndarray, mv: np.ndarray, reference: np.ndarray, scale: str, switching: bool,
                 deciders: str = "both", visual_weight: float = 1.0):
        self.ma, self.mv, self.scale, self.switching, self.deciders = ma, mv, scale, switching, deciders
        self.visual_weight = float(visual_weight)
        self.reference = np.flatnonzero(reference)
        self.audio = DistanceScale(scale).fit(ma[self.reference])
        self.visual = DistanceScale(scale).fit(mv[self.reference])
        self._squared_norms = [np.einsum("ij,ij->i", m, m) for m in (ma, mv)]  # for the join's blocks (below)

    def parts(self, rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The two scaled distances; a modality that may not decide (``deciders``) is infinitely far, so that
        the minimum, the diagnostics and the join all read the other one. The visual one is weighted by
        ``visual_weight``."""
        da, dv = self._scaled(rows, cols)
        if self.visual_weight != 1.0:
            dv = dv * self.visual_weight
        if self.deciders == "visual":
            da = np.full_like(da, np.inf)
        elif self.deciders == "audio":
            dv = np.full_like(dv, np.inf)
        return da, dv

    def _scaled(self, rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if np.array_equal(rows, cols):  # the matrix that is clustered: exact distances, zero diagonal
            return (self.audio.transform(cdist(self.ma[rows], self.ma[cols]), True),
                    self.visual.transform(cdist(self.mv[rows], self.mv[cols]), True))
        # The join's blocks (rows to anchors; only each row's nearest cluster on average is read): the product
        # form |a|^2 + |b|^2 - 2ab (one BLAS product), faster than cdist at 100k frames (docs/BENCHMARKS.md).
        out = []
        for scale, m, sq in zip((self.audio, self.visual), (self.ma, self.mv), self._squared_norms):
            d = m[rows] @ m[cols].T
            d *= -2
            d += sq[rows, None]
            d += sq[None, cols]
            out.append(scale.transform(np.sqrt(np.maximum(d, 0, out=d), out=d)))
        return out[0], out[1]

    def __call__(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        return combine_distances(*self.parts(rows, cols), switching=self.switching)


@dataclass(frozen=True)
class VisualSide:
    """A candidate visual side of eq. 3 (FeatureSwitchingClustering.visual_sides)."""
    keys: tuple[str, ...]  # its descriptors (feature keys)
    frames: np.ndarray  # (n_frames, d): what eq. 3 averages per sequence on the visual side
    lag: LagEstimate | None  # its camera-wheel lag estimate (lag_frames="auto"), else None
    agreement: float  # NMI (x100) of K-means of the audio at its lag and of it; NaN where it is the only candidate


def best_visual_side(sides: Sequence[VisualSide]) -> VisualSide:
    """The side ``visual_selection="agreement"`` uses: the best agreement with the audio, the first (fullest) on a
    tie; a lone candidate is itself."""
    return max(sides, key=lambda side: side.agreement)


def _dense(labels: np.ndarray) -> np.ndarray:
    """Cluster ids 0..K-1 with no gaps, in order of first appearance of each sorted id."""
    return np.unique(labels, return_inverse=True)[1].astype(np.int64)


class FeatureSwitchingClustering(ClusterMixin, BaseEstimator):
    """The paper's method: EM on z_audio per frame, sequences = runs of equal label (eq. 1), sequence means of
    z_audio and z_visual (eq. 2), affinity min(audio, visual) distance (eq. 3), agglomerative clustering, and the
    sequence labels given back to the frames.

    Parameters
    ----------
    n_clusters : int or "auto"
        Terrain types; ``"auto"`` picks 2..``max_clusters`` by frame-weighted silhouette.
    n_sequence_components : int, "auto" or None
        EM components for sequence detection (eq. 1); ``"auto"`` = by BIC; None = ``components_per_cluster``
        times ``n_clusters`` (the paper does not state it; over-segmenting is its premise).
    components_per_cluster : int
        See ``n_sequence_components``.
    n_init : int
        EM restarts of the sequence EM (the best likelihood is kept).
    proposal : {"audio", "audio_visual"}
        Which latents the sequence EM runs on: z_audio (the paper), or (not in the paper) both, each standardised
        (z-scored, divided by sqrt(dimensions)) and concatenated, so that a change either modality sees starts a
        sequence and a weak audio cue cannot propose the sequences alone. The visual latents there are z_visual
        (``visual_keys[0]``) alone: further descriptors' per-frame noise cut the sequences shorter and let a
        structureless audio channel decide the merges (docs/RESULTS.md, "A consensus over neighbouring fits").
    covariance_type : str
        Of the sequence EM (scikit-learn's GaussianMixture).
    linkage : {"average", "complete", "single", "frame_average"}
        Of the agglomerative step on the precomputed eq. 3 matrix. "frame_average": average linkage in which each
        sequence counts by its frames (average linkage over the frames, each carrying its sequence's means), so a
        short sequence at a boundary weighs in a cluster's distances as little as it does in the labels.
    switching : bool
        False is the paper's "w/o feature switching" (Euclidean distance on [za, zv]).
    scale : {"none", "median", "rank", "zscore"}
        How the two modalities' distances are put on one footing before they are combined (terrain/clustering/
        affinity.py); "none" is the paper's literal eq. 3.
    visual_weight : float
        > 0: the scaled visual distance is multiplied by it before it is combined (1: the two on the footing
        ``scale`` gives; above 1 vision decides eq. 3's minimum less often, as its distances count larger).
    min_sequence_frames : int
        > 1 (not in the paper): EM runs shorter than this are merged into a neighbour (flicker filter).
    anchor_frames : int
        > 0 (not in the paper): only sequences of at least that many frames enter the agglomerative step; shorter
        ones (stops, chatter, flicker) join the cluster they are closest to on average, so that an outlier
        sequence cannot take a cluster of its own.
    lag_frames : int or "auto"
        (not in the paper) Audio frame t + lag is paired with camera frame t before sequences are found: the
        microphone hears the floor the camera saw lag frames earlier. "auto" estimates it (terrain.clustering.lag).
    max_lag_frames : int
        Upper bound of the "auto" estimate.
    max_sequences : int
        Memory bound (not in the paper): eq. 3 is a matrix over sequences, so at most this many (the longest)
        enter the agglomerative step and fit the distance scales; the others join the cluster they are closest
        to on average, as short sequences do with ``anchor_frames``. 2000 sequences: ~32 MB per matrix. Real
        drives give ~1-3 sequences per 100 frames, so a 1-hour drive (108,000 frames) is near the bound.
    max_clusters : int
        Upper bound for the ``"auto"`` counts.
    random_state : int
        Seeds the sequence EM.
    max_em_frames : int or None
        Scale bound (not in the paper): above this many frames the sequence EM is fitted on every n-th frame
        (evenly spread) and labels every frame; None fits on all. Below it nothing changes.
    min_cluster_share : float
        In [0, 1); > 0 (not in the paper): no cluster may hold less than this share of the frames that enter the
        agglomerative step (all, unless ``anchor_frames`` or ``max_sequences`` keep some out); the linkage tree
        is cut finer until n_clusters clusters reach it, and the lighter ones join the nearest of those
        (terrain.clustering.agglomerative; a warning where no cut can). Unlike ``anchor_frames`` it also catches
        a group of outlier sequences.

    deciders : {"both", "audio", "visual", "auto"}
        Which modalities' distances eq. 3's minimum may take (with ``switching``): both (the paper), one, or
        (not in the paper) "auto": both, unless one modality's cluster structure (terrain.clustering.structure,
        measured without labels on the frames eq. 3 averages) is below ``min_structure_ratio`` times the other's
        and below ``structure_floor``; that one then does not decide, so that a channel without terrain structure
        cannot join sequences at random. It still proposes sequences where ``proposal`` says so.
    min_structure_ratio : float
        In [0, 1]: the threshold of ``deciders="auto"``.
    structure_floor : float or None
        In [0, 1] or None (no floor): with ``deciders="auto"``, a modality with at least this much structure
        decides whatever the ratio (a silhouette of 0.25 or more is "weak" rather than "no substantial"
        structure in Kaufman and Rousseeuw's reading; a very separable other modality then cannot gate it). It
        is compared with ``structure_measure``'s values: that reading holds for the silhouette only.
    structure_measure : {"silhouette", "gain", "agreement"}
        The cluster structure ``deciders="auto"`` compares (terrain.clustering.structure): the K-means
        silhouette, or that less the silhouette of a Gaussian with the frames' covariance (meant to compare
        modalities of different widths; it gated the audio of a development scene whose audio alone scores 82
        NMI, docs/RESULTS.md, "The gate's measure"), or the agreement of K-means fits from different starts.
    visual_keys : sequence of str
        The feature keys of eq. 3's visual side: ``["visual"]`` (the paper's z_visual) or, not in the paper,
        ``["visual", "image_stats"]``: z_visual and the frames' colour and texture statistics
        (terrain.models.components.image_statistics), each standardised and concatenated, for the texture the
        visual VAE does not keep. Eq. 3, the lag estimate and the structure gate read the further keys; the
        joint proposal reads the first alone.
    audio_keys : sequence of str
        The feature keys of eq. 3's audio side, joined as ``visual_keys`` are: ``["audio"]`` (the paper's
        z_audio) or, not in the paper, ``["mfcc"]`` (the standardised MFCCs the audio VAE is fed:
        terrain.callbacks.encode_split) or ``["audio", "mfcc"]``. Every step that reads the audio (the lag
        estimate, the sequence proposal, the structure gate, eq. 3) reads this side. ``ours_plus`` keeps
        ``["audio"]`` (docs/RESULTS.md, "The MFCCs on eq. 3's audio side").
    audio_fallback_keys : sequence of str or None
        None (the paper), or (not in the paper) the keys of a fallback audio side, e.g. ``["mfcc"]``: where the
        K-means clustering of the ``audio_keys`` side agrees with that of the fallback side (NMI x100, same
        frames, K = ``n_clusters``, with "auto" half of ``max_clusters``) below ``min_audio_agreement``, the
        fallback side replaces it in every audio step. The idea: z_audio is a compression of the MFCCs, so its
        groups are theirs; a draw of the audio VAE that groups the frames otherwise (one split a drive by the
        platform's speed, agreement 1.1) has lost what its input holds. Resolved in ``audio_keys_``.
    min_audio_agreement : float
        In [0, 100]: the threshold of ``audio_fallback_keys``.
    visual_selection : {"all", "agreement"}
        Which of ``visual_keys`` eq. 3's visual side (and the lag estimate, and the structure gate) reads:
        every one, or (not in the paper) "agreement": of the sets that hold the first key with or without each
        further one, the set whose K-means clustering agrees best with the audio's (NMI at the applied lag, at
        the estimated one with ``lag_frames="auto"``; terrain.clustering.lag), the full set on a tie. The idea:
        the terrain is what the wheel hears and the camera sees alike, so a side whose groups share less with
        the audio holds more groups that are not terrain. Not used by ``ours_plus``: it met its development rule
        by one run and lost on the first reported seed (docs/RESULTS.md, "Which visual descriptors decide").
        Resolved in ``visual_keys_``.

    Attributes
    ----------
    labels_ : ndarray of shape (n_frames,)
        Pseudo label of every frame, 0..n_clusters_-1.
    audio_labels_ : ndarray of shape (n_frames,) or None
        Sequence-EM component of every frame (before flicker filtering; on the ``proposal`` latents); None where
        ``fit`` was given the sequences.
    sequence_ids_ : ndarray of shape (n_frames,)
        Sequence index of every frame, 0..n_sequences_-1 in time order.
    sequence_labels_ : ndarray of shape (n_sequences_,)
        Cluster of every sequence.
    n_sequences_ : int
        Number of sequences.
    n_merged_sequences_ : int
        The sequences that entered the agglomerative step (the reference's anchors); below ``n_clusters``, the
        labels have fewer clusters (with a warning, or from a consensus once for its members).
    n_clusters_ : int
        Number of clusters found.
    visual_share_ : float
        Share of (reference) sequence pairs whose eq. 3 minimum is the visual distance (after scaling).
    n_reference_sequences_ : int
        Sequences that entered eq. 3's matrix: all, or ``max_sequences``.
    lag_frames_ : int
        The lag applied (estimated when ``lag_frames="auto"``).
    lag_gain_ : float
        NMI gain of the estimated lag over none (NaN unless estimated).
    lag_at_search_bound_ : bool or None
        The estimate landed on ``max_lag_frames`` and was refused (lag 0 applied, with a warning); None unless
        estimated (a fixed lag: nothing was refused, and nothing is logged).
    deciders_ : str
        The modalities that decided eq. 3 ("both", "audio" or "visual"; resolved when ``deciders="auto"``).
    structure_ : dict
        ``{"audio": ..., "visual": ...}``: each modality's cluster structure (NaN unless ``deciders="auto"``).
    visual_keys_ : tuple of str
        The descriptors eq. 3's visual side read (``visual_keys``, or the set ``visual_selection`` chose).
    visual_agreement_ : dict
        ``visual_selection="agreement"``: each candidate set (its keys joined by "+") and its agreement with the
        audio (NMI x100); empty otherwise.
    audio_keys_ : tuple of str
        The descriptors eq. 3's audio side read (``audio_keys``, or ``audio_fallback_keys`` where they replaced it).
    audio_agreement_ : float
        NMI (x100) of the ``audio_keys`` side's K-means and the fallback side's; NaN without ``audio_fallback_keys``.
    audio_fallback_ : bool
        The fallback side replaced the ``audio_keys`` side.
    """

    def __init__(self, n_clusters: int | str = 4, n_sequence_components: int | str | None = None,
                 covariance_type: str = "full", linkage: str = "average", switching: bool = True, scale: str = "none",
                 min_sequence_frames: int = 1, anchor_frames: int = 0, components_per_cluster: int = 1,
                 n_init: int = 1, proposal: str = "audio", lag_frames: int | str = 0, max_lag_frames: int = 90,
                 max_sequences: int = 2000, max_clusters: int = 10, random_state: int = 0,
                 min_cluster_share: float = 0.0, max_em_frames: int | None = 10_000,
                 visual_keys: Sequence[str] = ("visual",), deciders: str = "both", min_structure_ratio: float = 0.6,
                 structure_floor: float | None = None, structure_measure: str = "silhouette",
                 visual_selection: str = "all", audio_keys: Sequence[str] = ("audio",),
                 audio_fallback_keys: Sequence[str] | None = None, min_audio_agreement: float = 50.0,
                 visual_weight: float = 1.0):
        self.n_clusters = n_clusters
        self.visual_weight = visual_weight
        self.audio_keys = audio_keys
        self.audio_fallback_keys = audio_fallback_keys
        self.min_audio_agreement = min_audio_agreement
        self.visual_selection = visual_selection
        self.deciders = deciders
        self.min_structure_ratio = min_structure_ratio
        self.structure_floor = structure_floor
        self.structure_measure = structure_measure
        self.visual_keys = visual_keys
        self.n_sequence_components = n_sequence_components
        self.max_sequences = max_sequences
        self.components_per_cluster = components_per_cluster
        self.n_init = n_init
        self.proposal = proposal
        self.lag_frames = lag_frames
        self.max_lag_frames = max_lag_frames
        self.covariance_type = covariance_type
        self.linkage = linkage
        self.switching = switching
        self.scale = scale
        self.min_sequence_frames = min_sequence_frames
        self.anchor_frames = anchor_frames
        self.min_cluster_share = min_cluster_share
        self.max_em_frames = max_em_frames
        self.max_clusters = max_clusters
        self.random_state = random_state

    @property
    def feature_keys(self) -> tuple[str, ...]:
        """What ``fit`` reads from X (the pseudo-label callback skips a baseline whose keys are missing): the audio
        side's keys, then the visual side's, then the fallback audio side's."""
        sides = [("audio_keys", self.audio_keys, "['audio'] or ['mfcc']"),
                 ("visual_keys", self.visual_keys, "['visual'] or ['visual', 'image_stats']")]
        if self.audio_fallback_keys is not None:
            sides.append(("audio_fallback_keys", self.audio_fallback_keys, "['mfcc'], or None"))
        for name, keys, example in sides:
            if isinstance(keys, str) or not isinstance(keys, Sequence) or not keys \
                    or not all(isinstance(k, str) for k in keys) or len(set(keys)) != len(keys):
                raise ValueError(f"{name} must be a non-empty list of distinct feature keys (e.g. {example}), "
                                 f"got {keys!r}")
        shared = sorted(set(self.audio_keys) & set(self.visual_keys))
        if shared:
            raise ValueError(f"audio_keys and visual_keys share {shared}: a feature is on one side of eq. 3, got "
                             f"audio_keys={list(self.audio_keys)!r}, visual_keys={list(self.visual_keys)!r}")
        fallback = tuple(self.audio_fallback_keys or ())
        if set(fallback) & set(self.visual_keys):
            raise ValueError(f"audio_fallback_keys and visual_keys share "
                             f"{sorted(set(fallback) & set(self.visual_keys))}: a feature is on one side of eq. 3, "
                             f"got audio_fallback_keys={list(fallback)!r}, "
                             f"visual_keys={list(self.visual_keys)!r}")
        if fallback and set(fallback) == set(self.audio_keys):
            raise ValueError(f"audio_fallback_keys={list(fallback)!r} is the audio side itself (audio_keys="
                             f"{list(self.audio_keys)!r}): give another side, or None (in a config: "
                             "audio_fallback_keys: null)")
        return (*self.audio_keys, *self.visual_keys, *(k for k in fallback if k not in self.audio_keys))

    def _sides(self, X: Mapping[str, np.ndarray]) -> tuple[np.ndarray, list[np.ndarray], np.ndarray | None]:
        """The audio side's frames (:meth:`_side`), the visual keys' frames, one array per key (the candidate
        visual sides join them), and the fallback audio side's frames (None without ``audio_fallback_keys``)."""
        keys = self.feature_keys
        arrays = dict(zip(keys, _features(X, keys)))
        fallback = (None if self.audio_fallback_keys is None
                    else self._side([arrays[k] for k in self.audio_fallback_keys]))
        return self._side([arrays[k] for k in self.audio_keys]), [arrays[k] for k in self.visual_keys], fallback

    def _audio_side(self, za: np.ndarray, fallback: np.ndarray | None
                    ) -> tuple[np.ndarray, tuple[str, ...], float, bool, np.ndarray | None]:
        """The audio side every audio step reads, its keys, the agreement that chose it (NaN without
        ``audio_fallback_keys``), whether the fallback replaced ``audio_keys``'s side (the two sides' K-means
        agree under ``min_audio_agreement``) and that side's K-means labels (None where none was fitted; the
        lag estimate reuses them)."""
        if fallback is None:
            return za, tuple(self.audio_keys), float("nan"), False, None
        k = self._working_clusters()
        labels = kmeans_labels(za, k, self.random_state), kmeans_labels(fallback, k, self.random_state)
        # agreement_curve at lag 0 (both sides describe the same window of each frame, and every frame is paired),
        # from the labellings fitted here
        agreement = float(nmi(labels[1], labels[0]))
        if agreement >= self.min_audio_agreement:
            return za, tuple(self.audio_keys), agreement, False, labels[0]
        return fallback, tuple(self.audio_fallback_keys), agreement, True, labels[1]

    def _side(self, descriptors: Sequence[np.ndarray]) -> np.ndarray:
        return eq3_side(descriptors, self.scale)

    def _validate(self) -> None:
        _check_n_clusters(self.n_clusters)
        self.feature_keys  # noqa: B018 (validates audio_keys and visual_keys)
        if self.n_sequence_components is not None:
            _check_n_clusters(self.n_sequence_components, "n_sequence_components")
        if self.linkage not in LINKAGES:
            raise ValueError(f"linkage must be one of {LINKAGES}, got {self.linkage!r}")
        if self.scale not in SCALES:
            raise ValueError(f"scale must be one of {SCALES}, got {self.scale!r}")
        for name in ("components_per_cluster", "n_init", "max_lag_frames", "max_sequences"):
            value = getattr(self, name)
            if not is_int(value) or value < (0 if name == "max_lag_frames" else 1):
                raise ValueError(f"{name} must be a{' non-negative' if name == 'max_lag_frames' else ' positive'} "
                                 f"int, got {value!r}")
        if not is_finite_number(self.min_cluster_share) or not 0.0 <= self.min_cluster_share < 1.0:
            raise ValueError(f"min_cluster_share must be in [0, 1), got {self.min_cluster_share!r}")
        if not is_finite_number(self.visual_weight) or self.visual_weight <= 0:
            raise ValueError(f"visual_weight must be a positive number, got {self.visual_weight!r}")
        check_positive_int_or_none(self.max_em_frames, "max_em_frames")
        if self.proposal not in PROPOSALS:
            raise ValueError(f"proposal must be one of {PROPOSALS}, got {self.proposal!r}")
        if self.deciders not in DECIDERS:
            raise ValueError(f"deciders must be one of {DECIDERS}, got {self.deciders!r}")
        if self.deciders != "both" and not self.switching:
            raise ValueError(f"deciders={self.deciders!r} needs switching=True: without eq. 3's minimum no modality "
                             "decides")
        if not is_finite_number(self.min_structure_ratio) or not 0.0 <= self.min_structure_ratio <= 1.0:
            raise ValueError(f"min_structure_ratio must be in [0, 1], got {self.min_structure_ratio!r}")
        if self.structure_floor is not None and not (is_finite_number(self.structure_floor)
                                                     and 0.0 <= self.structure_floor <= 1.0):
            raise ValueError(f"structure_floor must be None or in [0, 1], got {self.structure_floor!r}")
        if self.structure_measure not in STRUCTURE_MEASURES:
            raise ValueError(f"structure_measure must be one of {STRUCTURE_MEASURES}, got {self.structure_measure!r}")
        if self.lag_frames != "auto" and not (is_int(self.lag_frames) and self.lag_frames >= 0):
            raise ValueError(f"lag_frames must be a non-negative int or 'auto', got {self.lag_frames!r}")
        if self.visual_selection not in VISUAL_SELECTIONS:
            raise ValueError(f"visual_selection must be one of {VISUAL_SELECTIONS}, got {self.visual_selection!r}")
        if not is_finite_number(self.min_audio_agreement) or not 0.0 <= self.min_audio_agreement <= 100.0:
            raise ValueError(f"min_audio_agreement must be in [0, 100] (NMI x100), got {self.min_audio_agreement!r}")

    def _more_sequences_advice(self) -> str:
        """What to raise for more sequences from the sequence EM (for the warnings of too few)."""
        if self.n_sequence_components is None:
            return "raise components_per_cluster"
        return "raise n_sequence_components" if self.n_sequence_components != "auto" else "set n_sequence_components"

    def _components(self) -> int | str:
        if self.n_sequence_components is not None:
            return self.n_sequence_components
        if self.n_clusters == "auto":
            return "auto"
        return self.components_per_cluster * self.n_clusters

    def fit(self, X: Mapping[str, np.ndarray], y=None, recording_ids=None,
            sequences=None) -> "FeatureSwitchingClustering":
        """``recording_ids`` (n_frames,): the drive of each frame, when a split holds several; sequences and the
        lag shift then stay within each drive.

        ``sequences`` (n_frames,) int: labels whose maximal runs (within each drive) are the sequences, in place
        of the sequence EM's (eq. 1 is skipped and ``audio_labels_`` is None; every other step is as without):
        with the ground truth, what the merge makes of pure sequences (the callback's ``true_run_merge_nmi``)."""
        self._validate()
        za, visual, fallback = self._sides(X)
        _check_enough_frames(self.n_clusters, len(za))
        if recording_ids is not None and len(recording_ids) != len(za):
            raise ValueError(f"recording_ids has {len(recording_ids)} entries for {len(za)} frames")
        if sequences is not None:
            sequences = as_labels(sequences, "sequences")
            if len(sequences) != len(za):
                raise ValueError(f"sequences has {len(sequences)} entries for {len(za)} frames")
        blocks = recording_blocks(recording_ids, len(za))
        za, self.audio_keys_, self.audio_agreement_, self.audio_fallback_, audio_labels = self._audio_side(
            za, fallback)
        sides = self._visual_sides(za, visual, blocks, audio_labels)
        chosen = best_visual_side(sides)
        self.visual_keys_ = chosen.keys
        self.visual_agreement_ = {"+".join(side.keys): side.agreement for side in sides} if len(sides) > 1 else {}
        zv = chosen.frames
        self.lag_frames_, self.lag_gain_, self.lag_at_search_bound_ = self.lag_frames, float("nan"), None
        if chosen.lag is not None:
            self.lag_frames_, self.lag_gain_ = chosen.lag.frames, chosen.lag.gain
            self.lag_at_search_bound_ = chosen.lag.at_search_bound
            if chosen.lag.at_search_bound:  # only the applied estimate's refusal is told
                warn_at_search_bound(len(chosen.lag.curve) - 1, stacklevel=3)  # at the caller of fit
        warn_short_drives(blocks, self.lag_frames_, stacklevel=3)  # at the caller of fit
        za = np.concatenate([shift_earlier(za[b], self.lag_frames_) for b in blocks])
        if sequences is None:
            # the joint proposal reads z_visual alone (visual_keys[0]), whatever eq. 3's visual side
            proposer = za if self.proposal == "audio" else joined([za, visual[0]])
            self.audio_labels_ = fit_gmm(proposer, self._components(), self.covariance_type, self.random_state,
                                         self.max_clusters, self.n_init, self.max_em_frames)
            runs = np.concatenate([merge_short_sequences(self.audio_labels_[b], self.min_sequence_frames)
                                   for b in blocks])
        else:
            self.audio_labels_, runs = None, sequences
        self.sequence_ids_ = sequence_ids(runs, recording_ids)
        ma, mv = sequence_means(za, self.sequence_ids_), sequence_means(zv, self.sequence_ids_)
        counts = np.bincount(self.sequence_ids_)
        # Reference set: every sequence, or the max_sequences longest (eq. 3 is an S x S matrix: memory bound).
        # The distance scales are fitted on it; only its members can be anchors of the agglomerative step.
        reference = np.zeros(len(counts), dtype=bool)
        reference[np.argsort(-counts, kind="stable")[:self.max_sequences]] = True
        self.n_reference_sequences_ = int(reference.sum())
        anchors = reference & (counts >= self.anchor_frames)
        if anchors.sum() < 2:  # too few long sequences: every reference sequence is an anchor
            anchors = reference.copy()
        self.n_merged_sequences_ = int(anchors.sum())
        if self.n_clusters != "auto" and anchors.sum() < self.n_clusters and not quiet.fitting_as_member():
            why = (f"the audio EM found too few sequences; {self._more_sequences_advice()}" if sequences is None
                   else "the given sequences are too few")
            quiet.warn(f"only {int(anchors.sum())} sequences to merge into n_clusters={self.n_clusters}: the "
                       f"pseudo labels have {int(anchors.sum())} clusters ({why})", stacklevel=2)
        self.deciders_, self.structure_ = self._resolve_deciders(za, zv)
        distance = _SequenceDistance(ma, mv, reference, "none" if self.scale == "zscore" else self.scale,
                                     self.switching, self.deciders_, self.visual_weight)
        self._distance = distance
        # the reference's matrices once, for the share and the merge (the anchors are among the reference; each
        # entry depends on its pair alone, so the anchors' rows and columns are what distance(anchors) gives)
        reference_parts = distance.parts(distance.reference, distance.reference)
        self.visual_share_ = visual_share(*reference_parts)
        ia = np.flatnonzero(anchors)
        at = np.ix_(*2 * [np.searchsorted(distance.reference, ia)])
        labels = np.empty(len(counts), dtype=np.int64)
        merged = combine_distances(reference_parts[0][at], reference_parts[1][at], switching=self.switching)
        labels[ia] = agglomerate(merged, self.n_clusters, self.linkage, counts[ia], self.max_clusters,
                                 self.min_cluster_share)
        del reference_parts, merged  # up to 3 x 32 MB, not held through the join
        rest = np.flatnonzero(~anchors)  # the others join the cluster they are closest to on average
        labels[rest] = join_nearest(lambda rows: distance(rows, ia), rest, labels[ia])
        self.sequence_labels_ = labels
        self.labels_ = self.sequence_labels_[self.sequence_ids_]
        self.n_sequences_ = len(counts)
        self.n_clusters_ = int(self.labels_.max()) + 1
        return self

    def visual_sides(self, X: Mapping[str, np.ndarray], recording_ids=None) -> list[VisualSide]:
        """The candidate visual sides of eq. 3 that ``fit`` chooses from (one unless ``visual_selection=
        "agreement"``), the fullest first, each with its lag estimate and its agreement with the audio."""
        self._validate()
        za, visual, fallback = self._sides(X)
        blocks = recording_blocks(recording_ids, len(za))
        za, *_, audio_labels = self._audio_side(za, fallback)
        return self._visual_sides(za, visual, blocks, audio_labels)

    def _visual_sides(self, za: np.ndarray, visual: list[np.ndarray], blocks: list[slice],
                      audio_labels: np.ndarray | None = None) -> list[VisualSide]:
        """``audio_labels``: za's K-means labels (:func:`kmeans_labels`), fitted here where not given."""
        first, *further = self.visual_keys
        if self.visual_selection == "all" or not further:
            candidates = [tuple(self.visual_keys)]
        else:  # every set of the first key with any of the others, the fullest first
            candidates = [(first, *c) for r in range(len(further), -1, -1) for c in itertools.combinations(further, r)]
        descriptors = dict(zip(self.visual_keys, visual))
        if len(candidates) > 1 and self.lag_frames != "auto" and not self.lag_frames <= longest_lag(blocks):
            longest = max(b.stop - b.start for b in blocks)
            raise ValueError(f"lag_frames={self.lag_frames} with visual_selection='agreement' must be under half the "
                             f"longest recording ({longest} frames): the agreement pairs frames t and t + lag")
        n_groups = self._working_clusters()
        if audio_labels is None and (self.lag_frames == "auto" or len(candidates) > 1):
            audio_labels = kmeans_labels(za, n_groups, self.random_state)  # once for every candidate
        sides = []
        for keys in candidates:
            frames = self._side([descriptors[k] for k in keys])
            lag = None
            if self.lag_frames == "auto":  # each side's own estimate; fit warns for the applied one only
                lag = estimate_lag(za, frames, min(self.max_lag_frames, longest_lag(blocks)), n_groups,
                                   self.random_state, blocks, warn=False, audio_labels=audio_labels)
            agreement = float("nan")
            if len(candidates) > 1:
                agreement = float(lag.curve[lag.frames] if lag is not None else agreement_curve(
                    za, frames, [self.lag_frames], n_groups, self.random_state, blocks, audio_labels)[0])
            sides.append(VisualSide(keys, frames, lag, agreement))
        return sides

    def _working_clusters(self) -> int:
        """The cluster count the lag estimate and the structure measure use (with "auto": half the bound)."""
        return self.n_clusters if self.n_clusters != "auto" else max(2, self.max_clusters // 2)

    def _resolve_deciders(self, za: np.ndarray, zv: np.ndarray) -> tuple[str, dict]:
        if self.deciders != "auto":
            return self.deciders, {"audio": float("nan"), "visual": float("nan")}
        k = self._working_clusters()
        structure = {"audio": cluster_structure(za, k, self.random_state, measure=self.structure_measure),
                     "visual": cluster_structure(zv, k, self.random_state, measure=self.structure_measure)}
        return deciders_by_structure(structure, self.min_structure_ratio, self.structure_floor), structure

    def reference_distances(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(sequences, audio, visual)``: the reference sequences' indices (all, or the ``max_sequences``
        longest) and the two scaled distance matrices between them that eq. 3 takes the minimum of (with
        ``switching=False`` the fit combined them as sqrt(da^2 + dv^2) instead); what
        :func:`terrain.clustering.merge_errors` reads."""
        check_is_fitted(self, "sequence_labels_")
        rows = self._distance.reference.copy()
        return (rows, *self._distance.parts(rows, rows))


def true_run_merge_nmi(model, X: Mapping[str, np.ndarray], labels_true, recording_ids=None) -> float | None:
    """NMI (x100) of the merge alone: fitted ``model``'s eq. 3 and agglomerative step (a consensus's: its first
    member's, which estimated the lag and the deciders) fitted again with the ground truth's maximal runs as the
    sequences (``FeatureSwitchingClustering.fit(..., sequences=labels_true)``). Beside ``sequence_ceiling_nmi``
    (the best any merge of the run's sequences can reach) it says which step loses: low, and eq. 3 joins or
    splits terrains even given pure sequences. It is no bound on the run's NMI: a true run holds every look and
    heading of its stretch, and the run's own sequences, split finer, can merge better. None for a clusterer
    without eq. 3. The clustering's own warnings are not given by the refit (terrain.clustering.quiet.unwarned,
    in this thread only): it is a diagnostic (fewer true runs than clusters, say, would warn of a shortfall of the
    run's own fit that it does not have). Other libraries' warnings are given as usual."""
    merger = getattr(model, "members_", [model])[0]
    if not isinstance(merger, FeatureSwitchingClustering):
        return None
    check_is_fitted(merger, "sequence_labels_")
    # what the fit resolved from the frames (not from its sequences) is applied as it was: estimating it again
    # (seeded, from the same frames) would give the same, only slower
    resolved = dict(lag_frames=merger.lag_frames_, deciders=merger.deciders_, visual_keys=merger.visual_keys_,
                    visual_selection="all", audio_keys=merger.audio_keys_, audio_fallback_keys=None)
    with quiet.unwarned():  # in this thread only (catch_warnings would silence every thread's at once)
        refit = clone(merger).set_params(**resolved).fit(X, recording_ids=recording_ids, sequences=labels_true)
    return nmi(labels_true, refit.labels_)


class FrameClustering(ClusterMixin, BaseEstimator):
    """Baselines: EM or K-means on each frame's latent features, of one modality or several concatenated.

    Parameters
    ----------
    method : {"em", "kmeans"}
    feature_keys : sequence of {"audio", "visual"}
        Which latents; several are concatenated per frame.
    n_clusters : int or "auto"
        ``"auto"``: by BIC (EM) or silhouette (K-means) over 1..``max_clusters``.
    covariance_type : str
        Of the EM (scikit-learn's GaussianMixture).
    max_clusters : int
    random_state : int
    max_em_frames : int or None
        Above this many frames the EM is fitted on every n-th frame and labels every frame (None: on all).

    Attributes
    ----------
    labels_ : ndarray of shape (n_frames,)
        Cluster of every frame, 0..n_clusters_-1 with no gaps.
    n_clusters_ : int
    """

    METHODS = ("em", "kmeans")

    def __init__(self, method: str = "em", feature_keys: Sequence[str] = ("audio",), n_clusters: int | str = 4,
                 covariance_type: str = "full", max_clusters: int = 10, random_state: int = 0,
                 max_em_frames: int | None = 10_000):
        self.method = method
        self.feature_keys = feature_keys
        self.n_clusters = n_clusters
        self.covariance_type = covariance_type
        self.max_clusters = max_clusters
        self.random_state = random_state
        self.max_em_frames = max_em_frames

    def fit(self, X: Mapping[str, np.ndarray], y=None, recording_ids=None) -> "FrameClustering":
        """``recording_ids`` is accepted for a uniform interface and ignored: frames are clustered one by one."""
        if self.method not in self.METHODS:
            raise ValueError(f"method must be one of {self.METHODS}, got {self.method!r}")
        if not self.feature_keys or set(self.feature_keys) - set(LATENT_KEYS):
            raise ValueError(f"feature_keys must be a non-empty subset of {LATENT_KEYS}, got {list(self.feature_keys)}")
        _check_n_clusters(self.n_clusters)
        check_positive_int_or_none(self.max_em_frames, "max_em_frames")
        Z = np.hstack(_features(X, self.feature_keys))
        _check_enough_frames(self.n_clusters, len(Z))
        if self.method == "em":
            labels = fit_gmm(Z, self.n_clusters, self.covariance_type, self.random_state, self.max_clusters,
                             max_fit_rows=self.max_em_frames)
        else:
            labels = fit_kmeans(Z, self.n_clusters, self.random_state, self.max_clusters)
        self.labels_ = _dense(labels)
        self.n_clusters_ = int(self.labels_.max()) + 1
        return self


class PosteriorArgmax(ClusterMixin, BaseEstimator):
    """Labels from a model's own cluster posteriors (VaDE): argmax over ``X[key]`` of shape (N, K).

    The cluster count is the model's (VaDE's mixture size), so this estimator has none of its own.

    Parameters
    ----------
    key : str
        The feature key holding the posteriors.

    Attributes
    ----------
    labels_ : ndarray of shape (n_frames,)
        Most probable component of every frame, renumbered 0..n_clusters_-1 with no gaps.
    n_clusters_ : int
        Components that won at least one frame.
    """

    def __init__(self, key: str = "vade_posterior"):
        self.key = key

    @property
    def feature_keys(self) -> tuple[str, ...]:
        return (self.key,)

    def fit(self, X: Mapping[str, np.ndarray], y=None, recording_ids=None) -> "PosteriorArgmax":
        (posterior,) = _features(X, self.feature_keys)
        self.labels_ = _dense(posterior.argmax(1))
        self.n_clusters_ = int(self.labels_.max()) + 1
        return self
