"""Each clustering step on hand-made arrays with known answers."""

from __future__ import annotations

import itertools
import sys

import numpy as np
import pytest
from scipy.spatial.distance import cdist
from sklearn.base import clone

from terrain.clustering import (ConsensusClustering, FeatureSwitchingClustering, FrameClustering, HungarianMap,
                                PosteriorArgmax, agglomerate, concat_distance, merge_short_sequences, nmi,
                                sequence_bounds, sequence_ids, sequence_means, switching_distance,
                                weighted_silhouette)
from terrain.clustering.affinity import standardise


def test_clustering_package_is_torch_free():
    import subprocess

    code = "import sys, terrain.clustering; print('torch' in sys.modules, 'lightning' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).stdout.strip() == "False False"


# eq. 1 ---------------------------------------------------------------------------------------------------


def test_sequences_are_maximal_runs():
    labels = [1, 1, 1, 0, 0, 1, 2, 2]
    assert sequence_ids(labels).tolist() == [0, 0, 0, 1, 1, 2, 3, 3]
    assert sequence_bounds(labels).tolist() == [[0, 3], [3, 5], [5, 6], [6, 8]]
    assert sequence_ids([4]).tolist() == [0]


def test_same_label_in_two_places_gives_two_sequences():
    assert sequence_ids([0, 0, 1, 0, 0]).max() == 2


# eq. 2 ---------------------------------------------------------------------------------------------------


def test_sequence_means():
    X = np.array([[0.0, 0], [2, 2], [10, 10], [20, 0]])
    np.testing.assert_allclose(sequence_means(X, [0, 0, 1, 2]), [[1, 1], [10, 10], [20, 0]])
    with pytest.raises(ValueError, match="has 3 rows, expected 4"):
        sequence_means(X[:3], [0, 0, 1, 2])


def test_merge_short_sequences():
    assert merge_short_sequences([0, 0, 0, 1, 0, 0, 2, 2, 2, 2], 2).tolist() == [0] * 6 + [2] * 4
    assert merge_short_sequences([0, 1, 0], 1).tolist() == [0, 1, 0]


# eq. 3 ---------------------------------------------------------------------------------------------------


def test_switching_distance_is_the_minimum_of_the_two_modalities():
    za = np.array([[0.0], [1.0], [10.0]])
    zv = np.array([[0.0], [5.0], [2.0]])
    D = switching_distance(za, zv)
    np.testing.assert_allclose(D, [[0, 1, 2], [1, 0, 3], [2, 3, 0]])
    np.testing.assert_allclose(concat_distance(za, zv), [[0, np.sqrt(26), np.sqrt(104)],
                                                        [np.sqrt(26), 0, np.sqrt(90)],
                                                        [np.sqrt(104), np.sqrt(90), 0]])


def test_median_scaling_balances_modalities():
    rng = np.random.default_rng(0)
    za, zv = rng.normal(size=(30, 4)), 100 * rng.normal(size=(30, 4))
    D = switching_distance(za, zv, scale="median")
    # without scaling the large visual space never wins the min; with it, both modalities contribute
    assert (switching_distance(za, zv) == switching_distance(za, za)).all()
    Da, Dv = [switching_distance(z, z, "median") for z in (za, zv)]
    assert ((D == Da) & (Da != Dv)).any() and ((D == Dv) & (Da != Dv)).any()


def test_feature_switching_merges_a_class_one_modality_splits():
    """Terrain A sounds two ways (grain direction) but looks one way; terrain B looks like A's twin in colour
    only in another modality... the switching distance reunites A, concatenation does not."""
    rng = np.random.default_rng(0)
    # sequences: A heading 0, B, A heading 90, B; 50 frames each; audio splits A, vision keeps A together
    audio_means = {"A0": [0, 0], "A90": [8, 0], "B": [4, 6]}
    visual_means = {"A0": [0, 0], "A90": [0, 0], "B": [6, 6]}
    order = ["A0", "B", "A90", "B", "A0", "A90"]
    za = np.concatenate([rng.normal(audio_means[s], 0.3, size=(50, 2)) for s in order])
    zv = np.concatenate([rng.normal(visual_means[s], 0.3, size=(50, 2)) for s in order])
    truth = np.concatenate([[0 if s.startswith("A") else 1] * 50 for s in order])
    feats = {"audio": za, "visual": zv}
    ours = FeatureSwitchingClustering(n_clusters=2, n_sequence_components=3, linkage="average").fit(feats)
    assert ours.n_sequences_ == 6
    assert nmi(truth, ours.labels_) == pytest.approx(100.0)
    audio_only = FrameClustering("em", ["audio"], n_clusters=2).fit_predict(feats)
    assert nmi(truth, audio_only) < 60


