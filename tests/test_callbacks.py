"""PseudoLabelCallback and the PseudoLabels it hands forward: computed once, never installed by the callback."""

from __future__ import annotations

import lightning as L
import numpy as np
import pytest

from helpers import read_csv
from terrain.callbacks import PseudoLabelCallback, PseudoLabels, cluster, encode_split
from terrain.callbacks.pseudo_labels import for_scene
from terrain.clustering import FeatureSwitchingClustering, FrameClustering, HungarianMap, PosteriorArgmax, nmi
from terrain.datamodules import TerrainDataModule
from terrain.models import AudioVisualVAE


def test_cluster_scores_labels_baselines_and_the_class_map():
    rng = np.random.default_rng(0)
    truth = np.repeat([0, 1, 0, 1], 30)
    feats = {"audio": rng.normal(truth[:, None] * 4.0, 0.3, (120, 2)), "visual": rng.normal(0, 1, (120, 3))}
    result = cluster(feats, FeatureSwitchingClustering(None, n_sequence_components=2),
                     {"audio_em": FrameClustering("em", ["audio"], None), "vade": PosteriorArgmax()}, truth, 2)
    assert isinstance(result, PseudoLabels) and result.n_clusters == 2
    assert result.metrics["nmi"] == nmi(truth, result.labels) == pytest.approx(100.0)
    assert result.metrics["nmi_audio_em"] == nmi(truth, result.baseline_labels["audio_em"])
    assert result.skipped_baselines == ["vade"]  # needs a key the features lack: listed, not silently dropped
    assert result.metrics["n_sequences"] == 4 and result.sequence_ids.tolist() == np.repeat([0, 1, 2, 3], 30).tolist()
    hmap = HungarianMap().fit(truth, result.labels, 2)
    assert result.cluster_to_class() == hmap.mapping_.tolist()
    assert result.metrics["mapped_accuracy"] == pytest.approx(100.0) == result.metrics["purity"]
    assert result.cluster_to_majority_class() == hmap.majority_.tolist()
    assert result.metrics["largest_cluster_share"] == pytest.approx(0.5)
    assert result.metrics["true_run_merge_nmi"] == pytest.approx(100.0)  # the merge of the true runs, logged
    unlabelled = cluster(feats, FeatureSwitchingClustering(2, n_sequence_components=2), {}, None, 2)
    assert unlabelled.class_map is None and not {"nmi", "true_run_merge_nmi"} & set(unlabelled.metrics)
    assert unlabelled.metrics["largest_cluster_share"] == pytest.approx(0.5)  # label-free: logged without truth
    # terrain 0 split in two clusters (sounds at 0 and 4), terrains 1 and 2 joined in one (both at 8): the
    # one-to-one map must name a terrain-0 cluster after another terrain, the majority map (purity) need not
    truth3 = np.repeat([0, 0, 1, 2], 30)
    sound = np.repeat([0.0, 4.0, 8.0, 8.0], 30)
    feats3 = {"audio": rng.normal(sound[:, None], 0.3, (120, 2)), "visual": rng.normal(0, 1, (120, 3))}
    split = cluster(feats3, FeatureSwitchingClustering(3, n_sequence_components=3), {}, truth3, 3)
    assert split.metrics["purity"] == pytest.approx(75.0) and split.metrics["mapped_accuracy"] == pytest.approx(50.0)
    # the joined terrains' cluster holds half the frames (the largest, not the mean share of 1/3)
    assert split.metrics["largest_cluster_share"] == pytest.approx(0.5) and np.bincount(split.labels).min() == 30


def test_cluster_logs_a_consensus_with_its_agreement_and_no_single_fit_diagnostics():
    """ours_plus is a ConsensusClustering: sized to the scene through its own n_clusters (the members get it at
    fit), it logs how much its fits agree and their mean visual share, and no per-pair merge diagnostics (there
    is no single eq. 3 matrix to read them from)."""
    from terrain.clustering import ConsensusClustering

    rng = np.random.default_rng(0)
    truth = np.repeat([0, 1, 0, 1], 30)
    feats = {"audio": rng.normal(truth[:, None] * 4.0, 0.3, (120, 2)), "visual": rng.normal(0, 1, (120, 3))}
    consensus = ConsensusClustering(FeatureSwitchingClustering(None), n_clusters=None, components_per_cluster=[1, 2],
                                    n_seeds=1, min_cluster_share=0.0)
    result = cluster(feats, consensus, {}, truth, 2)
    assert result.metrics["nmi"] == pytest.approx(100.0) and consensus.n_clusters is None
    assert 0.0 <= result.metrics["consensus_agreement"] <= 100.0 and 0 <= result.metrics["switch_visual_share"] <= 1
    assert "wrong_merge_pairs" not in result.metrics and result.metrics["n_sequences"] == 4


