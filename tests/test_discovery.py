"""Discovery diagnostics and mechanisms: scaling for eq. 3, over-segmenting sequences, the camera-wheel lag, the
nuisance presets of the simulator."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from terrain.callbacks import cluster
from terrain.callbacks.pseudo_labels import for_scene
from terrain.clustering import (FeatureSwitchingClustering, estimate_lag, merge_errors, nmi, pairwise_distances,
                                sequence_ceiling_nmi, shift_earlier, visual_share)
from terrain.clustering.affinity import standardise


def _scene_latents(lag: int = 0, visual_scale: float = 1.0, seed: int = 0):
    """Per-frame latents of a route A B A B C ...: vision sees the class of frame t, audio hears that of t - lag."""
    rng = np.random.default_rng(seed)
    truth = np.repeat([0, 1, 0, 2, 1, 2, 0, 1], 60)
    centres_a = np.array([[0.0, 0.0], [4.0, 0.0], [0.0, 4.0]])
    centres_v = visual_scale * np.array([[0.0, 0.0, 3.0], [3.0, 0.0, 0.0], [0.0, 3.0, 0.0]])
    heard = np.r_[np.full(lag, truth[0]), truth[:len(truth) - lag]]
    za = centres_a[heard] + rng.normal(0, 0.3, (len(truth), 2))
    zv = centres_v[truth] + rng.normal(0, 0.3 * visual_scale, (len(truth), 3))
    return truth, {"audio": za, "visual": zv}


def test_sequence_ceiling_is_the_best_merge_of_the_sequences():
    truth = np.repeat([0, 1, 0, 1], 10)
    assert sequence_ceiling_nmi(truth, np.repeat([0, 1, 2, 3], 10)) == pytest.approx(100.0)
    mixed = np.r_[np.zeros(15, int), np.ones(25, int)]  # sequence 0 takes 5 frames of class 1
    assert sequence_ceiling_nmi(truth, mixed) == pytest.approx(nmi(truth, np.r_[np.zeros(15, int), np.ones(25, int)]))


def _or_trap_scene():
    """Runs A1 B C A2 B C (50 frames each): B and C sound alike (audio 0.1 apart) but look apart (10), A's two
    runs are 0.5 apart in both. Eq. 3's minimum joins B with C before A's runs; the concatenation does not."""
    rng = np.random.default_rng(0)
    runs = [("A1", 0), ("B", 1), ("C", 2), ("A2", 0), ("B", 1), ("C", 2)]
    audio = {"A1": (0.0, 0.0), "A2": (0.5, 0.0), "B": (5.0, 0.0), "C": (5.1, 0.0)}
    visual = {"A1": (0.0, 0.0), "A2": (0.5, 0.0), "B": (10.0, 0.0), "C": (20.0, 0.0)}
    truth = np.repeat([c for _, c in runs], 50)
    X = {key: np.repeat([means[r] for r, _ in runs], 50, axis=0) + rng.normal(0, 0.01, (len(truth), 2))
         for key, means in (("audio", audio), ("visual", visual))}
    return truth, X


def test_true_run_merge_is_the_merge_of_the_true_runs():
    """fit(sequences=truth) takes the truth's runs as the sequences (no EM); true_run_merge_nmi scores that merge,
    so a merge rule that joins two terrains even given pure sequences (eq. 3's minimum on a scene where each
    modality confuses another pair) shows below 100 while the concatenation's is 100. A consensus is scored by its
    first member's merge; a clusterer without eq. 3 has none."""
    from sklearn.exceptions import NotFittedError

    from terrain.clustering import ConsensusClustering, FrameClustering, sequence_ids, true_run_merge_nmi

    truth, X = _or_trap_scene()
    switching = FeatureSwitchingClustering(3, components_per_cluster=5).fit(X, sequences=truth)
    assert switching.audio_labels_ is None
    assert switching.sequence_ids_.tolist() == sequence_ids(truth).tolist() == np.repeat(np.arange(6), 50).tolist()
    runs = switching.sequence_labels_
    assert runs[1] == runs[2] == runs[4] == runs[5] and len({runs[0], runs[3], runs[1]}) == 3  # B+C; A split
    merged = true_run_merge_nmi(FeatureSwitchingClustering(3, components_per_cluster=5).fit(X), X, truth)
    assert merged == pytest.approx(nmi(truth, switching.labels_)) and merged < 70  # 64.7
    concat = FeatureSwitchingClustering(3, switching=False, components_per_cluster=5).fit(X)
    assert true_run_merge_nmi(concat, X, truth) == pytest.approx(100.0)
    with pytest.raises(NotFittedError):
        true_run_merge_nmi(FeatureSwitchingClustering(3), X, truth)
    # per drive: a run that continues across two drives is two sequences
    drives = np.repeat([0, 1], 150)
    too_few = r"only 2 sequences to merge into n_clusters=3: .*\(the given sequences are too few\)"
    with pytest.warns(UserWarning, match=too_few):
        per_drive = FeatureSwitchingClustering(3).fit(X, recording_ids=drives, sequences=np.zeros(300, int))
    assert per_drive.n_sequences_ == 2
    consensus = ConsensusClustering(FeatureSwitchingClustering(switching=False), n_clusters=3,
                                    components_per_cluster=[1, 2], n_seeds=1).fit(X)
    assert true_run_merge_nmi(consensus, X, truth) == pytest.approx(100.0)
    assert true_run_merge_nmi(FrameClustering("kmeans", ["audio"], 3), X, truth) is None
    with pytest.raises(ValueError, match="sequences has 299 entries for 300 frames"):
        FeatureSwitchingClustering(3).fit(X, sequences=truth[:-1])
    with pytest.raises(ValueError, match="sequences must be integers, got float64"):
        FeatureSwitchingClustering(3).fit(X, sequences=truth.astype(float))


def test_visual_share_shows_which_modality_decides_eq3():
    """At 10x the audio's scale vision never decides the raw minimum; every scaling brings it back into play."""
    truth, feats = _scene_latents(visual_scale=10.0)
    seq = np.repeat(np.arange(8), 60)
    ma = np.stack([feats["audio"][seq == s].mean(0) for s in range(8)])
    mv = np.stack([feats["visual"][seq == s].mean(0) for s in range(8)])
    assert visual_share(pairwise_distances(ma), pairwise_distances(mv)) == 0.0
    for scale in ("median", "rank"):
        assert 0.2 < visual_share(pairwise_distances(ma, scale), pairwise_distances(mv, scale)) < 0.8
    za, zv = standardise(feats["audio"]), standardise(feats["visual"])
    ma = np.stack([za[seq == s].mean(0) for s in range(8)])
    mv = np.stack([zv[seq == s].mean(0) for s in range(8)])
    assert 0.2 < visual_share(pairwise_distances(ma), pairwise_distances(mv)) < 0.8
    fitted = FeatureSwitchingClustering(3, scale="none").fit(feats)
    assert fitted.visual_share_ == visual_share(*[pairwise_distances(
        np.stack([z[fitted.sequence_ids_ == s].mean(0) for s in range(fitted.n_sequences_)]))
        for z in (feats["audio"], feats["visual"])])