def test_agglomerative_on_precomputed_distances_and_auto_k():
    pts = np.array([0.0, 0.1, 0.2, 5.0, 5.1, 10.0, 10.2, 10.1])
    D = np.abs(pts[:, None] - pts[None, :])
    labels = agglomerate(D, 3)
    assert len(set(labels[:3])) == 1 and len(set(labels[3:5])) == 1 and len(set(labels[5:])) == 1
    assert len(set(labels)) == 3
    auto = agglomerate(D, "auto", max_clusters=6)
    assert nmi(labels, auto) == pytest.approx(100.0)
    with pytest.raises(ValueError, match="square distance matrix"):
        agglomerate(np.zeros((2, 3)), 2)
    with pytest.raises(ValueError, match="linkage must be one of"):
        agglomerate(D, 2, linkage="ward")
    with pytest.raises(ValueError, match="n_clusters must be a positive int or 'auto', got True"):
        agglomerate(D, True)


def test_frame_average_linkage_is_average_linkage_over_the_frames():
    """Each item of weight w acts as w copies of itself: the tree of the weighted items has the merge heights of
    scipy's average linkage on the copies (their zero-height merges aside) and cuts into the same partitions;
    with unit weights it is scipy's average linkage itself. A bug in the chain's merge order or in the
    Lance-Williams update changes the heights."""
    from scipy.cluster.hierarchy import fcluster, linkage
    from scipy.spatial.distance import pdist, squareform

    from terrain.clustering.agglomerative import frame_average_tree

    rng = np.random.default_rng(0)
    for trial in range(10):
        n = int(rng.integers(3, 30))
        pts = rng.standard_normal((n, 3))
        D = squareform(pdist(pts))
        plain = linkage(pdist(pts), "average")
        np.testing.assert_allclose(frame_average_tree(D, np.ones(n))[:, 2], plain[:, 2])
        w = rng.integers(1, 5, n)
        copies = np.repeat(np.arange(n), w)
        of_copies = linkage(pdist(pts[copies]), "average")
        tree = frame_average_tree(D, w.astype(float))
        np.testing.assert_allclose(tree[:, 2], of_copies[of_copies[:, 2] > 1e-12, 2])
        for k in range(1, n + 1):
            assert nmi(fcluster(of_copies, k, "maxclust"), fcluster(tree, k, "maxclust")[copies]) == pytest.approx(100)
    # agglomerate reads the weights: points 0, 2, 5, 9 cut in two are {0, 2, 5} | {9} counted once each, but
    # {0, 2} | {5, 9} when 5 and 9 weigh 4 and 0 weighs 5 (by the frames, 5 is nearer 9 than {0, 2} is)
    x = np.array([0.0, 2.0, 5.0, 9.0])
    D = np.abs(x[:, None] - x[None, :])
    assert agglomerate(D, 2, "frame_average").tolist() == [0, 0, 0, 1]
    assert agglomerate(D, 2, "frame_average", weights=np.array([5.0, 3.0, 4.0, 4.0])).tolist() == [0, 0, 1, 1]
    # and under a share bound (the third item alone holds a fifth of the frames)
    assert agglomerate(D, 2, "frame_average", weights=np.array([5.0, 3.0, 4.0, 4.0]),
                       min_cluster_share=0.3).tolist() == [0, 0, 1, 1]
    # tied heights: still k clusters (fcluster's maxclust cut of this tree gives 2 for k = 3)
    tied = np.array([[0, 1, 5, 5], [1, 0, 5, 5], [5, 5, 0, 1], [5, 5, 1, 0.0]])
    assert len(set(agglomerate(tied, 3, "frame_average").tolist())) == 3
    D = np.array([[0, 1, 4.0], [1, 0, 2], [4, 2, 0]])
    assert frame_average_tree(D, np.array([1.0, 3.0, 1.0]))[1, 2] == pytest.approx((4 + 3 * 2) / 4)
    with pytest.raises(ValueError, match=r"weights must be 3 finite, positive numbers \(one per item\), "
                                         r"got shape \(2,\)"):
        frame_average_tree(D, np.ones(2))
    with pytest.raises(ValueError, match="weights must be 3 finite, positive numbers"):
        frame_average_tree(D, np.array([1.0, 0.0, 1.0]))


def test_weighted_silhouette():
    from sklearn.metrics import silhouette_score

    rng = np.random.default_rng(1)
    pts = rng.normal(size=(7, 2))
    labels = np.array([0, 0, 1, 1, 2, 2, 2])
    D = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
    assert weighted_silhouette(D, labels, np.ones(7)) == pytest.approx(silhouette_score(D, labels, metric="precomputed"))
    w = np.array([3, 1, 2, 2, 1, 4, 1])
    assert weighted_silhouette(D, labels, w) == pytest.approx(weighted_silhouette(D, labels, 5 * w))
    # two tight pairs far apart: 1 for the pairs; a lone sequence scores 0 however long it is
    D2 = np.array([[0, 1, 9, 9, 9], [1, 0, 9, 9, 9], [9, 9, 0, 1, 9], [9, 9, 1, 0, 9], [9, 9, 9, 9, 0.0]])
    assert weighted_silhouette(D2, np.array([0, 0, 1, 1, 2]), np.array([1, 1, 1, 1, 100])) == pytest.approx(
        4 * (1 - 1 / 9) / 104)