def test_cluster_logs_a_consensus_members_own_nmi():
    """member_nmi_min/mean/max are the members' scores, not the consensus's (whether it loses to its members or
    all of them are wrong): on this scene the members score ~43, ~2 and ~49 and the consensus 49."""
    from terrain.clustering import ConsensusClustering

    rng = np.random.default_rng(1)
    truth = np.repeat([0, 1, 2, 1, 0, 2], 30)
    feats = {"audio": rng.normal(truth[:, None], 0.9, (180, 2)),
             "visual": rng.normal(truth[:, None] * 0.8, 1, (180, 3))}
    consensus = ConsensusClustering(FeatureSwitchingClustering(None), n_clusters=None,
                                    components_per_cluster=[1, 2, 3], n_seeds=1, min_cluster_share=0.0)
    result = cluster(feats, consensus, {}, truth, 3)
    member_nmi = [nmi(truth, m.labels_) for m in for_scene(consensus, 3).fit(feats).members_]  # seeded: the same fits
    assert min(member_nmi) < 10 < max(member_nmi) - 30  # the members differ, so the test tells them apart
    assert [result.metrics[f"member_nmi_{s}"] for s in ("min", "mean", "max")] == pytest.approx(
        [min(member_nmi), np.mean(member_nmi), max(member_nmi)])


def test_baselines_fitted_in_threads_give_the_labels_of_one_at_a_time():
    """The stage fits its baselines in threads (callbacks.pseudo_labels.n_jobs): each name must get its own
    fit's labels (not a neighbour's, as a mix-up of results and names would give), identical to fitting them one
    at a time, including the variants that share the clusterer's sequence EM through the memo."""
    from terrain.clustering import ConsensusClustering, mixture

    rng = np.random.default_rng(1)
    truth = np.repeat([0, 1, 2, 1, 0, 2], 40)
    feats = {"audio": rng.normal(truth[:, None] * 2.0, 0.8, (240, 3)), "visual": rng.normal(truth[:, None], 0.6, (240, 3))}
    baselines = {"audio_em": FrameClustering("em", ["audio"], None, random_state=3),
                 "visual_kmeans": FrameClustering("kmeans", ["visual"], None, random_state=3),
                 "no_switch": FeatureSwitchingClustering(None, switching=False, scale="median", random_state=3),
                 "consensus": ConsensusClustering(FeatureSwitchingClustering(None), None, components_per_cluster=[1, 2],
                                                  n_seeds=2, random_state=3, n_jobs=2)}
    runs = []
    for n_jobs in (None, 2):
        mixture._MEMO.clear()
        runs.append(cluster(feats, FeatureSwitchingClustering(None, scale="median", random_state=3), baselines, truth,
                            3, n_jobs=n_jobs))
    serial, threaded = runs
    assert list(threaded.baseline_labels) == list(baselines)
    for name in baselines:
        np.testing.assert_array_equal(threaded.baseline_labels[name], serial.baseline_labels[name])
        assert threaded.metrics[f"nmi_{name}"] == serial.metrics[f"nmi_{name}"]
    assert len({serial.metrics[f"nmi_{name}"] for name in baselines}) > 1  # distinct fits: a swap would show


def test_a_baseline_that_is_the_clustering_itself_is_not_fitted_again(monkeypatch):
    """experiment=ours scores the `ours` baseline too: the same estimator, seeded alike, must reuse the run's labels
    (one fit, not two: at 100k frames a fit is seconds of the stage), and a baseline that differs in any parameter
    must still be fitted."""
    from omegaconf import OmegaConf

    rng = np.random.default_rng(2)
    truth = np.repeat([0, 1, 0, 1], 30)
    feats = {"audio": rng.normal(truth[:, None] * 4.0, 0.3, (120, 2)), "visual": rng.normal(0, 1, (120, 3))}
    fits = []
    original = FeatureSwitchingClustering.fit
    monkeypatch.setattr(FeatureSwitchingClustering, "fit",  # not counted: true_run_merge_nmi's refit
                        lambda self, *a, **kw: (kw.get("sequences") is None and fits.append(self))
                        or original(self, *a, **kw))
    own = FeatureSwitchingClustering(None, scale="rank", components_per_cluster=2, visual_keys=("visual",),
                                     random_state=4)
    same = FeatureSwitchingClustering(None, scale="rank", components_per_cluster=2, random_state=4,
                                      visual_keys=OmegaConf.create(["visual"]))  # as a config gives it
    other = FeatureSwitchingClustering(None, scale="rank", components_per_cluster=2, random_state=5)
    result = cluster(feats, own, {"ours": same, "other_seed": other}, truth, 2)
    assert len(fits) == 2 and fits[1].random_state == 5  # the clustering and the other seed's baseline
    np.testing.assert_array_equal(result.baseline_labels["ours"], result.labels)
    assert result.metrics["nmi_ours"] == result.metrics["nmi"]