@pytest.mark.parametrize("confused", ["audio", "visual"])
def test_merge_errors_name_the_modality_that_joined_two_terrains(confused):
    """Terrains 1 and 2 sound alike (or look alike); each stretch is its own sequence (joint proposal), so eq. 3's
    minimum joins their sequences through the confused modality: the wrong merges must be put on it, and their
    share is exact (pairs i < j, frames x frames). A swapped comparison, pairs within one sequence, unweighted
    pairs or sequences indexed by position instead of by the reference set fail here."""
    rng = np.random.default_rng(1)
    lengths = np.array([60, 40, 80, 50, 70, 30, 90, 60, 45])
    stretch = np.array([0, 1, 2, 0, 2, 1, 0, 1, 2])
    truth = np.repeat(stretch, lengths)
    distinct = np.array([[0.0, 0.0], [4.0, 0.0], [0.0, 4.0]])
    alike = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 0.0]])
    centres = {"audio": alike if confused == "audio" else distinct, "visual": alike if confused == "visual" else distinct}
    feats = {k: c[truth] + rng.normal(0, 0.3, (len(truth), 2)) for k, c in centres.items()}
    # 2 clusters for 3 terrains: one wrong merge is forced, and the confused modality offers it
    model = FeatureSwitchingClustering(2, scale="median", proposal="audio_visual", n_sequence_components=3).fit(feats)
    assert model.n_sequences_ == 9 and np.array_equal(model.sequence_ids_, np.repeat(np.arange(9), lengths))
    rows, da, dv = model.reference_distances()
    errors = merge_errors(truth, model.sequence_ids_, model.sequence_labels_, da, dv, rows)
    joined = model.sequence_labels_[:, None] == model.sequence_labels_[None, :]
    w = np.outer(lengths, lengths) * np.triu(np.ones((9, 9)), k=1)
    wrong = joined & (stretch[:, None] != stretch[None, :])
    assert wrong.sum() > 0
    assert errors["wrong_merge_pairs"] == pytest.approx((w * wrong).sum() / w.sum())
    assert errors["wrong_merge_visual_share"] == (1.0 if confused == "visual" else 0.0)
    logged = cluster(feats, model, {}, truth, 3).metrics  # and every run logs them (cluster/wrong_merge_pairs ...)
    assert logged["wrong_merge_visual_share"] == errors["wrong_merge_visual_share"]
    assert {"wrong_merge_pairs", "wrong_split_pairs"} <= set(logged)
    # only the 5 longest sequences in eq. 3's matrix: the pairs counted are theirs, found by index
    capped = FeatureSwitchingClustering(2, scale="median", proposal="audio_visual", n_sequence_components=3,
                                        max_sequences=5).fit(feats)
    rows, da, dv = capped.reference_distances()
    assert sorted(rows) == sorted(np.argsort(-lengths, kind="stable")[:5])
    w = np.outer(lengths[rows], lengths[rows]) * np.triu(np.ones((5, 5)), k=1)
    wrong = (capped.sequence_labels_[rows][:, None] == capped.sequence_labels_[rows][None, :]) & \
        (stretch[rows][:, None] != stretch[rows][None, :])
    capped_errors = merge_errors(truth, capped.sequence_ids_, capped.sequence_labels_, da, dv, rows)
    assert capped_errors["wrong_merge_pairs"] == pytest.approx((w * wrong).sum() / w.sum())
    assert da.shape == (5, 5)


def test_merge_errors_refuse_mismatched_inputs():
    with pytest.raises(ValueError, match="do not match 3 sequences"):
        merge_errors([0, 1, 1], [0, 1, 2], [0, 1, 1], np.zeros((2, 2)), np.zeros((2, 2)), sequences=[0, 1, 2])
    with pytest.raises(ValueError, match="2 sequence labels for 3 sequences"):
        merge_errors([0, 1, 1], [0, 1, 2], [0, 1], np.zeros((3, 3)), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="differ in length"):
        merge_errors([0, 1], [0, 1, 2], [0, 1, 1], np.zeros((3, 3)), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="distinct indices"):
        merge_errors([0, 1, 1], [0, 1, 2], [0, 1, 1], np.zeros((2, 2)), np.zeros((2, 2)), sequences=[0, 0])
    with pytest.raises(ValueError, match="must be non-negative"):  # through sequence_class_table's one check
        merge_errors([0, 1, 1], [0, -1, 1], [0, 1], np.zeros((2, 2)), np.zeros((2, 2)))


def test_more_components_per_cluster_over_segment():
    truth, feats = _scene_latents()
    one = FeatureSwitchingClustering(3, components_per_cluster=1, random_state=0).fit(feats)
    three = FeatureSwitchingClustering(3, components_per_cluster=3, n_init=2, random_state=0).fit(feats)
    assert len(np.unique(three.audio_labels_)) > len(np.unique(one.audio_labels_)) == 3
    assert three.n_sequences_ >= one.n_sequences_
    assert FeatureSwitchingClustering(3, n_sequence_components=2, components_per_cluster=5).fit(feats) \
        .audio_labels_.max() < 2  # an explicit count wins


def test_lag_is_estimated_and_compensated():
    truth, feats = _scene_latents(lag=25)
    est = estimate_lag(feats["audio"], feats["visual"], max_lag=60, n_clusters=3)
    assert abs(est.frames - 25) <= 1 and est.gain > 10 and len(est.curve) == 61
    np.testing.assert_array_equal(shift_earlier(feats["audio"], 25)[:-25], feats["audio"][25:])
    blind = FeatureSwitchingClustering(3, scale="zscore").fit(feats)
    aligned = FeatureSwitchingClustering(3, scale="zscore", lag_frames="auto").fit(feats)
    assert abs(aligned.lag_frames_ - 25) <= 1
    assert nmi(truth, aligned.labels_) > nmi(truth, blind.labels_) + 5