def test_auto_cluster_count_is_discovered():
    rng = np.random.default_rng(0)
    blocks = [rng.normal(c, 0.2, size=(40, 2)) for c in ([0, 0], [4, 0], [0, 4], [0, 0], [4, 0], [0, 4])]
    za = np.concatenate(blocks)
    feats = {"audio": za, "visual": za}
    assert FeatureSwitchingClustering(n_clusters="auto").fit(feats).n_clusters_ == 3
    assert FrameClustering("em", ["audio"], n_clusters="auto").fit(feats).n_clusters_ == 3
    assert FrameClustering("kmeans", ["audio"], n_clusters="auto").fit(feats).n_clusters_ == 3


@pytest.mark.parametrize("estimator, message", [
    (FeatureSwitchingClustering(n_clusters=0), "n_clusters must be a positive int or 'auto'"),
    (FeatureSwitchingClustering(n_clusters=None), "n_clusters is None: give a positive int or 'auto'"),
    (FeatureSwitchingClustering(n_sequence_components=-2), "n_sequence_components must be a positive int"),
    (FeatureSwitchingClustering(linkage="ward"), "linkage must be one of"),
    (FeatureSwitchingClustering(scale="whiten"), "scale must be one of"),
    (FeatureSwitchingClustering(lag_frames=-1), "lag_frames must be a non-negative int or 'auto'"),
    (FeatureSwitchingClustering(n_init=0), "n_init must be a positive int"),
    # True is an int to Python: a YAML `n_init: yes` must not become one restart unnoticed
    (FeatureSwitchingClustering(n_init=True), "n_init must be a positive int, got True"),
    (FeatureSwitchingClustering(n_clusters=True), "n_clusters must be a positive int or 'auto', got True"),
    (FeatureSwitchingClustering(lag_frames=False), "lag_frames must be a non-negative int or 'auto', got False"),
    (FeatureSwitchingClustering(min_cluster_share=1.0), r"min_cluster_share must be in \[0, 1\), got 1.0"),
    (FeatureSwitchingClustering(min_cluster_share=True), r"min_cluster_share must be in \[0, 1\), got True"),
    # the consensus checks its own share before its members fit (not after, inside the merge)
    (ConsensusClustering(FeatureSwitchingClustering(), n_clusters=2, min_cluster_share="0.05"),
     r"min_cluster_share must be in \[0, 1\), got '0.05'"),
    (FeatureSwitchingClustering(max_em_frames=0), "max_em_frames must be a positive int or None, got 0"),
    (FrameClustering("em", ["audio"], max_em_frames=2.5), "max_em_frames must be a positive int or None, got 2.5"),
    (FeatureSwitchingClustering(visual_keys="visual"), "visual_keys must be a non-empty list of distinct feature "
                                                       "keys .*got 'visual'"),
    (FeatureSwitchingClustering(visual_keys=["visual", "audio"]), r"audio_keys and visual_keys share \['audio'\]: "
                                                                  "a feature is on one side of eq. 3"),
    (FeatureSwitchingClustering(visual_keys=[]), r"visual_keys must be a non-empty list.*got \[\]"),
    (FeatureSwitchingClustering(audio_keys=[]), r"audio_keys must be a non-empty list.*got \[\]"),
    (FeatureSwitchingClustering(audio_keys="mfcc"), "audio_keys must be a non-empty list of distinct feature keys "
                                                    r"\(e.g. \['audio'\] or \['mfcc'\]\), got 'mfcc'"),
    (FeatureSwitchingClustering(audio_keys=["mfcc", "mfcc"]), "audio_keys must be a non-empty list of distinct"),
    (FeatureSwitchingClustering(audio_keys=["audio", "visual"]), r"audio_keys and visual_keys share \['visual'\]"),
    (FeatureSwitchingClustering(visual_selection="best"), "visual_selection must be one of .'all', 'agreement'., "
                                                          "got 'best'"),
    (FeatureSwitchingClustering(audio_fallback_keys="mfcc"), "audio_fallback_keys must be a non-empty list of "
                                                             r"distinct feature keys \(e.g. \['mfcc'\], or None\), got 'mfcc'"),
    (FeatureSwitchingClustering(audio_fallback_keys=["visual"]), r"audio_fallback_keys and visual_keys share "
                                                                 r"\['visual'\]: a feature is on one side of eq. 3"),
    (FeatureSwitchingClustering(audio_fallback_keys=["audio"]), r"audio_fallback_keys=\['audio'\] is the audio side "
                                                                "itself"),
    (FeatureSwitchingClustering(min_audio_agreement=150), r"min_audio_agreement must be in \[0, 100\] \(NMI x100\), "
                                                          "got 150"),
    (FeatureSwitchingClustering(min_audio_agreement=True), r"min_audio_agreement must be in \[0, 100\].*got True"),
    (FeatureSwitchingClustering(min_audio_agreement=float("nan")), r"min_audio_agreement must be in \[0, 100\].*got nan"),
    # the same side in another order is still the side itself
    (FeatureSwitchingClustering(audio_keys=["mfcc", "audio"], audio_fallback_keys=["audio", "mfcc"]),
     r"audio_fallback_keys=\['audio', 'mfcc'\] is the audio side itself .*audio_fallback_keys: null"),
    (FrameClustering("dbscan"), "method must be one of"),
    (FrameClustering("em", ["lidar"]), r"feature_keys must be a non-empty subset of \('audio', 'visual'\)"),
])
def test_bad_parameters_are_refused_by_fit_not_init(estimator, message):
    """scikit-learn's convention: __init__ stores, fit validates (so set_params / clone see every value)."""
    feats = {"audio": np.zeros((6, 2)), "visual": np.zeros((6, 2))}
    with pytest.raises(ValueError, match=message):
        estimator.fit(feats)


