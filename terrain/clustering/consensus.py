"""A consensus over fits of one sequence clusterer with neighbouring settings (not in the paper).

One fit of eq. 1-3 swings by 20+ NMI between neighbouring EM component counts and seeds (issue 8, point 5; the
member ranges in docs/RESULTS.md): which sequences the EM proposes and which single pair average linkage joins
first decide a cluster. Evidence accumulation (Fred & Jain, IEEE TPAMI 27(6), 2005) keeps what the fits agree on:
every frame gets one member label per fit, the frames are cut into the segments where no member changes label
(so each member's label is constant on a segment; a segment may span several of a member's sequences), two
segments' distance is the share of members that put them in different clusters, and average linkage on that
matrix (each segment counted once; the frame counts enter the share bound) gives the pseudo labels. With
``anchor_frames`` only segments that long enter the matrix: where the members' boundaries are a few frames apart
they leave slivers whose votes lie between two patterns, and a chain of them joined long segments of different
terrains. Nothing in it looks at labels.
"""

from __future__ import annotations

import itertools
from typing import Mapping

import numpy as np
from joblib import Parallel, delayed
from sklearn.base import BaseEstimator, ClusterMixin, clone
from threadpoolctl import threadpool_limits

from terrain.checks import is_finite_number, is_int
from terrain.clustering._validation import _is_positive_int, check_positive_int
from terrain.clustering.agglomerative import agglomerate, join_nearest
from terrain.clustering.lag import warn_short_drives
from terrain.clustering import quiet
from terrain.clustering.metrics import nmi
from terrain.clustering.sequences import recording_blocks, sequence_ids