def test_a_lag_estimate_at_the_search_bound_is_not_applied():
    """The camera leads by 25 frames but the search stops at 20: the agreement still rises at the bound, which is
    then no estimate (applied, it shifted Playground s0's whole route by 3 s and cost 69 NMI): lag 0 and a warning
    that names the bound and the setting to raise."""
    truth, feats = _scene_latents(lag=25)
    with pytest.warns(UserWarning, match=r"search bound \(20 frames\).*max_lag_frames"):
        est = estimate_lag(feats["audio"], feats["visual"], max_lag=20, n_clusters=3)
    assert est.frames == 0 and est.gain == 0.0 and int(np.argmax(est.curve)) == 20 and est.at_search_bound
    with pytest.warns(UserWarning, match="search bound"):
        fitted = FeatureSwitchingClustering(3, scale="median", lag_frames="auto", max_lag_frames=20).fit(feats)
    assert fitted.lag_frames_ == 0 and fitted.lag_at_search_bound_  # what lag_diagnose and the callback report
    from terrain.callbacks.pseudo_labels import cluster
    with pytest.warns(UserWarning, match="search bound"):
        logged = cluster(feats, FeatureSwitchingClustering(None, scale="median", lag_frames="auto", max_lag_frames=20),
                         {}, truth, 3).metrics
    assert logged["lag_at_search_bound"] == 1.0 and logged["lag_frames"] == 0.0  # cluster/lag_at_search_bound
    fixed = cluster(feats, FeatureSwitchingClustering(None, scale="median", lag_frames=0), {}, truth, 3).metrics
    assert "lag_at_search_bound" not in fixed and "lag_gain" not in fixed  # no estimate: nothing refused
    assert not estimate_lag(feats["audio"], feats["visual"], max_lag=40, n_clusters=3).at_search_bound


def test_a_consensus_estimates_the_lag_once_and_every_member_applies_it():
    """The lag is the platform's: members that estimated it each with their own seed could disagree and cut the
    consensus's segments at different offsets. The first member estimates it; all apply that one value, and the
    consensus reports it (cluster/lag_frames)."""
    from terrain.clustering import ConsensusClustering

    truth, feats = _scene_latents(lag=25)
    consensus = ConsensusClustering(FeatureSwitchingClustering(scale="median", lag_frames="auto"), 3,
                                    components_per_cluster=[1, 2], n_seeds=2, min_cluster_share=0.0).fit(feats)
    assert abs(consensus.lag_frames_ - 25) <= 1 and consensus.lag_gain_ > 10
    assert {m.lag_frames_ for m in consensus.members_} == {consensus.lag_frames_}
    blind = ConsensusClustering(FeatureSwitchingClustering(scale="median"), 3, components_per_cluster=[1, 2],
                                n_seeds=2, min_cluster_share=0.0).fit(feats)
    assert blind.lag_frames_ == 0 and nmi(truth, consensus.labels_) > nmi(truth, blind.labels_) + 5
    assert not consensus.lag_at_search_bound_
    with pytest.warns(UserWarning, match="search bound"):  # a refusal is the first member's, reported as the consensus's
        bounded = ConsensusClustering(FeatureSwitchingClustering(scale="median", lag_frames="auto", max_lag_frames=20),
                                      3, components_per_cluster=[1, 2], n_seeds=2, min_cluster_share=0.0).fit(feats)
    assert bounded.lag_at_search_bound_ and {m.lag_frames_ for m in bounded.members_} == {0}