def test_bad_features():
    with pytest.raises(ValueError, match=r"X lacks feature keys \['visual'\]"):
        FeatureSwitchingClustering(2).fit({"audio": np.zeros((4, 2))})
    with pytest.raises(ValueError, match="different frame counts"):
        FeatureSwitchingClustering(2).fit({"audio": np.zeros((4, 2)), "visual": np.zeros((5, 2))})
    with pytest.raises(ValueError, match=r"X\['audio'\] contains NaN or Inf"):
        FrameClustering("em", ["audio"], 2).fit({"audio": np.full((4, 2), np.nan)})
    with pytest.raises(TypeError, match="X must be a mapping of feature key"):
        FrameClustering("em", ["audio"], 2).fit(np.zeros((4, 2)))


def test_a_second_visual_descriptor_joins_eq3s_visual_side():
    """Four stretches A1 B1 A2 B2, each with its own sound (audio says every pair is alike far apart). z_visual
    puts each stretch nearer the other terrain's neighbour (1-D means 0, 1, 2.2, 3.2), the frame statistics
    separate A from B: with visual_keys ["visual", "image_stats"] the terrains are found, with ["visual"] the
    merge pairs neighbours. Catches the extra key being ignored, or not standardised (its spread is 1/10 of
    z_visual's here, so unscaled it would not count)."""
    rng = np.random.default_rng(0)
    block = np.repeat(np.arange(4), 60)
    truth = block % 2
    feats = {"audio": 5.0 * np.eye(4)[block] + rng.normal(0, 0.05, (240, 4)),
             "visual": 10.0 * np.array([0.0, 1.0, 2.2, 3.2])[block, None] + rng.normal(0, 0.05, (240, 1)),
             "image_stats": np.array([[0.0] * 3, [0.3] * 3])[truth] + rng.normal(0, 0.005, (240, 3))}
    kw = dict(n_sequence_components=4, scale="median")
    both = FeatureSwitchingClustering(2, visual_keys=["visual", "image_stats"], **kw).fit(feats)
    alone = FeatureSwitchingClustering(2, **kw).fit(feats)
    assert both.n_sequences_ == alone.n_sequences_ == 4
    assert nmi(truth, both.labels_) == pytest.approx(100.0) and nmi(truth, alone.labels_) == pytest.approx(0.0)
    with pytest.raises(ValueError, match=r"X lacks feature keys \['image_stats'\]"):
        both.fit({"audio": feats["audio"], "visual": feats["visual"]})


def test_audio_keys_choose_what_every_audio_step_reads():
    """``audio_keys=["mfcc"]`` is the fit with X["audio"] replaced by the MFCCs (the lag estimate, the joint
    proposal, the structure gate and eq. 3 all read it), and ``["audio", "mfcc"]`` the fit on both, each
    standardised and joined. The MFCCs here hear the terrain 6 frames late, z_audio is noise: a step that still
    read z_audio would give another lag, other proposals or another gate. Catches the key being read in one place
    only, or joined unstandardised."""
    rng = np.random.default_rng(0)
    truth = np.repeat(np.arange(6) % 3, 70)
    heard = np.r_[truth[:6], truth[:-6]]  # the wheel reaches each stretch 6 frames after the camera
    feats = {"audio": rng.normal(0, 1.0, (420, 3)),
             "mfcc": 4.0 * np.eye(3)[heard] + rng.normal(0, 0.3, (420, 3)),
             "visual": 4.0 * np.eye(3)[truth] + rng.normal(0, 0.3, (420, 3))}
    kw = dict(scale="median", proposal="audio_visual", lag_frames="auto", max_lag_frames=20, deciders="auto",
              components_per_cluster=2)
    cases = {("mfcc",): feats["mfcc"],
             ("audio", "mfcc"): np.hstack([standardise(feats["audio"]), standardise(feats["mfcc"])])}
    for (keys, audio_side), scale in itertools.product(cases.items(), ("median", "zscore")):
        fitted = FeatureSwitchingClustering(3, audio_keys=list(keys), **{**kw, "scale": scale}).fit(feats)
        same = FeatureSwitchingClustering(3, **{**kw, "scale": scale}).fit({"audio": audio_side,
                                                                           "visual": feats["visual"]})
        assert fitted.lag_frames_ == same.lag_frames_ and fitted.structure_ == same.structure_
        assert fitted.deciders_ == same.deciders_
        np.testing.assert_array_equal(fitted.audio_labels_, same.audio_labels_)
        np.testing.assert_array_equal(fitted.labels_, same.labels_)
    mfcc = FeatureSwitchingClustering(3, audio_keys=["mfcc"], **kw).fit(feats)
    default = FeatureSwitchingClustering(3, **kw).fit(feats)
    assert abs(mfcc.lag_frames_ - 6) <= 1 and default.lag_frames_ != mfcc.lag_frames_  # the data tell them apart
    assert mfcc.structure_["audio"] > default.structure_["audio"]
    with pytest.raises(ValueError, match=r"X lacks feature keys \['mfcc'\]"):
        mfcc.fit({"audio": feats["audio"], "visual": feats["visual"]})
    with pytest.raises(ValueError, match=r"X lacks feature keys \['mfcc'\]"):  # the fallback reads it as well
        FeatureSwitchingClustering(3, audio_fallback_keys=["mfcc"]).fit({"audio": feats["audio"],
                                                                          "visual": feats["visual"]})