class ConsensusClustering(ClusterMixin, BaseEstimator):
    """Fits ``estimator`` once per (EM components per terrain type, seed) and clusters the frames by how often
    the fits agree.

    Parameters
    ----------
    estimator : FeatureSwitchingClustering
        The member; each fit is a clone with ``n_clusters``, ``components_per_cluster`` and ``random_state`` set.
    n_clusters : int or "auto"
        Of the members and of the consensus (``"auto"``: each picks its own count; the consensus by silhouette).
    components_per_cluster : sequence of int
        The members' EM components per terrain type (neighbouring settings).
    n_seeds : int
        Members per component count, seeded ``random_state``, ``random_state + 1``, ... Where the member's EM size
        does not follow ``components_per_cluster`` (``n_clusters="auto"``, or a fixed ``n_sequence_components``),
        the members are seeded ``random_state`` .. ``random_state + n_members - 1`` instead.
    min_cluster_share : float
        The consensus tree's share bound (terrain.clustering.agglomerative).
    max_segments : int
        Memory bound: at most this many (the heaviest) segments enter the S x S agreement matrix; the others join
        the cluster they agree with most on average, as in FeatureSwitchingClustering's ``max_sequences``.
    anchor_frames : int
        > 0: only segments of at least that many frames enter the agreement matrix (unless fewer than two, or
        than ``n_clusters``, are that long); shorter ones join as the segments beyond ``max_segments`` do. Where
        the members' boundaries differ by a few frames they leave slivers with mixed votes; counted once each in
        average linkage they can outvote the long segments between which they lie.
    max_clusters : int
        Upper bound for ``"auto"`` (the members' too).
    random_state : int
    n_jobs : int or None
        Members fitted at once, in threads (joblib's convention: None = 1, -1 = every core). The labels do not
        depend on it.

    Attributes
    ----------
    labels_ : ndarray of shape (n_frames,)
    members_ : list of fitted estimators
    sequence_ids_ : ndarray of shape (n_frames,)
        Segment of every frame (runs where no member's label changes, cut at drive boundaries): what the
        pseudo-label callback's ``n_sequences`` and ``sequence_ceiling_nmi`` then describe.
    sequence_labels_ : ndarray of shape (n_sequences_,)
    n_sequences_ : int
        Segments.
    n_clusters_ : int
    visual_share_ : float
        Mean over the members of the share of sequence pairs vision decides in eq. 3.
    member_agreement_ : float
        Mean NMI between two members' labels (100 = every fit agrees; a low value says the consensus had to
        arbitrate).
    lag_frames_, lag_gain_, lag_at_search_bound_ : int, float, bool or None
        The camera-wheel lag the members applied, its estimate's gain and whether the estimate was refused at the
        search bound (the first member's attributes): with ``lag_frames="auto"`` the first member estimates it and
        the others apply that estimate.
    deciders_, structure_ : str, dict
        The modalities that decided the members' eq. 3 and the cluster structure behind it: with
        ``deciders="auto"`` the first member measures it and the others apply its decision.
    visual_keys_, visual_agreement_ : tuple, dict
        The descriptors of the members' visual side and, with ``visual_selection="agreement"``, each candidate's
        agreement with the audio: the first member chooses, the others apply its choice.
    audio_keys_, audio_agreement_, audio_fallback_ : tuple, float, bool
        The descriptors of the members' audio side, with ``audio_fallback_keys`` the agreement that chose it (NaN
        without one), and whether the fallback replaced ``audio_keys``: the first member chooses, the others
        apply its choice.
    """

    def __init__(self, estimator=None, n_clusters: int | str = 4, components_per_cluster=(4, 6, 8),
                 n_seeds: int = 3, min_cluster_share: float = 0.05, max_segments: int = 2000,
                 max_clusters: int = 10, random_state: int = 0, n_jobs: int | None = None, anchor_frames: int = 0):
        self.anchor_frames = anchor_frames
        self.estimator = estimator
        self.n_clusters = n_clusters
        self.components_per_cluster = components_per_cluster
        self.n_seeds = n_seeds
        self.min_cluster_share = min_cluster_share
        self.max_segments = max_segments
        self.max_clusters = max_clusters
        self.random_state = random_state
        self.n_jobs = n_jobs

    @property
    def feature_keys(self) -> tuple[str, ...]:
        if self.estimator is None:
            raise ValueError("estimator is None: give the member clusterer (e.g. FeatureSwitchingClustering)")
        return tuple(self.estimator.feature_keys)

    def _validate(self) -> None:
        self.feature_keys  # noqa: B018 (validates estimator)
        per = self.components_per_cluster
        if isinstance(per, (str, bytes)) or not hasattr(per, "__len__") or not len(per) \
                or not all(_is_positive_int(p) for p in per):
            raise ValueError(f"components_per_cluster must be a non-empty list of positive ints, got {per!r}")
        check_positive_int(self.n_seeds, "n_seeds")
        check_positive_int(self.max_segments, "max_segments")
        if not is_int(self.anchor_frames) or self.anchor_frames < 0:
            raise ValueError(f"anchor_frames must be a non-negative int, got {self.anchor_frames!r}")
        if not is_finite_number(self.min_cluster_share) or not 0.0 <= self.min_cluster_share < 1.0:  # before any fit
            raise ValueError(f"min_cluster_share must be in [0, 1), got {self.min_cluster_share!r}")
        if len(per) * self.n_seeds < 2:
            raise ValueError(f"a consensus needs at least 2 members, got {len(per)} component count(s) x "
                             f"{self.n_seeds} seed(s)")

    def fit(self, X: Mapping[str, np.ndarray], y=None, recording_ids=None) -> "ConsensusClustering":
        self._validate()
        settings = [(int(per), seed) for per in self.components_per_cluster for seed in range(self.n_seeds)]
        # a member whose EM size does not follow components_per_cluster (n_clusters="auto": BIC; or a fixed
        # n_sequence_components) would repeat itself across component counts: those members differ by seed only
        fixed_size = self.n_clusters == "auto" or self.estimator.get_params().get("n_sequence_components") is not None
        members = [clone(self.estimator).set_params(n_clusters=self.n_clusters, components_per_cluster=per,
                                                    max_clusters=self.max_clusters,
                                                    random_state=self.random_state + (i if fixed_size else seed))
                   for i, (per, seed) in enumerate(settings)]
        # threads: the members' time is in BLAS and scipy loops that release the GIL; one BLAS thread each, set
        # once around all of them (a member's own limit would restore the count while another still runs). The
        # members' warnings of short drives and of too few sequences come once, from here below (_fit_member)
        with threadpool_limits(limits=1, user_api="blas"):
            first = []
            params = members[0].get_params()
            chooses_visual = params.get("visual_selection", "all") != "all" and len(params.get("visual_keys", ())) > 1
            chooses_audio = params.get("audio_fallback_keys") is not None
            if "auto" in (params.get("lag_frames"), params.get("deciders")) or chooses_visual or chooses_audio:
                # the camera-wheel lag is the platform's, and which modality (and audio and visual descriptor) has
                # terrain structure the data's, not settings to vary: the first member estimates them, the others
                # apply its estimates (one estimate, not one per seed)
                first = [_fit_member(members[0], X, recording_ids)]
                resolved = {key: getattr(first[0], f"{key}_") for key in ("lag_frames", "deciders", "visual_keys")
                            if key in params}
                if "visual_selection" in params:
                    resolved["visual_selection"] = "all"  # the chosen visual_keys, as they are
                if chooses_audio:  # the chosen audio side, as it is
                    resolved.update(audio_keys=first[0].audio_keys_, audio_fallback_keys=None)
                members = [m.set_params(**resolved) for m in members[1:]]
            self.members_ = first + Parallel(n_jobs=self.n_jobs, prefer="threads")(
                delayed(_fit_member)(member, X, recording_ids) for member in members)
        self.lag_frames_ = getattr(self.members_[0], "lag_frames_", 0)
        n_frames = len(self.members_[0].labels_)
        warn_short_drives(recording_blocks(recording_ids, n_frames), self.lag_frames_, stacklevel=3)
        few = [m.n_merged_sequences_ for m in self.members_ if self.n_clusters != "auto"
               and getattr(m, "n_merged_sequences_", self.n_clusters) < self.n_clusters]
        if few and not quiet.fitting_as_member():  # (a consensus that is itself a member leaves it to its own)
            counts = f"{min(few)}" if min(few) == max(few) else f"{min(few)}-{max(few)}"
            quiet.warn(f"{len(few)} of {len(self.members_)} fits had only {counts} sequences to merge into "
                       f"n_clusters={self.n_clusters}: their labels have fewer clusters (the audio EM found too "
                       f"few sequences; {self.members_[0]._more_sequences_advice()})", stacklevel=2)
        self.lag_gain_ = getattr(self.members_[0], "lag_gain_", float("nan"))
        self.lag_at_search_bound_ = getattr(self.members_[0], "lag_at_search_bound_", None)
        self.deciders_ = getattr(self.members_[0], "deciders_", "both")
        self.structure_ = getattr(self.members_[0], "structure_", {"audio": float("nan"), "visual": float("nan")})
        self.visual_keys_ = tuple(getattr(self.members_[0], "visual_keys_", ()))
        self.visual_agreement_ = dict(getattr(self.members_[0], "visual_agreement_", {}))
        self.audio_keys_ = tuple(getattr(self.members_[0], "audio_keys_", ()))
        self.audio_agreement_ = float(getattr(self.members_[0], "audio_agreement_", float("nan")))
        self.audio_fallback_ = bool(getattr(self.members_[0], "audio_fallback_", False))
        return self._combine(recording_ids, stacklevel=3)

    def _combine(self, recording_ids=None, stacklevel: int = 2) -> "ConsensusClustering":
        """The consensus of the fitted members (evidence accumulation; the module docstring). ``stacklevel``: of
        its warning, as quiet.warn counts it here (2: the caller of _combine; fit passes 3: the caller of fit)."""
        member_labels = np.stack([m.labels_ for m in self.members_], axis=1)  # (n_frames, n_members)
        # a segment starts wherever any member's label changes (and at each new drive)
        code = np.unique(member_labels, axis=0, return_inverse=True)[1].ravel()
        self.sequence_ids_ = sequence_ids(code, recording_ids)
        first = np.flatnonzero(np.r_[True, self.sequence_ids_[1:] != self.sequence_ids_[:-1]])
        votes = member_labels[first]  # (n_segments, n_members)
        counts = np.bincount(self.sequence_ids_)
        reference = np.sort(np.argsort(-counts, kind="stable")[:self.max_segments])
        anchored = reference[counts[reference] >= self.anchor_frames]
        # enough anchors for the clusters asked for ("auto" tries up to max_clusters, which needs one more)
        if len(anchored) >= (self.max_clusters + 1 if self.n_clusters == "auto" else max(2, self.n_clusters)):
            reference = anchored
        if self.n_clusters != "auto" and len(counts) < self.n_clusters:
            quiet.warn(f"only {len(counts)} consensus segments to merge into n_clusters={self.n_clusters}: the "
                       f"pseudo labels have {len(counts)} clusters (the members found too few sequences; "
                       f"{self.members_[0]._more_sequences_advice()})", stacklevel=stacklevel)

        def disagreement(rows: np.ndarray) -> np.ndarray:
            return (votes[rows, None, :] != votes[None, reference, :]).mean(axis=2)

        labels = np.empty(len(counts), dtype=np.int64)
        labels[reference] = agglomerate(disagreement(reference), self.n_clusters, "average", counts[reference],
                                        self.max_clusters, self.min_cluster_share)
        # the others: a segment every member labels as a kept one takes its cluster (they are at distance 0);
        # the rest join the cluster they agree with most on average
        rest = np.setdiff1d(np.arange(len(counts)), reference)
        votes_id = code[first]  # one id per distinct tuple of member labels
        kept = np.full(code.max() + 1, -1, dtype=np.int64)
        kept[votes_id[reference]] = labels[reference]
        labels[rest] = kept[votes_id[rest]]
        unseen = rest[labels[rest] < 0]
        labels[unseen] = join_nearest(disagreement, unseen, labels[reference])
        self.sequence_labels_ = labels
        self.labels_ = labels[self.sequence_ids_]
        self.n_sequences_ = len(counts)
        self.n_clusters_ = int(self.labels_.max()) + 1
        shares = [float(m.visual_share_) for m in self.members_ if hasattr(m, "visual_share_")]
        self.visual_share_ = float(np.mean(shares)) if shares else float("nan")
        self.member_agreement_ = float(np.mean([nmi(a.labels_, b.labels_)
                                                for a, b in itertools.combinations(self.members_, 2)]))
        return self


def _fit_member(member, X: Mapping[str, np.ndarray], recording_ids):
    """One member's fit, without the warnings the consensus gives once for all members (in its own thread)."""
    with quiet.as_member():
        return member.fit(X, recording_ids=recording_ids)