def test_a_run_logs_the_visual_choice_and_each_candidates_agreement():
    """visual_selection="agreement" with lag_frames="auto" on latents with a known lead: the statistics group
    120-frame stretches that are no terrain (looks), so z_visual alone is chosen, with the lead recovered; the
    run logs each candidate's agreement and the chosen side's size, a run without the choice neither (catches a
    metric of another candidate or a choice logged where none was made). Bad lags for the agreement are refused
    by name."""
    from terrain.clustering.lag import agreement_curve

    truth, feats = _scene_latents(lag=25)
    looks = (np.arange(len(truth)) // 120) % 2
    feats["image_stats"] = 3.0 * looks[:, None] + np.random.default_rng(1).normal(0, 0.05, (len(truth), 3))
    estimator = FeatureSwitchingClustering(None, scale="median", lag_frames="auto", max_lag_frames=40,
                                           visual_selection="agreement", visual_keys=["visual", "image_stats"])
    metrics = cluster(feats, estimator, {}, truth, 3).metrics
    fitted = for_scene(estimator, 3).fit(feats)
    assert fitted.visual_keys_ == ("visual",) and abs(fitted.lag_frames_ - 25) <= 1
    assert fitted.lag_frames_ == estimate_lag(feats["audio"], feats["visual"], 40, 3).frames
    assert metrics["visual_descriptors"] == 1.0 and metrics["lag_frames"] == fitted.lag_frames_
    assert metrics["visual_agreement_visual"] == pytest.approx(fitted.visual_agreement_["visual"])
    assert metrics["visual_agreement_visual"] > metrics["visual_agreement_visual_image_stats"] + 20
    assert "visual_descriptors" not in cluster(feats, FeatureSwitchingClustering(None), {}, truth, 3).metrics
    with pytest.raises(ValueError, match="lags is empty"):
        agreement_curve(feats["audio"], feats["visual"], [], 3)
    with pytest.raises(ValueError, match=r"lags must be whole numbers of frames, got \[2.5\]"):
        agreement_curve(feats["audio"], feats["visual"], [2.5], 3)
    with pytest.raises(ValueError, match=r"lag_frames=300 with visual_selection='agreement' must be under half the "
                                         r"longest recording \(480 frames\)"):
        FeatureSwitchingClustering(3, lag_frames=300, visual_selection="agreement",
                                   visual_keys=["visual", "image_stats"]).fit(feats)
    with pytest.raises(ValueError, match=r"every lag must be in \[0, n_frames / 2\) = \[0, 240\) \(longest "
                                         r"recording\), got 0\.\.240"):
        agreement_curve(feats["audio"], feats["visual"], range(241), 3)


@pytest.mark.parametrize("full, alone, chosen, applied, warned", [
    ((10, 80.0, False), (25, 40.0, False), ("visual", "image_stats"), 10, False),
    ((0, 30.0, True), (25, 90.0, False), ("visual",), 25, False),  # the refused estimate is not the applied one
    ((0, 95.0, True), (25, 40.0, False), ("visual", "image_stats"), 0, True),
], ids=["full-side-lag", "unchosen-refusal-untold", "chosen-refusal-told"])
def test_the_applied_lag_and_its_warning_are_the_chosen_sides(monkeypatch, full, alone, chosen, applied, warned):
    """Each candidate side estimates its own lag (here a stand-in estimate per side: (lag, agreement at it,
    refused at the bound)). The applied lag is the chosen side's, and a refusal at the search bound is told only
    where it is the applied estimate's. Catches the first candidate's lag applied with another side, and a
    warning of a side that was not chosen."""
    import warnings

    import terrain.clustering.estimators as estimators
    from terrain.clustering.lag import LagEstimate

    def stand_in(audio, visual, max_lag, n_clusters, random_state=0, blocks=None, warn=True, audio_labels=None):
        frames, agreement, refused = full if visual.shape[1] == 6 else alone
        curve = np.zeros(max_lag + 1)
        curve[frames] = agreement
        return LagEstimate(frames, agreement - curve[0], curve, refused)

    monkeypatch.setattr(estimators, "estimate_lag", stand_in)
    truth, feats = _scene_latents()
    feats["image_stats"] = np.random.default_rng(1).normal(size=(len(truth), 3))
    estimator = FeatureSwitchingClustering(3, scale="median", lag_frames="auto", max_lag_frames=40,
                                           visual_selection="agreement", visual_keys=["visual", "image_stats"])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fitted = estimator.fit(feats)
    told = [w for w in caught if "search bound (40 frames)" in str(w.message)]
    assert fitted.visual_keys_ == chosen and fitted.lag_frames_ == applied
    assert fitted.lag_at_search_bound_ == warned and len(told) == int(warned)
    assert fitted.visual_agreement_ == {"visual+image_stats": full[1], "visual": alone[1]}


@pytest.mark.slow
def test_lag_of_a_synthetic_scene_with_a_known_lead_is_recovered():
    """The simulator's camera sees the floor 0.71 m ahead of the wheel; at a constant 0.8 m/s that is 26.6 frames.
    The estimate uses only the scene's own features (MFCCs and the crops' colour statistics)."""
    from terrain.datamodules.features import FeatureConfig, mfcc_per_frame
    from terrain.synthetic import AUDIO_RATE, FPS, simulate_split
    from terrain.synthetic.nuisance import NUISANCES
    from terrain.synthetic.route import CAMERA_NEAR_M, FRAME_H, M_PER_PX

    layout = [{"cls": c, "length": 3.0} for c in [0, 1, 2, 0, 2, 1, 0, 1, 2] * 2]
    speed, n = 0.8, 900
    route, audio, frames = simulate_split(("Tile", "Carpet", "Linoleum"), n, (3.0, 3.0), 0, "lag", "train",
                                          layout=layout, speed=speed, nz=NUISANCES["paper"])
    images = np.stack([f for f, _ in frames]).astype(np.float32)
    visual = np.concatenate([images.mean((1, 2)), images.std((1, 2))], axis=1)
    mfcc = mfcc_per_frame(audio, AUDIO_RATE, n, FPS, FeatureConfig())
    lead = (CAMERA_NEAR_M + FRAME_H * M_PER_PX / 2) / speed * FPS
    est = estimate_lag(standardise(mfcc), standardise(visual), max_lag=90, n_clusters=3)
    assert abs(est.frames - lead) <= 3, (est.frames, lead)


def test_synthetic_scene_records_its_lag_ceiling(tiny_scene):
    """scene.yaml's lag ceiling is the NMI of the terrain under the wheel against the camera's labels."""
    from terrain.synthetic import SCENE_CLASSES, SIZES, simulate_split

    meta = yaml.safe_load((tiny_scene / "scene.yaml").read_text())["synthetic"]
    assert meta["nuisance"] == "hard" and set(meta["lag_ceiling_nmi"]) == {"train", "test"}
    route, _, frames = simulate_split(SCENE_CLASSES["GHC"], 150, SIZES["tiny"]["segment_m"], 0, "GHC", "test")
    camera = [route.segments[s].cls for _, s in frames]
    wheel = [route.segments[s].cls for s in route.frame_wheel_segment]
    assert meta["lag_ceiling_nmi"]["test"] == pytest.approx(nmi(camera, wheel))
    assert meta["lag_ceiling_nmi"]["test"] < 90  # the wheel is behind the camera: a real cap
    assert meta["camera_lag_frames"]["test"] == route.camera_lag_frames()
    from terrain.datamodules.scene import read_scene_info
    assert read_scene_info(tiny_scene).camera_lag_frames == meta["camera_lag_frames"]


def test_true_lag_of_a_scene_without_the_field_comes_from_its_route(tiny_scene, tmp_path):
    """Scenes written before scene.yaml recorded camera_lag_frames get it from their route, simulated again."""
    import shutil
    from terrain.synthetic import true_camera_lag_frames

    old = tmp_path / "old"
    shutil.copytree(tiny_scene, old)
    meta = yaml.safe_load((old / "scene.yaml").read_text())
    recorded = meta["synthetic"].pop("camera_lag_frames")
    del meta["synthetic"]["nuisance"]  # scenes from before the nuisance presets: the hard generator
    (old / "scene.yaml").write_text(yaml.safe_dump(meta))
    assert {s: true_camera_lag_frames(old, s) for s in ("train", "test")} == recorded
    meta["synthetic"]["generator_version"] = 0
    (old / "scene.yaml").write_text(yaml.safe_dump(meta))
    with pytest.raises(ValueError, match=r"old/scene.yaml: written by generator version 0, this is version 1"):
        true_camera_lag_frames(old, "train")
    del meta["synthetic"]
    (old / "scene.yaml").write_text(yaml.safe_dump(meta))
    assert true_camera_lag_frames(old, "train") is None  # a recorded scene: no true lag


def test_split_route_is_the_route_the_scene_was_written_from(tiny_scene):
    """bench/latent_factors.py reads speed and segments from the route simulated again: it must be the route of
    the written frames (the camera's labels are the segments at the image centre), not another draw."""
    import csv

    from terrain.synthetic import split_route

    info = yaml.safe_load((tiny_scene / "scene.yaml").read_text())
    for split in ("train", "test"):
        with open(tiny_scene / split / "labels.csv", newline="") as f:
            written = [row["label"] for row in csv.DictReader(f)]
        route = split_route(tiny_scene, split)
        seen = route.frame_camera_segment
        assert len(route.frame_speed) == len(written) == info["synthetic"]["frames"][split]
        assert [info["classes"][route.segments[s].cls] for s in seen] == written
        assert len({route.segments[s].cls for s in seen}) > 1  # a route of one terrain would pass any seed


def test_test_frames_of_a_look_the_train_split_lacks_are_marked(monkeypatch, tmp_path):
    """A test frame is "unseen" when none of the given train frames shows its terrain in the same look: a class
    seen in another look, a look seen under another class, a look on the train route's floor beyond the camera's
    last frame, or one only in train frames left out (the classifier's validation block) do not count as seen."""
    import terrain.synthetic.scene as scene
    from terrain.synthetic import Route, Segment, looks_unseen_in_train
    from terrain.synthetic.route import CAMERA_LEAD_M

    def route(layout, n):  # (cls, look, metres) per segment, the image centre moving 1 m per frame
        segments, start = [], 0.0
        for cls, look, length in layout:
            segments.append(Segment(cls=cls, look=look, heading_deg=0.0, start_m=start, end_m=start + length))
            start += length
        wheel = np.arange(n, dtype=float) + 0.5 - CAMERA_LEAD_M
        return Route(segments, wheel, np.ones(n), wheel, np.ones(n))

    routes = {"train": route([(0, 0, 2), (1, 1, 2), (0, 2, 10)], 4),  # (0, 2) lies beyond the last frame
              "test": route([(0, 0, 1), (0, 1, 1), (1, 1, 1), (1, 0, 1), (0, 2, 1)], 5)}
    monkeypatch.setattr(scene, "split_route", lambda scene_dir, split: routes[split])
    assert looks_unseen_in_train(tmp_path).tolist() == [False, True, False, True, True]
    assert looks_unseen_in_train(tmp_path, train_frames=[0, 1]).tolist() == [False, True, True, True, True]
    monkeypatch.setattr(scene, "split_route", lambda scene_dir, split: None)
    assert looks_unseen_in_train(tmp_path) is None  # a recorded scene


def test_true_lag_of_a_route_is_the_lead_over_the_speed():
    """At a constant speed the wheel reaches the floor seen at the image centre lead / speed later."""
    from terrain.synthetic.library import CLASS_LIBRARY
    from terrain.synthetic.route import CAMERA_LEAD_M, FPS, make_route

    route = make_route(np.random.default_rng(0), [CLASS_LIBRARY["Tile"], CLASS_LIBRARY["Carpet"]], 300, (3.0, 3.0),
                       speed=0.8)
    assert abs(route.camera_lag_frames() - CAMERA_LEAD_M / 0.8 * FPS) <= 1
    standing = make_route(np.random.default_rng(0), [CLASS_LIBRARY["Tile"], CLASS_LIBRARY["Carpet"]], 30, (3.0, 3.0),
                          speed=0.0)
    assert standing.camera_lag_frames() is None  # the wheel never reaches what the camera saw: no lag to give


def test_cluster_logs_the_lag_error_against_the_true_lag():
    """With the scene's true lag given, a run logs it and how far the applied lag is from it."""
    from terrain.clustering import FrameClustering

    truth, feats = _scene_latents(lag=10)
    metrics = cluster(feats, FeatureSwitchingClustering(3, scale="median", lag_frames=7), {}, truth, 3,
                      true_lag_frames=10).metrics
    assert metrics["true_lag_frames"] == 10 and metrics["lag_error_frames"] == -3
    frames = cluster(feats, FrameClustering("kmeans", ["audio"], 3), {}, truth, 3, true_lag_frames=10).metrics
    assert frames["true_lag_frames"] == 10 and "lag_error_frames" not in frames  # it applies no lag
    assert "true_lag_frames" not in cluster(feats, FeatureSwitchingClustering(3), {}, truth, 3).metrics


def test_paper_nuisance_is_calmer_than_hard():
    from terrain.synthetic import SCENE_CLASSES
    from terrain.synthetic.nuisance import NUISANCES, nuisance
    from terrain.synthetic.route import make_route
    from terrain.synthetic.library import CLASS_LIBRARY

    classes = [CLASS_LIBRARY[c] for c in SCENE_CLASSES["GHC"]]
    stopped = {}
    for name in ("hard", "paper"):
        fractions = []
        for seed in range(4):
            route = make_route(np.random.default_rng(seed), classes, 5400, (4.0, 12.0), nz=NUISANCES[name])
            fractions.append(float((route.frame_speed < 0.05).mean()))
        stopped[name] = np.mean(fractions)
    assert stopped["paper"] < stopped["hard"] / 3
    assert max(nuisance("paper").chatter_level) * 5 < min(nuisance("hard").chatter_level) * 2
    with pytest.raises(ValueError, match="unknown nuisance preset 'calm'; choose one of"):
        nuisance("calm")


def test_joint_proposal_keeps_a_structureless_audio_from_cutting_the_sequences():
    """Audio without terrain information proposes arbitrary sequences (low ceiling); proposing from both latents
    follows vision. The noise is smooth in time, as MFCCs of overlapping 2.8 s windows are (84 frames)."""
    from scipy.ndimage import uniform_filter1d

    truth, feats = _scene_latents()
    noise = uniform_filter1d(np.random.default_rng(1).normal(size=feats["audio"].shape), 84, axis=0)
    feats = {"audio": noise / noise.std(0), "visual": feats["visual"]}
    audio_only = FeatureSwitchingClustering(3, components_per_cluster=2, random_state=0).fit(feats)
    joint = FeatureSwitchingClustering(3, components_per_cluster=2, proposal="audio_visual", random_state=0).fit(feats)
    assert sequence_ceiling_nmi(truth, joint.sequence_ids_) > 90
    assert sequence_ceiling_nmi(truth, audio_only.sequence_ids_) < sequence_ceiling_nmi(truth, joint.sequence_ids_) - 25
    with pytest.raises(ValueError, match="proposal must be one of"):
        FeatureSwitchingClustering(3, proposal="visual_only").fit(feats)


def test_an_outlier_stretch_does_not_take_a_cluster_under_a_share_bound():
    """A stretch that both modalities place far from every terrain (wheel stopped, feet in view) is merged last by
    average linkage, so with K = 2 it takes one of the two clusters and the terrains share the other (NMI ~0).
    With min_cluster_share it holds too little of the frames to be a cluster and joins its nearest one."""
    rng = np.random.default_rng(0)
    truth = np.repeat([0, 1, 0, 1, 0, 1], 150)
    za = np.array([[0.0, 0.0], [3.0, 0.0]])[truth] + rng.normal(0, 0.3, (len(truth), 2))
    zv = np.array([[0.0, 3.0], [3.0, 0.0]])[truth] + rng.normal(0, 0.3, (len(truth), 2))
    odd = slice(200, 240)  # 40 frames inside the first stretch of terrain 1 (4 % of the frames)
    za[odd] += 25.0
    zv[odd] -= 25.0
    X = {"audio": za, "visual": zv}
    kw = dict(scale="median", components_per_cluster=2, n_init=3)  # over-segmented: the sequences are pure
    plain = FeatureSwitchingClustering(2, **kw).fit(X)
    assert sequence_ceiling_nmi(truth, plain.sequence_ids_) == pytest.approx(100.0)
    assert nmi(truth, plain.labels_) < 20 and np.bincount(plain.labels_).min() <= 40
    bounded = FeatureSwitchingClustering(2, **kw, min_cluster_share=0.1).fit(X)
    assert bounded.n_clusters_ == 2 and nmi(truth, bounded.labels_) > 80
    clean = np.ones(len(truth), bool)
    clean[odd] = False
    assert nmi(truth[clean], bounded.labels_[clean]) == pytest.approx(100.0)
    with pytest.raises(ValueError, match=r"min_cluster_share must be in \[0, 1\), got 1.5"):
        FeatureSwitchingClustering(2, min_cluster_share=1.5).fit(X)


def test_share_bound_keeps_the_heaviest_clusters_of_the_coarsest_cut_that_has_them():
    from terrain.clustering.agglomerative import agglomerate

    # three tight groups of 10, 10 and 1 items: K = 2 without a bound splits off the single item
    rng = np.random.default_rng(1)
    pts = np.r_[rng.normal(0, 0.1, 10), rng.normal(5, 0.1, 10), [30.0]][:, None]
    D = np.abs(pts - pts.T)
    assert np.bincount(agglomerate(D, 2)).tolist() in ([20, 1], [1, 20])
    labels = agglomerate(D, 2, weights=np.ones(21), min_cluster_share=0.2)
    assert sorted(np.bincount(labels).tolist()) == [10, 11] and labels[20] == labels[10]  # joins the nearer group
    # weights are frames: no cut has two clusters of 20 % when one item outweighs the rest: the cut at K, said
    with pytest.warns(UserWarning, match=r"no cut of the tree has 2 clusters that heavy.*the plain cut at 2"):
        heavy = agglomerate(D, 2, weights=np.r_[np.ones(20), [100.0]], min_cluster_share=0.2)
    assert len(set(heavy[:20])) == 1 and heavy[20] != heavy[0]
    auto = agglomerate(D, "auto", weights=np.ones(21), min_cluster_share=0.2)  # K = 3 would need the single item
    assert sorted(np.bincount(auto).tolist()) == [10, 11]
    with pytest.warns(UserWarning, match=r"no K in 2..10 gives clusters that heavy; one cluster"):
        assert (agglomerate(D, "auto", weights=np.r_[np.ones(20), [100.0]], min_cluster_share=0.2) == 0).all()
    # a cluster of exactly the share is heavy enough (0.07 x 100 is 7.000000000000001 in floating point): the
    # far item joins the group of 7, instead of a warning and the plain cut [99, 1]
    pts = np.r_[np.zeros(92), np.full(7, 10.0), [100.0]][:, None]
    exact = agglomerate(np.abs(pts - pts.T), 2, min_cluster_share=0.07)
    assert np.bincount(exact).tolist() == [92, 8]


def _pure_noise_audio_scene(seed: int):
    """Three terrains in 30 stretches; vision separates them, the audio is smooth noise (as MFCCs of overlapping
    2.8 s windows are). Returns the generator too, for draws that follow."""
    from scipy.ndimage import uniform_filter1d

    rng = np.random.default_rng(seed)
    truth = np.repeat(rng.integers(0, 3, 30), rng.integers(40, 120, 30))
    zv = 3.0 * np.eye(3)[truth] + rng.normal(0, 0.6, (len(truth), 3))
    za = uniform_filter1d(rng.normal(size=(len(truth), 4)), 84, axis=0)
    return rng, truth, zv, za


@pytest.mark.parametrize("seed, mfcc", [(0, "compressed"), (1, "compressed"), (0, "independent")])
def test_ours_plus_follows_vision_when_the_audio_is_pure_noise(seed, mfcc):
    """Audio without terrain information (smooth noise, as MFCCs of overlapping 2.8 s windows are), and image
    statistics as a second, equally noisy view of the terrain (as statistics of the same frames would be): the
    shipped ours_plus (from conf/train.yaml, the same as experiment=ours_plus) stays within 5 NMI of visual-only
    EM, while the paper's audio-proposed sequences cut across terrains and cost ours 25+ NMI. Catches a proposal
    that lets the statistics' noise cut the sequences (then the noise audio decides the merges: 75.7 for one
    fit of seed 1 before the proposal read z_visual alone) and a consensus that follows its worst member. The
    MFCCs are noise too, z_audio's input (``compressed``: z_audio a linear image of them) or noise of their own
    (``independent``). K-means of a cloud without groups is not stable under such a map, so the audio fallback
    may replace z_audio by the MFCCs in either case (it does in two of these three); the labels must hold either
    way (catches a fallback side that proposes or merges across terrains where z_audio did not)."""
    from pathlib import Path

    from hydra.utils import instantiate
    from omegaconf import OmegaConf
    from scipy.ndimage import uniform_filter1d

    from terrain.clustering import FrameClustering
    from terrain.clustering.affinity import standardise

    rng, truth, zv, za = _pure_noise_audio_scene(seed)
    stats = np.eye(3)[truth] @ rng.normal(size=(3, 12)) + rng.normal(0, 1.0, (len(truth), 12))
    noise = uniform_filter1d(rng.normal(size=(len(truth), 4)), 84, axis=0)
    mfccs = za @ rng.normal(size=(4, 26)) if mfcc == "compressed" else noise @ rng.normal(size=(4, 26))
    X = {"audio": za / za.std(0), "visual": zv, "image_stats": stats, "mfcc": standardise(mfccs)}
    conf = OmegaConf.load(Path(__file__).resolve().parents[1] / "conf" / "train.yaml")
    conf.seed = seed
    plus = instantiate(conf.baselines.ours_plus, n_clusters=3).fit(X)
    ours = instantiate(OmegaConf.load(Path(__file__).resolve().parents[1] / "conf" / "clustering" / "ours.yaml"),
                       n_clusters=3, random_state=seed).fit(X)  # experiment=ours's clustering
    visual = FrameClustering("em", ["visual"], 3, random_state=seed).fit(X)
    assert nmi(truth, plus.labels_) >= nmi(truth, visual.labels_) - 5
    assert nmi(truth, ours.labels_) < nmi(truth, visual.labels_) - 25


def test_a_modality_without_cluster_structure_does_not_decide_eq3():
    """deciders="auto": noise audio (no groups in its frames) is kept out of eq. 3's minimum, so vision alone
    merges, exactly as with deciders="visual"; where both modalities have structure both decide. Catches a gate
    that never closes, one that closes on a modality with structure, and a minimum that still reads the gated
    distance (visual_share_ would then be below 1)."""
    from terrain.clustering.structure import cluster_structure

    _, _, zv, za = _pure_noise_audio_scene(0)
    X = {"audio": za, "visual": zv}
    auto = FeatureSwitchingClustering(3, scale="median", components_per_cluster=3, deciders="auto").fit(X)
    assert auto.deciders_ == "visual" and auto.visual_share_ == 1.0
    assert auto.structure_ == {"audio": cluster_structure(za, 3), "visual": cluster_structure(zv, 3)}
    fixed = FeatureSwitchingClustering(3, scale="median", components_per_cluster=3, deciders="visual").fit(X)
    np.testing.assert_array_equal(auto.labels_, fixed.labels_)
    both = FeatureSwitchingClustering(3, scale="median", components_per_cluster=3).fit(X)
    assert both.deciders_ == "both" and both.visual_share_ < 1.0 and np.isnan(both.structure_["audio"])
    _, feats = _scene_latents()  # both modalities separate the terrains
    assert FeatureSwitchingClustering(3, scale="median", deciders="auto").fit(feats).deciders_ == "both"
    audio_only = FeatureSwitchingClustering(3, scale="median", deciders="audio").fit(feats)
    assert audio_only.visual_share_ == 0.0


def test_consensus_members_share_the_first_members_deciders():
    from terrain.clustering import ConsensusClustering

    _, truth, zv, za = _pure_noise_audio_scene(1)
    consensus = ConsensusClustering(FeatureSwitchingClustering(scale="median", deciders="auto"), 3,
                                    components_per_cluster=[1, 2], n_seeds=2, min_cluster_share=0.0)
    consensus.fit({"audio": za, "visual": zv})
    assert consensus.deciders_ == "visual" and {m.deciders_ for m in consensus.members_} == {"visual"}
    assert [m.deciders for m in consensus.members_[1:]] == ["visual"] * 3  # applied, not measured again
    assert cluster({"audio": za, "visual": zv}, consensus, {}, truth, 3).metrics["structure_audio"] == \
        consensus.structure_["audio"]


@pytest.mark.parametrize("params, message", [
    ({"deciders": "vision"}, r"deciders must be one of \('both', 'audio', 'visual', 'auto'\), got 'vision'"),
    ({"deciders": "visual", "switching": False}, r"deciders='visual' needs switching=True"),
    ({"min_structure_ratio": 1.5}, r"min_structure_ratio must be in \[0, 1\], got 1.5"),
    ({"min_structure_ratio": True}, r"min_structure_ratio must be in \[0, 1\], got True"),
    ({"structure_measure": "bic"},
     r"structure_measure must be one of \('silhouette', 'gain', 'agreement'\), got 'bic'"),
    ({"structure_floor": -0.1}, r"structure_floor must be None or in \[0, 1\], got -0.1"),
    ({"structure_floor": "0.25"}, r"structure_floor must be None or in \[0, 1\], got '0.25'"),
])
def test_bad_deciders_settings_are_refused_before_any_fit(params, message):
    _, feats = _scene_latents()
    with pytest.raises(ValueError, match=message):
        FeatureSwitchingClustering(3, **params).fit(feats)


def test_the_visual_weight_scales_the_visual_distance_eq3_reads():
    """visual_weight multiplies the scaled visual distance before eq. 3's minimum: the matrices the fit read (and
    its diagnostics read) are the unweighted ones times the weight, and a weight large enough lets the audio
    decide a pair that vision joined. Not a number, zero or negative is refused by name."""
    lengths = [20, 20, 20]
    audio = np.repeat([[0.0], [10.0], [4.0]], lengths, axis=0)  # the third run sounds nearer the first
    visual = np.repeat([[0.0], [10.0], [9.0]], lengths, axis=0)  # and looks like the second
    X, runs = {"audio": audio, "visual": visual}, np.repeat(np.arange(3), lengths)
    plain = FeatureSwitchingClustering(2, scale="median").fit(X, sequences=runs)
    heavy = FeatureSwitchingClustering(2, scale="median", visual_weight=10.0).fit(X, sequences=runs)
    _, da, dv = plain.reference_distances()
    _, da10, dv10 = heavy.reference_distances()
    np.testing.assert_allclose(da10, da)
    np.testing.assert_allclose(dv10, 10.0 * dv)
    assert plain.labels_[40] == plain.labels_[20] != plain.labels_[0]  # vision's 1 joins the third to the second
    assert heavy.labels_[40] == heavy.labels_[0] != heavy.labels_[20]  # weighted, the audio's 4 is the minimum
    for bad in (0.0, -1.0, float("nan"), "2"):
        with pytest.raises(ValueError, match=r"visual_weight must be a positive number, got"):
            FeatureSwitchingClustering(2, visual_weight=bad).fit(X, sequences=runs)


def test_cluster_structure_refuses_too_few_rows():
    from terrain.clustering.structure import cluster_structure

    with pytest.raises(ValueError, match=r"cluster_structure needs more than n_clusters=3 rows, got 3"):
        cluster_structure(np.zeros((3, 2)), 3)
    assert cluster_structure(np.ones((20, 2)), 3) == 0.0  # every row alike: no groups
    with pytest.raises(ValueError, match=r"measure must be one of \('silhouette', 'gain', 'agreement'\), got 'gap'"):
        cluster_structure(np.zeros((30, 2)), 3, measure="gap")


def test_the_structure_gate_across_modalities_of_different_widths():
    """A narrow channel without groups (2 strongly correlated columns of Gaussian noise: K-means still finds a
    silhouette of 0.44) beside a wide view with terrain groups under heavy noise (28 columns: silhouette 0.17).
    The silhouette ratio gates the structured view; the gain over a Gaussian reference gates the noise; a floor
    below the view's silhouette keeps it deciding. Catches a reference that is not subtracted or is drawn
    without the frames' covariance (an uncorrelated one leaves the noise a gain of ~0.1), a floor that is ignored,
    and a floor that replaces the ratio instead of bounding it."""
    from terrain.clustering.structure import cluster_structure

    rng = np.random.default_rng(0)
    truth = np.repeat(np.arange(3), 400)
    wide = np.eye(3)[truth] @ rng.normal(0, 0.9, (3, 28)) + rng.normal(size=(len(truth), 28))
    narrow = rng.normal(size=(len(truth), 2)) @ np.linalg.cholesky([[1.0, 0.9], [0.9, 1.0]]).T
    assert cluster_structure(narrow, 3, measure="silhouette") > cluster_structure(wide, 3, measure="silhouette")
    assert cluster_structure(wide, 3, measure="gain") > 0.05
    assert abs(cluster_structure(narrow, 3, measure="gain")) < 0.03
    X = {"audio": narrow, "visual": wide}

    def deciders(**params):
        return FeatureSwitchingClustering(3, scale="median", components_per_cluster=3, deciders="auto",
                                          **params).fit(X).deciders_

    assert deciders(structure_measure="gain", min_structure_ratio=0.45) == "visual"
    assert deciders() == "audio"  # the silhouette ratio alone: 0.17 < 0.6 x 0.44
    assert deciders(structure_floor=0.15) == "both"  # the view's 0.17 is above the floor
    assert deciders(structure_floor=0.25) == "audio"  # below both bounds
    assert deciders(structure_floor=0.25, min_structure_ratio=0.3) == "both"  # below the floor, not the ratio


# The segments of a development consensus (Playground, scene seed 1, lag 22): seven long segments and the slivers
# where the members' boundaries are a few frames apart, each with its vote pattern.
_SLIVER_SEGMENTS = [  # (frames, majority class, the nine members' labels)
    (168, 0, "111111111"),
    (1, 0, "110111101"),
    (2, 0, "110111100"),
    (5, 0, "010111100"),
    (380, 1, "010000100"),
    (5, 1, "010100100"),
    (1, 1, "011100101"),
    (1, 1, "111100101"),
    (4, 0, "111101101"),
    (5, 0, "111111101"),
    (549, 0, "111111111"),
    (2, 1, "111111110"),
    (1, 1, "111111100"),
    (3, 1, "011111100"),
    (2, 1, "010111100"),
    (4, 1, "010101100"),
    (2, 1, "010100100"),
    (207, 1, "010000100"),
    (5, 1, "011000100"),
    (3, 1, "011100100"),
    (5, 0, "011101100"),
    (1, 0, "001101101"),
    (7, 0, "001111011"),
    (375, 0, "101111011"),
    (4, 0, "101011011"),
    (1, 0, "110011001"),
    (2, 0, "110001100"),
    (2, 0, "010001100"),
    (503, 1, "010000100"),
    (2, 0, "010000101"),
    (448, 0, "101111011"),
]


def test_consensus_slivers_do_not_outvote_the_long_segments():
    """Seven of the nine members separate the terrains (the long segments' votes say so), but the slivers between
    their staggered boundaries chain the patterns: counted once each in average linkage they put the longest
    stretch of terrain 0 with terrain 1 (NMI ~33). With ``anchor_frames`` only the long segments are merged and
    the slivers join afterwards."""
    from types import SimpleNamespace

    from terrain.clustering import ConsensusClustering

    frames = np.concatenate([[int(c) for c in votes] * np.ones((n, 1), int) for n, _, votes in _SLIVER_SEGMENTS])
    truth = np.concatenate([np.full(n, cls) for n, cls, _ in _SLIVER_SEGMENTS])
    scores = {}
    for anchor in (0, 30):
        consensus = ConsensusClustering(FeatureSwitchingClustering(), 2, anchor_frames=anchor)
        consensus.members_ = [SimpleNamespace(labels_=frames[:, m]) for m in range(9)]
        scores[anchor] = nmi(truth, consensus._combine().labels_)
    majority = (frames.sum(1) > 4.5).astype(int)  # each frame's majority vote, for reference
    assert scores[0] < 40 and scores[30] > 90 and scores[30] >= nmi(truth, majority) - 5
    # with n_clusters="auto" the anchors must leave room for every K tried: 2 anchors would allow none (one cluster)
    auto = ConsensusClustering(FeatureSwitchingClustering(), "auto", anchor_frames=450, max_clusters=4)
    auto.members_ = [SimpleNamespace(labels_=frames[:, m]) for m in range(9)]
    assert auto._combine().n_clusters_ >= 2
    with pytest.raises(ValueError, match=r"anchor_frames must be a non-negative int, got -1"):
        ConsensusClustering(FeatureSwitchingClustering(), 2, anchor_frames=-1).fit(_scene_latents()[1])


def _audio_that_follows_the_speed(seed: int = 0):
    """The route of _scene_latents with MFCCs that hear the terrain (and a little of the speed), a z_visual that
    holds little terrain (as on Playground), and two draws of z_audio: one compresses the MFCCs (a linear image
    of them, plus noise), the other follows the platform's speed (fast and slow stretches of 100 frames, out of
    step with the terrain) and keeps little terrain, as the reported Playground seed 1's audio VAE did."""
    rng = np.random.default_rng(seed)
    truth, feats = _scene_latents(visual_scale=0.1, seed=seed)
    feats["visual"] += rng.normal(0, 0.5, feats["visual"].shape)
    fast = (np.arange(len(truth)) // 100) % 2
    mfcc = np.c_[feats["audio"], 0.5 * fast] + rng.normal(0, 0.3, (len(truth), 3))
    kept = mfcc @ rng.normal(size=(3, 4)) + rng.normal(0, 0.1, (len(truth), 4))
    lost = np.c_[6.0 * fast, 0.1 * feats["audio"]] + rng.normal(0, 0.3, (len(truth), 3))
    return truth, feats["visual"], mfcc, kept, lost


def test_the_mfccs_replace_a_z_audio_that_lost_their_groups():
    """audio_fallback_keys=["mfcc"]: a z_audio whose K-means groups are its input's keeps its place (the fit is
    the default one), a z_audio that follows the speed instead gives way to the MFCCs in every audio step (the fit
    is audio_keys=["mfcc"]'s, and finds the terrain the lost z_audio cannot); in a consensus the first member
    chooses and every member reads the chosen side, as do the candidate visual sides; a run logs the agreement and
    the choice. Catches a fallback that never fires, one that fires on a good z_audio, a choice made per member,
    a visual selection measured against the replaced side, and a metric that says the wrong side."""
    from terrain.clustering import ConsensusClustering

    truth, zv, mfcc, kept, lost = _audio_that_follows_the_speed()
    kw = dict(scale="median", proposal="audio_visual", deciders="auto", components_per_cluster=2)
    fallback = dict(audio_fallback_keys=["mfcc"], min_audio_agreement=50)
    good = FeatureSwitchingClustering(3, **kw, **fallback).fit({"audio": kept, "visual": zv, "mfcc": mfcc})
    plain = FeatureSwitchingClustering(3, **kw).fit({"audio": kept, "visual": zv})
    assert not good.audio_fallback_ and good.audio_keys_ == ("audio",) and good.audio_agreement_ >= 50
    np.testing.assert_array_equal(good.labels_, plain.labels_)
    X = {"audio": lost, "visual": zv, "mfcc": mfcc}
    swapped = FeatureSwitchingClustering(3, **kw, **fallback).fit(X)
    on_mfcc = FeatureSwitchingClustering(3, audio_keys=["mfcc"], **kw).fit(X)
    stays = FeatureSwitchingClustering(3, **kw).fit(X)
    assert swapped.audio_fallback_ and swapped.audio_keys_ == ("mfcc",) and swapped.audio_agreement_ < 20
    np.testing.assert_array_equal(swapped.labels_, on_mfcc.labels_)
    assert swapped.structure_ == on_mfcc.structure_
    assert nmi(truth, swapped.labels_) > nmi(truth, stays.labels_) + 20
    consensus = ConsensusClustering(FeatureSwitchingClustering(**kw, **fallback), 3, components_per_cluster=[1, 2],
                                    n_seeds=2, min_cluster_share=0.0).fit(X)
    assert consensus.audio_fallback_ and consensus.audio_keys_ == ("mfcc",)
    assert {m.audio_keys_ for m in consensus.members_} == {("mfcc",)}
    assert consensus.audio_agreement_ == consensus.members_[0].audio_agreement_
    # the others apply the first member's choice: they neither measure nor fall back themselves
    assert all(m.get_params()["audio_fallback_keys"] is None and np.isnan(m.audio_agreement_)
               for m in consensus.members_[1:])
    # the candidate visual sides (bench/visual_descriptors) are measured against the side the fit reads
    chooser = dict(kw, lag_frames="auto", max_lag_frames=20, visual_selection="agreement",
                   visual_keys=["visual", "image_stats"])
    X_stats = {**X, "image_stats": zv[:, :1] + np.random.default_rng(2).normal(0, 1.0, (len(truth), 1))}
    sides = FeatureSwitchingClustering(3, **chooser, **fallback).visual_sides(X_stats)
    expected = FeatureSwitchingClustering(3, audio_keys=["mfcc"], **chooser).visual_sides(X_stats)
    assert [(s.keys, s.lag.frames, s.agreement) for s in sides] == [(s.keys, s.lag.frames, s.agreement)
                                                                    for s in expected]
    # the fallback side's K-means labels, fitted for the agreement, are the ones its lag curves reuse
    assert all(np.array_equal(s.lag.curve, e.lag.curve) for s, e in zip(sides, expected))
    metrics = cluster(X, FeatureSwitchingClustering(None, **kw, **fallback), {}, truth, 3).metrics
    assert metrics["audio_fallback"] == 1.0 and metrics["audio_agreement"] == pytest.approx(swapped.audio_agreement_)
    assert "audio_agreement" not in cluster(X, FeatureSwitchingClustering(None, **kw), {}, truth, 3).metrics