def _crossed_looks(stats_follow: str, seed: int = 0) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Four stretches A1 B1 A2 B2: the audio and (weakly) z_visual separate A from B; the frame statistics
    follow the terrain (``stats_follow="terrain"``) or a look that two terrains share (A1 and B1 look alike, A2
    and B2: a colour of both terrains)."""
    rng = np.random.default_rng(seed)
    block = np.repeat(np.arange(4), 60)
    truth = block % 2
    groups = truth if stats_follow == "terrain" else block // 2
    feats = {"audio": 3.0 * truth[:, None] + rng.normal(0, 0.3, (240, 2)),
             "visual": 0.6 * truth[:, None] + rng.normal(0, 0.3, (240, 2)),
             "image_stats": 3.0 * groups[:, None] + rng.normal(0, 0.05, (240, 3))}
    return feats, truth


def test_visual_selection_drops_a_descriptor_whose_groups_the_audio_does_not_share():
    """With the statistics grouping looks that two terrains share, z_visual with them agrees with the audio's
    clustering less than z_visual alone: "agreement" reads z_visual alone (and then labels as visual_keys
    ["visual"] does); with statistics that follow the terrain it keeps both. Catches the choice being made by
    the lower agreement, or measured but not applied to eq. 3."""
    kw = dict(n_sequence_components=4, scale="median")
    for follow, chosen in (("look", ("visual",)), ("terrain", ("visual", "image_stats"))):
        feats, truth = _crossed_looks(follow)
        fitted = FeatureSwitchingClustering(2, visual_keys=["visual", "image_stats"], visual_selection="agreement",
                                            **kw).fit(feats)
        assert fitted.visual_keys_ == chosen, follow
        agreement = fitted.visual_agreement_
        assert list(agreement) == ["visual+image_stats", "visual"]
        assert agreement["+".join(chosen)] == max(agreement.values()) > min(agreement.values()) + 20
        alone = FeatureSwitchingClustering(2, visual_keys=list(chosen), **kw).fit(feats)
        np.testing.assert_array_equal(fitted.labels_, alone.labels_)
        assert alone.visual_keys_ == chosen and alone.visual_agreement_ == {}  # "all": nothing measured
    every = FeatureSwitchingClustering(2, visual_keys=["visual", "image_stats"], **kw).fit(_crossed_looks("look")[0])
    assert every.visual_keys_ == ("visual", "image_stats") and every.visual_agreement_ == {}


def test_a_consensus_applies_its_first_members_visual_choice():
    """The descriptor choice is the data's, not a setting to vary: the first member chooses, the others read
    the chosen keys as they are (catches each member choosing again, or the choice not reaching them)."""
    feats, _ = _crossed_looks("look")
    member = FeatureSwitchingClustering(visual_keys=["visual", "image_stats"], visual_selection="agreement",
                                        scale="median")
    fitted = ConsensusClustering(member, n_clusters=2, components_per_cluster=[1, 2], n_seeds=2,
                                 min_cluster_share=0.0).fit(feats)
    assert fitted.visual_keys_ == ("visual",) and set(fitted.visual_agreement_) == {"visual+image_stats", "visual"}
    assert [m.visual_keys_ for m in fitted.members_] == [("visual",)] * 4
    assert [m.visual_selection for m in fitted.members_] == ["agreement", "all", "all", "all"]


def _two_terrains(seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    za = np.concatenate([rng.normal(m, 0.3, (40, 2)) for m in ([0, 0], [5, 0], [0, 0], [5, 0])])
    zv = np.concatenate([rng.normal(m, 0.3, (40, 3)) for m in ([0, 0, 0], [4, 4, 4], [0, 0, 0], [4, 4, 4])])
    return {"audio": za, "visual": zv}


@pytest.mark.parametrize("estimator", [
    FeatureSwitchingClustering(2, n_sequence_components=3, scale="median", random_state=3),
    FrameClustering("kmeans", ["audio", "visual"], 2, random_state=3),
    FrameClustering("em", ["visual"], 2, random_state=3),
], ids=["switching", "kmeans", "em"])
def test_estimators_clone_and_refit_to_the_same_labels(estimator):
    """get_params round-trips every constructor argument: a clone (fresh, unfitted) refits to the same labels,
    and set_params reaches fit (a parameter stored under another name would be lost by clone)."""
    feats = _two_terrains()
    labels = estimator.fit_predict(feats)
    assert estimator.n_clusters_ == 2 and nmi(np.repeat([0, 1, 0, 1], 40), labels) == pytest.approx(100.0)
    twin = clone(estimator)
    assert twin.get_params() == estimator.get_params() and not hasattr(twin, "labels_")
    np.testing.assert_array_equal(twin.fit_predict(feats), labels)
    assert twin.set_params(n_clusters=3).fit(feats).n_clusters_ == 3


def test_posterior_argmax_labels():
    P = np.array([[0.9, 0.1, 0.0], [0.2, 0.0, 0.8], [0.1, 0.0, 0.9]])
    est = PosteriorArgmax()
    assert est.fit_predict({"vade_posterior": P}).tolist() == [0, 1, 1]  # ids without gaps
    assert est.n_clusters_ == 2 and clone(est).get_params() == {"key": "vade_posterior"}
    with pytest.raises(ValueError, match=r"X lacks feature keys \['vade_posterior'\]"):
        PosteriorArgmax().fit({"audio": P})


# evaluation ----------------------------------------------------------------------------------------------


def test_nmi_is_permutation_invariant_and_scaled_to_100():
    assert nmi([0, 0, 1, 1], [5, 5, 3, 3]) == pytest.approx(100.0)
    assert nmi([0, 0, 1, 1], [0, 1, 0, 1]) == pytest.approx(0.0)


def test_hungarian_map_one_to_one_then_majority():
    truth = np.array([0, 0, 0, 1, 1, 2, 2, 2])
    clusters = np.array([2, 2, 3, 0, 0, 1, 1, 1])  # cluster 3 is a leftover piece of class 0
    m = HungarianMap().fit(truth, clusters, n_classes=3)
    assert m.mapping_.tolist() == [1, 2, 0, 0]
    np.testing.assert_array_equal(m.transform(clusters), truth)
    with pytest.raises(ValueError, match="cluster id 7 was not seen"):
        m.transform([7])


def test_majority_map_names_a_split_class_twice_and_a_joined_one_once():
    """WH's failure in small: class 0 split over clusters 0 and 1, classes 1 and 2 joined in cluster 2. The
    one-to-one map must name cluster 1 something other than class 0; the majority map names it class 0."""
    truth = np.array([0, 0, 0, 0, 0, 0, 1, 1, 1, 2, 2])
    clusters = np.array([0, 0, 0, 1, 1, 1, 2, 2, 2, 2, 2])
    m = HungarianMap().fit(truth, clusters, n_classes=3)
    assert m.majority_.tolist() == [0, 0, 1]
    assert sorted(m.mapping_.tolist()) == [0, 1, 2] and m.mapping_[2] == 1
    assert (m.majority_[clusters] == truth).mean() > (m.transform(clusters) == truth).mean()


def test_anchor_frames_keep_an_outlier_sequence_from_taking_a_cluster():
    rng = np.random.default_rng(0)
    # two terrains in long runs, and a 5-frame burst far from both (a stop, say) between them
    za = np.concatenate([rng.normal(0, 0.2, (60, 2)), rng.normal(30, 0.2, (5, 2)), rng.normal(3, 0.2, (60, 2)),
                         rng.normal(0, 0.2, (60, 2)), rng.normal(3, 0.2, (60, 2))])
    truth = np.r_[[0] * 60, [0] * 5, [1] * 60, [0] * 60, [1] * 60]
    feats = {"audio": za, "visual": za}
    plain = FeatureSwitchingClustering(2, n_sequence_components=3).fit(feats)
    assert plain.n_sequences_ == 5 and nmi(truth, plain.labels_) < 20  # the burst took one of the two clusters
    anchored = FeatureSwitchingClustering(2, n_sequence_components=3, anchor_frames=20).fit(feats)
    assert anchored.labels_[60:65].tolist() == [anchored.labels_[65]] * 5  # the burst (at 30) joined the nearer terrain (at 3)
    assert nmi(truth[np.r_[0:60, 65:245]], anchored.labels_[np.r_[0:60, 65:245]]) == pytest.approx(100.0)


@pytest.mark.parametrize("scale", ["none", "median", "rank"])
def test_distance_scale_reproduces_the_matrix_scaling_with_ties(scale):
    from terrain.clustering.affinity import DistanceScale, pairwise_distances

    X = np.round(np.random.default_rng(0).standard_normal((40, 2)), 1)  # quantised: many tied distances
    fitted = DistanceScale(scale).fit(X)
    np.testing.assert_array_equal(fitted.transform(cdist(X, X), same_rows=True), pairwise_distances(X, scale))
    # rows against the reference set: the matrix's rows, except that the diagonal is not forced to 0
    off = ~np.eye(40, dtype=bool)[5:9]
    np.testing.assert_array_equal(fitted.transform(cdist(X[5:9], X))[off], pairwise_distances(X, scale)[5:9][off])


def test_eq3_over_a_bounded_set_of_sequences():
    """More sequences than max_sequences: only the longest enter eq. 3 (the others join their nearest cluster),
    and the labels are no worse against the truth than unbounded (here they are better: the many short noisy
    sequences no longer take clusters of their own)."""
    from terrain.clustering.metrics import nmi

    rng = np.random.default_rng(0)
    terrain = np.repeat(rng.integers(0, 3, 60), rng.integers(10, 40, 60))
    X = {"audio": np.eye(3)[terrain] + 0.45 * rng.standard_normal((len(terrain), 3)),
         "visual": np.eye(3)[terrain] + 0.45 * rng.standard_normal((len(terrain), 3))}
    for anchor_frames in (0, 3):
        kw = dict(n_clusters=3, components_per_cluster=3, scale="median", anchor_frames=anchor_frames)
        full = FeatureSwitchingClustering(**kw).fit(X)
        capped = FeatureSwitchingClustering(**kw, max_sequences=full.n_sequences_ // 3).fit(X)
        assert full.n_reference_sequences_ == full.n_sequences_ > 300
        assert capped.n_reference_sequences_ == full.n_sequences_ // 3 and capped.n_clusters_ == 3
        assert nmi(terrain, capped.labels_) >= nmi(terrain, full.labels_) - 5
    auto = FeatureSwitchingClustering(n_clusters="auto", components_per_cluster=3, max_sequences=50).fit(X)
    assert auto.n_reference_sequences_ == 50 and 2 <= auto.n_clusters_ <= 10


def test_join_nearest_picks_the_cluster_closest_on_average_in_any_block_size():
    """The join beyond the bounded set: each row takes the cluster whose anchors it is closest to *on average*
    (a sum instead of a mean would pull rows to the biggest cluster), whatever the block size."""
    from terrain.clustering.agglomerative import join_nearest

    rng = np.random.default_rng(0)
    anchors = rng.normal(size=(50, 2))
    anchor_labels = np.r_[np.full(40, 7), np.full(10, 2)]  # uneven clusters, ids not 0..K-1
    rows = rng.normal(size=(300, 2))
    D = cdist(rows, anchors)
    expected = np.where(D[:, anchor_labels == 2].mean(1) < D[:, anchor_labels == 7].mean(1), 2, 7)
    assert 0 < (expected == 2).sum() < len(rows)  # both clusters win somewhere
    for block in (1, 7, 256, 1000):
        joined = join_nearest(lambda r: D[r], np.arange(len(rows)), anchor_labels, block=block)
        np.testing.assert_array_equal(joined, expected)


def test_the_joins_distance_blocks_equal_the_exact_distances():
    """Rows against the anchors use the product form |a|^2 + |b|^2 - 2ab (fast at 100k frames); it must give
    what cdist gives, scaled like the reference matrix, for each modality and in eq. 3's minimum."""
    from terrain.clustering.estimators import _SequenceDistance

    rng = np.random.default_rng(0)
    ma, mv = rng.normal(size=(30, 4)) * 3, rng.normal(size=(30, 6)) + 5
    reference = np.arange(30) < 12
    for scale in ("median", "rank", "none"):
        distance = _SequenceDistance(ma, mv, reference, scale, switching=True)
        rows, cols = np.arange(12, 30), np.flatnonzero(reference)
        da, dv = distance.parts(rows, cols)
        np.testing.assert_allclose(da, distance.audio.transform(cdist(ma[rows], ma[cols])), atol=1e-9)
        np.testing.assert_allclose(dv, distance.visual.transform(cdist(mv[rows], mv[cols])), atol=1e-9)
        np.testing.assert_allclose(distance(rows, cols), np.minimum(da, dv))