def test_for_scene_sizes_only_an_unset_cluster_count():
    est = FeatureSwitchingClustering(n_clusters=None, linkage="complete")
    sized = for_scene(est, 5)
    assert sized.n_clusters == 5 and sized.linkage == "complete" and est.n_clusters is None  # a clone, not a mutation
    fixed = FrameClustering(n_clusters=3)
    assert for_scene(fixed, 5) is fixed and for_scene(PosteriorArgmax(), 5).get_params() == {"key": "vade_posterior"}


def test_callback_hands_its_result_forward_and_leaves_the_datamodule_alone(tmp_path, tiny_scene, data_dir):
    L.seed_everything(0)
    dm = TerrainDataModule({"name": "GHC", "synthetic": {"size": "tiny", "seed": 0}}, data_dir=str(data_dir),
                           cache_dir=str(data_dir / "cache"), batch_size=32, frame_stride=4, progress=False)
    model = AudioVisualVAE(visual={"channels": [8, 16, 32, 32]})
    cb = PseudoLabelCallback(FeatureSwitchingClustering(None), output_dir=tmp_path, log_embeddings=False,
                             baselines={"audio_em": FrameClustering("em", ["audio"], None),
                                        "with_stats": FeatureSwitchingClustering(None, visual_keys=["visual",
                                                                                                 "image_stats"])})
    trainer = L.Trainer(max_epochs=1, logger=False, enable_checkpointing=False, enable_progress_bar=False,
                        enable_model_summary=False, callbacks=[cb])
    trainer.fit(model, datamodule=dm)
    assert dm.pseudo_labels is None  # installing is the pipeline's step, not a side effect of the callback
    result = cb.result
    # the labels are the clusterer's on the encoded train split, sized to the scene's class count
    again = FeatureSwitchingClustering(4).fit_predict(encode_split(model, dm, "train"))
    np.testing.assert_array_equal(result.labels, again)
    assert set(result.metrics) >= {"nmi", "nmi_audio_em", "nmi_with_stats", "n_sequences", "mapped_accuracy"}
    # the frames' colour and texture statistics travel with the latents (a baseline needing them is not skipped)
    assert result.features["image_stats"].shape == (240, 12) and not result.skipped_baselines
    # and so do the audio VAE's inputs, frame by frame in time order (audio_keys: [mfcc] reads them)
    np.testing.assert_array_equal(result.features["mfcc"], dm.frames_batch("train", np.arange(240))["mfcc"].numpy())
    rows = read_csv(tmp_path / "pseudo_labels.csv")
    assert len(rows) == 240 and [int(r["pseudo_label"]) for r in rows] == result.labels.tolist()
    assert [r["label"] for r in rows] == [dm.classes[c] for c in dm.labels("train")]
    dm.install_pseudo_labels(result.labels)
    batch = next(iter(dm.stage_dataloader("classifier")))
    np.testing.assert_array_equal(batch["pseudo_label"].numpy(), result.labels[batch["index"].numpy()])


def test_image_statistics_refuse_what_is_not_a_batch_of_rgb_images():
    import torch

    from terrain.models.components import image_statistics

    assert image_statistics(torch.rand(5, 3, 8, 6)).shape == (5, 12)
    for shape in ((3, 8, 8), (2, 1, 8, 8), (2, 3, 1, 8)):
        with pytest.raises(ValueError, match=r"images must have shape \(batch, 3, height, width\) with height and "
                                             rf"width >= 2, got \({', '.join(map(str, shape))}\)"):
            image_statistics(torch.zeros(shape))


def test_pseudo_labels_round_trip_with_both_maps_and_read_a_file_from_before_the_majority_map(tmp_path):
    # class 0 split over clusters 0 and 1, classes 1 and 2 joined in cluster 2: the two maps differ
    truth = np.array([0, 0, 0, 0, 0, 0, 1, 1, 1, 2, 2])
    labels = np.array([0, 0, 0, 1, 1, 1, 2, 2, 2, 2, 2])
    result = PseudoLabels(labels=labels, audio_labels=None, sequence_ids=None, features={},
                          class_map=HungarianMap().fit(truth, labels, 3))
    result.save(tmp_path / "p.npz")
    back = PseudoLabels.load(tmp_path / "p.npz")
    assert back.cluster_to_class() == result.cluster_to_class() != [0, 0, 1]
    assert back.cluster_to_majority_class() == result.cluster_to_majority_class() == [0, 0, 1]
    with np.load(tmp_path / "p.npz", allow_pickle=False) as z:  # as written before 2026-12-17
        np.savez(tmp_path / "old.npz", **{k: z[k] for k in z.files if k != "majority_map"})
    old = PseudoLabels.load(tmp_path / "old.npz")
    assert old.cluster_to_class() == result.cluster_to_class() and old.cluster_to_majority_class() is None