def test_the_em_memo_returns_what_a_fresh_fit_would_and_keys_on_content(monkeypatch):
    """The stage's variants share their sequence EM through the memo: a hit must equal a fresh fit, a changed
    parameter or changed data (even in the same array object) must miss, and the caller's copy is its own."""
    from terrain.clustering import mixture

    rng = np.random.default_rng(0)
    X = np.vstack([rng.normal(m, 0.3, (60, 2)) for m in (0.0, 3.0, 6.0)]).astype(np.float32)
    fits = []
    real = mixture._gmm
    monkeypatch.setattr(mixture, "_gmm", lambda *a, **k: fits.append(a[1]) or real(*a, **k))
    monkeypatch.setattr(mixture, "_MEMO", type(mixture._MEMO)())
    first = mixture.fit_gmm(X, 3, random_state=1)
    first[:] = -1  # the caller may write into its labels
    again = mixture.fit_gmm(X, 3, random_state=1)
    assert len(fits) == 1 and (again >= 0).all()
    again_copy = again.copy()
    again[:] = -1  # a hit's labels are the caller's too
    np.testing.assert_array_equal(mixture.fit_gmm(X, 3, random_state=1), again_copy)
    mixture._MEMO.clear()
    np.testing.assert_array_equal(again_copy, mixture.fit_gmm(X, 3, random_state=1))  # = a fresh fit
    mixture.fit_gmm(X, 3, random_state=2)
    X[0, 0] += 1.0
    mixture.fit_gmm(X, 3, random_state=1)
    assert len(fits) == 4
    mixture.fit_gmm(X, 3, random_state=None)
    mixture.fit_gmm(X, 3, random_state=None)  # unseeded: never from the memo
    assert len(fits) == 6


def test_em_fit_bound_labels_every_frame_and_changes_nothing_below_it(monkeypatch):
    """Above max_em_frames the EM is fitted on exactly every n-th frame and labels all of them; at or below it,
    on all frames. A bug that returned the sample's labels, took the first rows, or subsampled at the bound
    (changing every small run's pseudo labels) fails here."""
    from terrain.clustering import mixture

    rng = np.random.default_rng(3)
    truth = np.repeat(rng.integers(0, 3, size=60), 50)  # 3,000 frames, 60 stretches of 3 terrain types
    centres = rng.normal(0, 4, size=(3, 4))
    X = {"audio": centres[truth] + rng.normal(0, 0.5, size=(len(truth), 4)),
         "visual": centres[truth] + rng.normal(0, 0.5, size=(len(truth), 4))}
    fitted_on: list[np.ndarray] = []
    real = mixture._gmm
    monkeypatch.setattr(mixture, "_gmm", lambda *a, **k: fitted_on.append(a[0]) or real(*a, **k))
    monkeypatch.setattr(mixture, "_MEMO", type(mixture._MEMO)())
    for make in (lambda **kw: FrameClustering("em", ["audio"], n_clusters=3, **kw),
                 lambda **kw: FeatureSwitchingClustering(3, scale="median", components_per_cluster=2, **kw)):
        for bound, rows in ((None, X["audio"]), (len(truth), X["audio"]), (300, X["audio"][::10])):
            fitted_on.clear()
            labels = make(max_em_frames=bound).fit(X).labels_
            np.testing.assert_array_equal(fitted_on[-1], rows)
            assert len(labels) == len(truth) and nmi(truth, labels) > 95


@pytest.mark.parametrize("decimals", [None, 1])  # continuous distances, and quantised ones with many ties
def test_rank_scaling_beyond_the_table_bound_ranks_other_rows_within_its_error(decimals):
    """A reference set of more than RANK_BINS distances: its own matrix is ranked exactly (rankdata's average for
    ties), other rows' distances by the table of exact ranks, linearly interpolated, within rank_error_ of the
    exact rank; beyond the reference's range exactly (a wrong bin, weight or end shows against the interpolation
    or the exact ranks)."""
    from terrain.clustering.affinity import RANK_BINS, DistanceScale, pairwise_distances

    rng = np.random.default_rng(0)
    ref = rng.standard_normal((300, 4))  # 89,700 off-diagonal distances
    if decimals is not None:
        ref = np.round(ref[:, :2], decimals)
    assert 300 * 299 > RANK_BINS
    fitted = DistanceScale("rank").fit(ref)
    assert 0 < fitted.rank_error_ < (1e-3 if decimals is None else 0.05)
    np.testing.assert_array_equal(fitted.transform(cdist(ref, ref), same_rows=True), pairwise_distances(ref, "rank"))
    rows = np.vstack([rng.standard_normal((50, ref.shape[1])), 10 * rng.standard_normal((5, ref.shape[1])),
                      ref[:1] + 1e-9])
    D = cdist(rows, ref)
    exact = (np.searchsorted(fitted.sorted_, D, "left") + 1 + np.searchsorted(fitted.sorted_, D, "right")) / 2.0
    exact /= len(fitted.sorted_)
    ranks = fitted.transform(D)
    assert np.abs(ranks - exact).max() <= fitted.rank_error_
    inside = (D >= fitted.sorted_[0]) & (D <= fitted.sorted_[-1])
    assert (D > fitted.sorted_[-1]).any()  # both ends exercised (quantised: duplicate rows, the smallest is 0)
    assert (D < fitted.sorted_[0]).any() or fitted.sorted_[0] == 0
    np.testing.assert_array_equal(ranks[~inside], exact[~inside])
    grid = np.linspace(fitted.sorted_[0], fitted.sorted_[-1], RANK_BINS + 1)
    np.testing.assert_allclose(ranks[inside], np.interp(D[inside], grid, fitted.table_ranks_), rtol=0, atol=1e-12)


def test_the_anchors_matrix_is_the_reference_matrix_restricted_to_them():
    """fit() ranks the reference's matrices once and restricts them to the anchors for the merge: that must be
    what the anchors' own block gives (a misaligned index or a rank that depended on the block would differ)."""
    from terrain.clustering.estimators import _SequenceDistance

    rng = np.random.default_rng(1)
    ma, mv = rng.standard_normal((400, 3)), rng.standard_normal((400, 5))
    reference = rng.random(400) < 0.8  # ~320 sequences: ranks beyond the table bound
    distance = _SequenceDistance(ma, mv, reference, "rank", switching=True)
    anchors = np.flatnonzero(reference & (rng.random(400) < 0.5))
    at = np.ix_(*2 * [np.searchsorted(distance.reference, anchors)])
    full = distance.parts(distance.reference, distance.reference)
    for restricted, own in zip((full[0][at], full[1][at]), distance.parts(anchors, anchors)):
        np.testing.assert_array_equal(restricted, own)
