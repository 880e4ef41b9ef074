"""bench/pool_select.py: pooling select_variant outputs of disjoint run sets (how RESULTS pools development seeds);
bench/merge_diagnose.py: a consensus's row from its members; bench/untaught_headings.py: which headings a split
lacks; bench/audio_speed.py: the speed taken out of audio features."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import torch

import merge_diagnose
import pool_select

FIRST = """SH seed 1: a 70.0 (ceiling 90.0, largest 0.5, visual 0.4); b 60.0 (ceiling 90.0, largest 0.5, visual 0.4)
NSH seed 1: a 50.0 (ceiling 80.0, largest 0.5, visual 0.4); b 80.0 (ceiling 80.0, largest 0.5, visual 0.4)

| variant | mean NMI | min | runs |
"""
SECOND = """GHC seed 0: a 90.0 (ceiling 95.0, visual 0.4); b 30.0 (ceiling 95.0, visual 0.4); c 1.0 (ceiling 95.0, visual 0.4)
"""


def test_pooled_means_are_over_the_runs_and_the_pair_is_per_run(tmp_path, monkeypatch, capsys):
    """Three runs in two files: the pooled mean weighs runs, not files (a mean of file means would give a 70.0 /
    b 50.0 here), a candidate missing from a file is left out, and the paired difference is run by run."""
    (tmp_path / "one.md").write_text(FIRST)
    (tmp_path / "two.md").write_text(SECOND)
    monkeypatch.setattr(sys, "argv", ["pool_select", str(tmp_path / "one.md"), str(tmp_path / "two.md"),
                                      "--paired", "a", "b"])
    pool_select.main()
    out = capsys.readouterr().out
    assert "| a | 60.0 | 90.0 | 70.0 | 50.0 | 3 |" in out and "| b | 70.0 | 30.0 | 56.7 | 30.0 | 3 |" in out
    assert "| c |" not in out
    assert "- pooled: mean +13.3, sd 45.1, standard error 26.0; higher on 2, lower on 1, equal on 0 of 3 runs" in out
    # a - b per run: SH +10, NSH -30, GHC +60 (by 2 or more: two higher, one lower), each scene's mean
    assert "- pooled, by 2 or more: higher on 2, lower on 1" in out
    assert "- pooled, mean difference per scene: SH +10.00, NSH -30.00, GHC +60.00" in out
    # a scene in two files (SH seeds 1 and 2): its runs' mean difference, (10 + 40) / 2
    (tmp_path / "three.md").write_text("SH seed 2: a 80.0 (ceiling 90.0); b 40.0 (ceiling 90.0)\n")
    monkeypatch.setattr(sys, "argv", ["pool_select", str(tmp_path / "one.md"), str(tmp_path / "three.md"),
                                      "--paired", "a", "b"])
    pool_select.main()
    assert "- pooled, mean difference per scene: SH +25.00, NSH -30.00" in capsys.readouterr().out


def test_by_scene_means_are_over_each_scenes_runs_and_the_total_over_scenes(tmp_path, monkeypatch, capsys):
    """--by-scene: SH has two runs (seeds 1 and 2), NSH one; a scene's mean is over its runs, the total the mean
    of the scene means (a mean over runs would give a 66.7 / b 60.0), and each scene names its best candidate."""
    (tmp_path / "one.md").write_text(FIRST)
    (tmp_path / "three.md").write_text("SH seed 2: a 80.0 (ceiling 90.0); b 40.0 (ceiling 90.0)\n")
    monkeypatch.setattr(sys, "argv", ["pool_select", str(tmp_path / "one.md"), str(tmp_path / "three.md"),
                                      "--by-scene"])
    pool_select.main()
    out = capsys.readouterr().out
    assert "| variant | SH | NSH | total |" in out
    assert "| b | 50.0 | 80.0 | 65.0 |\n| a | 75.0 | 50.0 | 62.5 |" in out  # best total first
    assert "Best per scene: SH a 75.0; NSH b 80.0" in out


def test_a_file_that_is_not_a_select_variant_output_is_named(tmp_path):
    (tmp_path / "notes.md").write_text("# some notes\n| a | 1 |\n")
    with pytest.raises(SystemExit, match=r"notes\.md: no per-run lines .*not a select_variant\.py output"):
        pool_select.per_run(tmp_path / "notes.md")
    (tmp_path / "cut.md").write_text("SH seed 1: a 70.0 (ceiling 90.0); b seventy\n")
    with pytest.raises(SystemExit, match=r"cut\.md: cannot read the entry 'b seventy'"):
        pool_select.per_run(tmp_path / "cut.md")


def test_a_consensus_row_pools_the_members_shares_over_their_wrong_pairs():
    """merge_diagnose --clusterer ours_plus: NMIs and pair counts are the members' mean, but the share of wrong
    merges that vision decided is pooled over the members' wrong pairs (a plain mean would give 0.5 here, and a
    member without wrong splits would make the split share NaN)."""
    nan = float("nan")
    each = [{"nmi": 50.0, "visual_share_w": 0.4, "wrong_merge_pairs": 0.3, "wrong_merge_visual_share": 1.0,
             "wrong_split_pairs": 0.0, "wrong_split_visual_share": nan},
            {"nmi": 70.0, "visual_share_w": 0.6, "wrong_merge_pairs": 0.1, "wrong_merge_visual_share": 0.0,
             "wrong_split_pairs": 0.2, "wrong_split_visual_share": 0.5}]
    row = merge_diagnose.member_mean(each)
    assert row["nmi"] == pytest.approx(60.0) and row["visual_share_w"] == pytest.approx(0.5)
    assert row["wrong_merge_pairs"] == pytest.approx(0.2) and row["wrong_merge_visual_share"] == pytest.approx(0.75)
    assert row["wrong_split_visual_share"] == pytest.approx(0.5)


def test_untaught_headings_lists_a_look_shown_only_at_another_angle_modulo_90(monkeypatch):
    """A look taught at 0 deg is taught at 90 and 180 too (quarter turns); shown at 45 deg it is not. Looks the
    train split never shows are left out (the split by look counts them); a look shown at its taught angle is not
    listed."""
    import untaught_headings
    from terrain.synthetic import Route, Segment
    from terrain.synthetic.route import CAMERA_LEAD_M

    def route(layout):  # (cls, look, heading) per 1 m segment, one frame per segment at the image centre
        segments = [Segment(cls=c, look=k, heading_deg=h, start_m=float(i), end_m=i + 1.0)
                    for i, (c, k, h) in enumerate(layout)]
        wheel = np.arange(len(layout)) + 0.5 - CAMERA_LEAD_M
        return Route(segments, wheel, np.ones(len(layout)), wheel, np.ones(len(layout)))

    routes = {"train": route([(0, 0, 0.0), (1, 1, 45.0), (0, 0, 90.0)]),
              "test": route([(0, 0, 45.0), (0, 0, 180.0), (1, 1, 45.0), (1, 0, 0.0), (0, 0, 45.0)])}
    monkeypatch.setattr(untaught_headings, "planned_route", lambda name, split, *args: routes[split])
    assert untaught_headings.untaught_headings("WH", 0) == [
        "Tile look 0 at 45 deg: 2 test frames (taught at [0] deg)"]  # WH's classes: Tile, Carpet, Linoleum


def test_audio_speed_takes_the_speed_out_of_features_that_follow_it_more_than_the_terrain():
    """Features whose first coefficient follows the speed (as v^2, loudness-like) far more than the rest follow
    the terrain under the wheel: K-means on all of them splits the drive by speed; without c0, or with the fit on
    (v, v^2) removed, it finds the terrain, and the residual keeps no variance the speed explains (a fit on v alone
    would leave some: three speed levels). c0's own shares and the terrain's share of the speed are per scene. A
    route of another length is refused."""
    import audio_speed
    from terrain.synthetic import Route, Segment

    frames_per_segment, n_segments = 30, 10
    segments = [Segment(cls=i % 2, look=0, heading_deg=0.0, start_m=float(i), end_m=i + 1.0) for i in range(n_segments)]
    wheel = np.repeat(np.arange(n_segments), frames_per_segment) + np.tile(
        np.linspace(0.05, 0.95, frames_per_segment), n_segments)
    speed = np.tile(np.repeat([1.0, 1.5, 2.0], frames_per_segment // 3), n_segments)  # within every segment
    route = Route(segments, wheel, speed, wheel, speed)
    terrain = route.frame_wheel_class
    np.testing.assert_array_equal(terrain, np.repeat(np.arange(n_segments) % 2, frames_per_segment))
    noise = np.random.default_rng(0).normal(0, 0.01, (len(speed), 3))
    mfcc = np.c_[10 * speed ** 2, 0.5 * terrain, -0.5 * terrain, np.zeros(len(speed))]
    mfcc[:, 1:] += noise

    out = audio_speed.variants(mfcc, speed)
    assert list(out) == list(audio_speed.VARIANTS)
    np.testing.assert_array_equal(out["without c0"], mfcc[:, 1:])
    np.testing.assert_allclose(out["speed regressed out (true speed)"][:, 1:].std(axis=0), 1, atol=1e-3)
    as_is, no_c0, regressed = (audio_speed.modality_scores("audio", out[v], terrain, route, 2, 0)
                               for v in audio_speed.VARIANTS)
    assert as_is["kmeans_speed_nmi"] > 50 and as_is["kmeans_nmi"] < 1
    assert no_c0["kmeans_nmi"] > 99 and regressed["kmeans_nmi"] > 99
    assert abs(regressed["speed_r2"]) < 1e-6 and as_is["speed_r2"] > 90
    scene = audio_speed.scene_scores(mfcc, route, 2)
    assert scene["c0_speed_r2"] > 99.99 and abs(scene["c0_terrain_r2"]) < 1e-6
    # the speed changes within every segment: the terrain explains none of it; a speed set by the terrain, all
    assert abs(scene["terrain_share_of_speed"]) < 1e-6
    by_terrain = Route(segments, wheel, speed, wheel, 1.0 + terrain)
    assert audio_speed.scene_scores(mfcc, by_terrain, 2)["terrain_share_of_speed"] > 99.99
    with pytest.raises(ValueError, match="the route has 300 frames, the features 299: not this split's route"):
        audio_speed.modality_scores("audio", mfcc[:-1], terrain, route, 2, 0)


def test_audio_speed_summarises_pairs_and_leaves_out_the_spread_of_one():
    import audio_speed

    assert audio_speed.paired_summary([1.0, 2.0, 3.0], [2.0, 2.0, 5.0]) == (
        "mean +1.0, sd 1.0, t +1.7, higher 2 / lower 0 of 3, +0.0 to +2.0")
    assert audio_speed.paired_summary([1.0], [0.5]) == "mean -0.5, higher 0 / lower 1 of 1, -0.5 to -0.5"


def test_structure_measures_score_each_modality_against_the_terrain_it_senses():
    """Audio frames in three groups that are the terrain under the wheel, visual frames without groups scored
    against other labels: both measures and K-means' NMI are higher for the audio; the summary counts the runs a
    measure orders as the NMI does; the audio is measured shifted by the lag, the visual descriptors joined as the
    estimator joins them; the gate is the estimator's rule on the logged structure, in a consensus or not."""
    import structure_measures
    from omegaconf import OmegaConf

    rng = np.random.default_rng(0)
    heard = np.repeat(np.arange(3), 200)
    seen = np.roll(heard, 100)  # the camera's labels: another labelling of the same frames
    frames = {"audio": np.eye(3)[heard] * 10 + rng.normal(size=(600, 3)), "visual": rng.normal(size=(600, 4))}
    row = structure_measures.run_scores(frames, frames, {"audio": heard, "visual": seen}, 3, 0)
    for name in ("silhouette", "agreement", "kmeans_nmi"):
        assert row[f"audio_{name}"] > row[f"visual_{name}"], name
    assert row["audio_kmeans_nmi"] > 99 and row["visual_kmeans_nmi"] < 5
    swapped = structure_measures.run_scores(frames, frames, {"audio": seen, "visual": heard}, 3, 0)
    assert swapped["audio_kmeans_nmi"] < 60  # the audio's groups scored against the camera's labels
    reversed_row = {**row, "audio_kmeans_nmi": row["visual_kmeans_nmi"], "visual_kmeans_nmi": row["audio_kmeans_nmi"]}
    lines = structure_measures.summary([row, row, reversed_row])
    assert [line.split(":")[0] for line in lines] == ["- silhouette", "- agreement"]
    assert all(line.endswith("orders the two modalities as their NMI does on 2 of 3 runs") for line in lines)

    features = {"audio": np.arange(600.0)[:, None], "visual": frames["visual"], "image_stats": 100 * frames["audio"]}
    joined = structure_measures.gate_frames(features, ["visual", "image_stats"], lag_frames=5)
    assert joined["visual"].shape == (600, 7) and abs((joined["visual"] ** 2).sum(1).mean() - 2) < 1e-6
    assert joined["audio"][0, 0] == 5 and joined["audio"][-1, 0] == 599  # row t is row t + 5, the last repeats
    np.testing.assert_array_equal(structure_measures.gate_frames(features)["visual"], frames["visual"])
    both = structure_measures.gate_frames({**features, "mfcc": frames["visual"]}, audio_keys=["audio", "mfcc"])
    assert both["audio"].shape == (600, 5) and abs((both["audio"] ** 2).sum(1).mean() - 2) < 1e-6  # as the fit joins
    # with scale="zscore" the fit z-scores each side after joining: the gate's frames are the fit's (a join alone
    # measured other frames than the gate did)
    scaled = structure_measures.gate_frames(features, ["visual", "image_stats"], audio_keys=["audio"], scale="zscore")
    from terrain.clustering import FeatureSwitchingClustering

    fit_audio = FeatureSwitchingClustering(scale="zscore", visual_keys=["visual", "image_stats"])._sides(features)[0]
    np.testing.assert_array_equal(scaled["audio"], fit_audio)
    assert abs((scaled["visual"] ** 2).sum(1).mean() - 1) < 1e-6  # joined: 2 (above); z-scored again: 1
    auto = {"deciders": "auto", "min_structure_ratio": 0.6, "structure_floor": 0.25}
    consensus = OmegaConf.create({"estimator": auto})
    assert structure_measures.gate_of(0.6, 0.2, consensus) == "audio"
    assert structure_measures.gate_of(0.6, 0.3, consensus) == "both"
    assert structure_measures.gate_of(0.6, 0.2, OmegaConf.create(auto)) == "audio"
    assert structure_measures.gate_of(0.6, 0.2, OmegaConf.create({"deciders": "both"})) == "both"


def test_visual_descriptors_measures_what_the_selection_measures_and_tables_each_look():
    """bench/visual_descriptors.py's candidate sides are those the run's own consensus compared (its first
    member's agreements: catches the bench building another member, e.g. another seed or lag search), and its
    contingency gives each look's share per cluster."""
    from types import SimpleNamespace

    from omegaconf import OmegaConf

    import visual_descriptors
    from hydra.utils import instantiate
    from terrain.clustering.estimators import best_visual_side

    rng = np.random.default_rng(0)
    block = np.repeat(np.arange(4), 60)
    truth, looks = block % 2, block // 2  # A1 and B1 look alike, A2 and B2: a colour both terrains share
    features = {"audio": 3.0 * truth[:, None] + rng.normal(0, 0.3, (240, 2)),
                "visual": 0.6 * truth[:, None] + rng.normal(0, 0.3, (240, 2)),
                "image_stats": 3.0 * looks[:, None] + rng.normal(0, 0.05, (240, 3))}
    clustering = {"_target_": "terrain.clustering.ConsensusClustering", "n_clusters": None, "random_state": 3,
                  "components_per_cluster": [1, 2], "n_seeds": 1, "min_cluster_share": 0.0,
                  "estimator": {"_target_": "terrain.clustering.FeatureSwitchingClustering", "scale": "median",
                                "lag_frames": "auto", "max_lag_frames": 40, "visual_keys": ["visual", "image_stats"],
                                "visual_selection": "agreement"}}
    run = SimpleNamespace(cfg=OmegaConf.create({"clustering": clustering}), datamodule=SimpleNamespace(
        num_classes=2, splits={"train": SimpleNamespace(recording_ids=None)}))
    fitted = instantiate(OmegaConf.create(clustering)).set_params(n_clusters=2).fit(features)
    sides = visual_descriptors.candidate_sides(run, features)
    assert [s.keys for s in sides] == [("visual", "image_stats"), ("visual",)]
    assert {"+".join(s.keys): s.agreement for s in sides} == pytest.approx(fitted.visual_agreement_)
    assert best_visual_side(sides).keys == fitted.visual_keys_ == ("visual",)
    table = visual_descriptors._contingency("run", "stats", ("Pavement", "Mulch"),
                                            np.stack([truth, np.zeros(240, dtype=int)], axis=1), looks)
    assert "| Pavement / red brick | 120 | 0.50 | 0.50 |" in table and "| Mulch / brown | 120 | 0.50 | 0.50 |" in table


def test_select_variant_sets_member_parameters_read_as_yaml_and_refuses_a_setting_without_a_value():
    """--set lag_frames=25 must reach the member as the int 25 (a string would be refused by fit as a lag), and
    a setting without "=" is named."""
    import select_variant

    assert select_variant.overrides(["lag_frames=25", "visual_keys=[visual]", "deciders=auto"]) == {
        "lag_frames": 25, "visual_keys": ["visual"], "deciders": "auto"}
    with pytest.raises(SystemExit, match="--set takes key=value, got 'lag_frames'"):
        select_variant.overrides(["lag_frames"])
    # consensus.<name> reaches the consensus's own parameters, leaving its others and the member's as they were
    consensus = select_variant.CANDIDATES["consensus x4,6,8 joint share0.05"]
    changed = select_variant.with_settings(consensus, {"consensus.min_cluster_share": 0.0, "min_cluster_share": 0.0})
    assert changed == {**consensus, "min_cluster_share": 0.0,
                       "consensus": {**consensus["consensus"], "min_cluster_share": 0.0}}  # no dotted key leaks
    assert consensus["consensus"]["min_cluster_share"] == 0.05  # the candidate itself unchanged
    with pytest.raises(SystemExit, match=r"--set consensus.n_seeds: 'median x4' is not a consensus \(choose"):
        select_variant.with_settings(select_variant.CANDIDATES["median x4"], {"consensus.n_seeds": 1}, "median x4")


def test_a_finished_runs_label_names_the_scene_seed_of_synthetic_scenes_only():
    """bench/ tables name each run: a synthetic scene's directory ends in seed<N>, a recorded scene's is its name
    (which the label printed twice: "RDA RDA s0")."""
    from pathlib import Path
    from types import SimpleNamespace

    from finished_runs import FinishedRun
    from omegaconf import OmegaConf

    def label(root: str, name: str) -> str:
        dm = SimpleNamespace(scene=SimpleNamespace(root=Path(root), name=name))
        return FinishedRun(Path("run"), {}, OmegaConf.create({"seed": 2}), dm, Path("ckpt")).label

    assert label("data/synthetic/GHC_default_paper_seed3", "GHC") == "GHC seed3 s2"
    assert label("/recordings/RDA", "RDA") == "RDA s2"


def test_segment_labels_tell_a_whole_stretch_misnamed_from_a_part_split_off_by_speed():
    """Segments (class, heading, frames): (0, 0, 10), (1, 0, 10), (0, 0, 10), (0, 90, 10), (2, 0, 20). The second
    is named as class 0 throughout: a whole stretch misnamed, and class 1 is named right nowhere. In the third,
    its 4 fastest frames in a cluster of their own are a part split off, 1 m/s faster than the rest. The fourth,
    named as class 2, is a whole stretch of a class found elsewhere, at a heading it has nowhere else. Swapping
    any two of these counts, or taking the speed gap against the whole segment, fails this."""
    import segment_labels
    from terrain.synthetic import Route, Segment
    from terrain.synthetic.route import CAMERA_LEAD_M

    layout = ((0, 0.0, 10), (1, 0.0, 10), (0, 0.0, 10), (0, 90.0, 10), (2, 0.0, 20))
    segments = [Segment(cls=c, look=0, heading_deg=h, start_m=float(i), end_m=i + 1.0)
                for i, (c, h, _) in enumerate(layout)]
    wheel = np.concatenate([i + np.linspace(0.05, 0.95, n) for i, (*_, n) in enumerate(layout)]) - CAMERA_LEAD_M
    speed = np.r_[np.ones(26), np.full(4, 2.0), np.ones(30)]
    route = Route(segments, wheel, speed, wheel, speed)
    truth = np.repeat([c for c, *_ in layout], [n for *_, n in layout])
    # cluster 0 -> class 0, 1 -> class 2, 2 -> class 1 (the Hungarian map of this table)
    labels = np.r_[np.zeros(26, int), np.full(4, 2), np.ones(30, int)]
    scores, named, rows = segment_labels.segment_errors(route, truth, labels, 3)
    expected = {"misnamed": 24, "in_whole": 20, "whole_class": 10, "whole_new_heading": 10, "whole_new_look": 0,
                "in_part": 4}
    assert {k: scores[k] for k in expected} == pytest.approx({k: 100 * v / 60 for k, v in expected.items()})
    assert scores["part_speed_gap"] == pytest.approx(1.0)
    assert named.tolist() == [0, 2, 1]
    assert [(s, n, counts) for s, n, counts, _ in rows] == [(0, 10, {0: 10}), (1, 10, {0: 10}),
                                                            (2, 10, {0: 6, 2: 4}), (3, 10, {1: 10}), (4, 20, {1: 20})]
    # the first frame of the second segment written with its neighbour's label (a boundary off by a frame): the
    # stretch is still whole and misnamed, by the route's class (the first frame's label made it named right)
    truth[10] = 0
    scores, *_ = segment_labels.segment_errors(route, truth, labels, 3)
    expected = {"misnamed": 23, "in_whole": 19, "whole_class": 9, "whole_new_heading": 10, "in_part": 4}
    assert {k: scores[k] for k in expected} == pytest.approx({k: 100 * v / 60 for k, v in expected.items()})
    with pytest.raises(ValueError, match="the route has 60 frames, the pseudo labels 59: not this split's route"):
        segment_labels.segment_errors(route, truth[:59], labels[:59], 3)


def test_unoriented_image_statistics_do_not_change_with_a_quarter_turn():
    """select_variant's "unoriented" candidate: the statistics of an image and of it turned by 90 degrees are the
    same (those of image_statistics are not: the two neighbour differences swap)."""
    import torch

    from select_variant import unoriented
    from terrain.models.components import image_statistics

    planks = torch.rand(1, 3, 16, 16)
    planks[..., ::4] = 0.0  # dark joints every 4 columns
    both = image_statistics(torch.cat([planks, planks.rot90(1, (2, 3))])).numpy()
    assert not np.allclose(both[0], both[1])
    turned = unoriented(both)
    np.testing.assert_allclose(turned[0], turned[1], rtol=1e-5)


def test_true_runs_scores_each_merge_rule_on_the_true_runs():
    """bench/true_runs.py: the true runs are the sequences (A1 B C A2 B C). B and C sound alike but look apart, A's
    two runs are a little apart in both: eq. 3's minimum joins B with C before A's runs, the mean and p = 2 keep the
    three terrains. A negative power mean keeps a zero distance at 0, as the minimum does (not nan or 2^(1/p) x 0)."""
    import true_runs

    rng = np.random.default_rng(0)
    order = ["A1", "B", "C", "A2", "B", "C"]
    audio = {"A1": (0.0, 0.0), "A2": (0.5, 0.0), "B": (5.0, 0.0), "C": (5.1, 0.0)}
    visual = {"A1": (0.0, 0.0), "A2": (0.5, 0.0), "B": (10.0, 0.0), "C": (20.0, 0.0)}
    truth = np.repeat([{"A": 0, "B": 1, "C": 2}[r[0]] for r in order], 50)
    noise = lambda: rng.normal(0, 0.01, (len(truth), 2))  # noqa: E731
    features = {"audio": np.repeat([audio[r] for r in order], 50, axis=0) + noise(),
                "visual": np.repeat([visual[r] for r in order], 50, axis=0) + noise()}
    features["image_stats"] = features["visual"] + noise()
    ids, da, dv = true_runs.true_run_sides(features, truth, 0, None)
    assert ids.tolist() == np.repeat(np.arange(6), 50).tolist() and da.shape == dv.shape == (6, 6)
    scores = true_runs.merge_scores(truth, ids, da, dv, 3)
    assert scores["min"] < 70 and scores["p=1"] == pytest.approx(100.0) == scores["p=2"]
    assert scores["audio"] < 70 and scores["visual"] == pytest.approx(100.0)  # each side alone
    # --veto: vision puts B and C at least a typical pair apart, so it overrules the audio's "alike"
    vetoed = true_runs.veto_scores(truth, ids, da, dv, 3)
    assert list(vetoed) == ["min", *(f"veto {t:g}" for t in true_runs.VETO_THRESHOLDS)]
    assert vetoed["min"] == scores["min"] and vetoed["veto 0.9"] == pytest.approx(100.0)
    # two drives: a run continuing across the drive boundary is two runs
    ids2, da2, _ = true_runs.true_run_sides(features, np.zeros(len(truth), int), 0, np.repeat([0, 1], 150))
    assert ids2.max() == 1 and da2.shape == (2, 2)
    assert true_runs.power_mean(np.array([0.0, 1.0]), np.array([2.0, 1.0]), -2.0).tolist() == [0.0, 1.0]
    # the audio fallback's side: the MFCCs, where B and C sound apart, are read in place of z_audio
    features["mfcc"] = features["visual"] * 3
    _, da_mfcc, _ = true_runs.true_run_sides(features, truth, 0, None, "mfcc")
    _, as_audio, _ = true_runs.true_run_sides({**features, "audio": features["mfcc"]}, truth, 0, None)
    np.testing.assert_array_equal(da_mfcc, as_audio)
    assert not np.allclose(da_mfcc, da)
    # ... chosen by the run's logged fallback (1.0: applied; 0.0 or not logged: z_audio)
    assert [true_runs.run_audio_key(m) for m in ({"audio_fallback": 1.0}, {"audio_fallback": 0.0}, {})] == [
        "mfcc", "audio", "audio"]


def test_true_runs_visual_rules_make_the_visual_side_from_each_descriptor():
    """bench/true_runs.py --visual-rules: the audio calls every pair of runs equally apart (1 once median-scaled);
    the image statistics put B's and C's first runs nearer to each other than to their classes' second runs,
    z_visual puts each class's two runs a little apart and the classes far apart. The maximum and z_visual alone
    keep the three classes; the statistics alone and the three-way minimum (either descriptor may call a pair
    alike) join B with C."""
    import true_runs

    rng = np.random.default_rng(0)
    order = ["A1", "B1", "C1", "A2", "B2", "C2"]
    zv = {"A1": (0.0, 0.0), "A2": (0.0, 0.0), "B1": (10.0, 0.0), "B2": (11.0, 0.0), "C1": (0.0, 10.0),
          "C2": (0.0, 11.0)}
    stats = {"A1": (0.0, 0.0), "A2": (0.0, 0.0), "B1": (10.0, 0.0), "C1": (10.2, 0.0), "B2": (10.0, 2.0),
             "C2": (10.2, 2.0)}
    truth = np.repeat([{"A": 0, "B": 1, "C": 2}[r[0]] for r in order], 40)
    noise = lambda d=2: rng.normal(0, 0.01, (len(truth), d))  # noqa: E731
    features = {"audio": np.repeat(10 * np.eye(6), 40, axis=0) + noise(6),
                "visual": np.repeat([zv[r] for r in order], 40, axis=0) + noise(),
                "image_stats": np.repeat([stats[r] for r in order], 40, axis=0) + noise()}
    scores = true_runs.visual_rule_scores(features, truth, *true_runs.true_run_sides(features, truth, 0, None), 3)
    assert list(scores) == list(true_runs.VISUAL_RULES)
    # z_visual alone, the maximum, the mean and the joined side keep the three classes
    for rule in ("z_visual", "max", "mean", "joined"):
        assert scores[rule] == pytest.approx(100.0), rule
    for rule in ("image_stats", "three-way min"):
        assert scores[rule] < 80, rule


def test_adjacent_join_joins_neighbours_both_modalities_call_alike_within_a_drive():
    """bench/adjacent_join.py: sequences 0-1 are alike in both modalities (joined), 1-2 only in the audio (kept
    apart: both must agree), 2-3 alike but across a drive boundary (kept apart); groups stay contiguous."""
    from adjacent_join import join_adjacent

    ids = np.repeat(np.arange(4), 3)
    da = np.array([[0, .1, .9, .9], [.1, 0, .1, .9], [.9, .1, 0, .1], [.9, .9, .1, 0]])
    dv = np.array([[0, .2, .9, .9], [.2, 0, .8, .9], [.9, .8, 0, .1], [.9, .9, .1, 0]])
    drives = np.repeat([0, 1], [9, 3])
    assert join_adjacent(ids, drives, da, dv, 0.5).tolist() == np.repeat([0, 0, 1, 2], 3).tolist()
    assert join_adjacent(ids, None, da, dv, 0.5).tolist() == np.repeat([0, 0, 1, 1], 3).tolist()
    assert join_adjacent(ids, drives, da, dv, 0.15).tolist() == ids.tolist()  # 0-1's vision (0.2) is too far
    assert join_adjacent(ids, None, da, dv, 1.0).tolist() == [0] * 12


def test_turned_visual_is_the_same_for_a_frame_and_for_it_turned_by_a_quarter():
    """bench/finished_runs.py turned_mean: an encoder that reads the top row only gives a frame and its quarter
    turn different codes; their means over the four turns agree, and are that mean (not one turn's code). A
    frame that is not square is refused by name. select_variant's "turned" candidate reads them as z_visual."""
    from finished_runs import turned_mean
    from select_variant import candidate_features

    torch.manual_seed(0)
    frame = torch.rand(1, 3, 4, 4)
    encode = lambda images: images[:, :, 0, :].flatten(1)  # noqa: E731  (not turn-invariant)
    batches = [{"image": frame}, {"image": torch.rot90(frame, 1, (2, 3))}]
    module = torch.nn.Linear(1, 1)
    assert not torch.allclose(encode(batches[0]["image"]), encode(batches[1]["image"]))
    pooled = turned_mean(encode, batches, module)
    assert pooled.shape == (2, 12)
    np.testing.assert_allclose(pooled[0], pooled[1], rtol=1e-6)
    expected = torch.stack([encode(torch.rot90(frame, k, (2, 3))) for k in range(4)]).mean(0)
    np.testing.assert_allclose(pooled[0], expected[0].numpy(), rtol=1e-6)
    with pytest.raises(ValueError, match=r"quarter turns need square frames, got \(4, 6\)"):
        turned_mean(encode, [{"image": torch.rand(1, 3, 4, 6)}], module)
    features = {"visual": np.zeros((2, 12)), "visual_turned": pooled}
    assert candidate_features({"z_visual": "turned"}, features)["visual"] is pooled
    with pytest.raises(ValueError, match=r"reads the run's turned z_visual"):
        candidate_features({"z_visual": "turned"}, {"visual": np.zeros((2, 12))})
    # run_features encodes the turns only where a candidate reads them (4 passes of the visual encoder)
    from types import SimpleNamespace

    from select_variant import run_features

    run = SimpleNamespace(train_features=lambda: {"visual": np.zeros((2, 12))}, turned_visual=lambda: pooled)
    assert "visual_turned" not in run_features(run, [{}, {"image_stats": "unoriented"}])
    assert run_features(run, [{}, {"z_visual": "turned"}])["visual_turned"] is pooled


def test_heading_statistics_turns_the_frames_and_pairs_one_look_at_two_headings():
    """bench/heading_statistics.py: a quarter turn swaps the vertical and horizontal differences (stripes along the
    rows change along the columns once turned), and only segments of one class and one look at two headings pair."""
    from types import SimpleNamespace

    import torch

    import heading_statistics

    stripes = torch.zeros(1, 3, 4, 4)
    stripes[..., ::2] = 1.0  # change along the rows: horizontal differences 1, vertical 0
    stats = heading_statistics.turned_statistics(stripes)
    assert stats["seen"][0, 6:12].tolist() == [0.0] * 3 + [1.0] * 3
    assert stats["turned"][0, 6:12].tolist() == [1.0] * 3 + [0.0] * 3
    seg = lambda cls, look, heading: SimpleNamespace(cls=cls, look=look, heading_deg=heading)  # noqa: E731
    route = SimpleNamespace(segments=[seg(0, 0, 0.0), seg(0, 0, 90.0), seg(0, 1, 90.0), seg(1, 0, 0.0),
                                      seg(0, 0, 0.0)])
    assert heading_statistics.heading_pairs(route) == [(0, 1), (1, 4)]


def test_error_kinds_tell_the_lag_and_the_window_from_a_stretch():
    """Wheel on class 0 for 10 frames, then 1; the camera changes 3 frames earlier. The 3 frames in between are
    the lag's, the window's are those within half_window of the wheel's change that are not, the rest a
    stretch's: a partition. Counting the window from the camera's change, or letting lag frames count twice,
    fails this."""
    import error_kinds

    wheel = np.r_[np.zeros(10, int), np.ones(10, int)]
    camera = np.r_[np.zeros(7, int), np.ones(13, int)]
    kinds = error_kinds.frame_kinds(wheel, camera, half_window=2)
    assert np.flatnonzero(kinds["lag"]).tolist() == [7, 8, 9]
    assert np.flatnonzero(kinds["window"]).tolist() == [10, 11]
    assert (kinds["lag"].astype(int) + kinds["window"] + kinds["stretch"] == 1).all()
    with pytest.raises(ValueError, match="wheel and camera classes differ in length: 20 vs 19"):
        error_kinds.frame_kinds(wheel, camera[:19], half_window=2)
    # a route of another length than the run's train split is refused by run
    from types import SimpleNamespace
    route = SimpleNamespace(frame_camera_segment=np.zeros(20, int))
    with pytest.raises(SystemExit, match=r"runs/GHC/0: the route has 20 frames, the train split 19: not this"):
        error_kinds.check_route_length("runs/GHC/0", route, 19)
    error_kinds.check_route_length("runs/GHC/0", route, 20)


@pytest.mark.parametrize("confusing", ["audio", "visual"])
def test_error_kinds_name_the_modality_that_joined_a_misnamed_stretch(confusing):
    """Three classes, two pure runs each but the first, given as the sequences. One modality puts classes 0 and
    1 at one point (the other keeps them apart), and class 2's two runs are far from each other and from
    everything: eq. 3's minimum joins 0 and 1, each of class 2's runs takes a cluster. Class 1's runs are
    misnamed, joined by the confusing modality; the second class-2 run is misnamed alone (its cluster holds only
    its own class); both class-2 clusters are one sequence each. The first run's last 4 frames are class 1 in a
    class-0 sequence: misnamed as impure, whatever joined their sequence. Reading the minimum's modality from the
    wrong side, counting a cluster's own class as a mate, or taking an impure frame's sequence's class for its
    own, fails this."""
    import error_kinds
    from terrain.clustering import FeatureSwitchingClustering, HungarianMap

    lengths, classes = [30, 20, 20, 30, 20, 20], [0, 1, 2, 0, 1, 2]
    confused = {0: (0.0, 0.0), 1: (0.0, 0.0), "2a": (10.0, 0.0), "2b": (0.0, 10.0)}
    apart = {0: (0.0, 0.0), 1: (5.0, 5.0), "2a": (-10.0, 0.0), "2b": (0.0, -10.0)}
    keys = [0, 1, "2a", 0, 1, "2b"]
    z = {name: np.repeat([side[k] for k in keys], lengths, axis=0) for name, side in
         (("confused", confused), ("apart", apart))}
    X = {"audio": z["confused"], "visual": z["apart"]} if confusing == "audio" else \
        {"audio": z["apart"], "visual": z["confused"]}
    truth = np.repeat(classes, lengths)
    truth[26:30] = 1
    runs = np.repeat(np.arange(6), lengths)
    fitted = FeatureSwitchingClustering(3, scale="median").fit(X, sequences=runs)
    wrong = HungarianMap().fit(truth, fitted.labels_, 3).transform(fitted.labels_) != truth
    assert wrong.sum() == 64  # class 1's 40 + 4 frames and one of class 2's runs
    split = error_kinds.stretch_by(fitted, truth, wrong)
    other = "visual" if confusing == "audio" else "audio"
    assert split == pytest.approx({"impure": 100 * 4 / 140, f"by_{confusing}": 100 * 40 / 140, f"by_{other}": 0.0,
                                   "alone": 100 * 20 / 140, "beyond": 0.0,
                                   "in_one_sequence_clusters": 100 * 40 / 140})
    # a misnamed sequence with impure frames too: 3 class-2 frames in the first class-1 run are impure, the run's
    # other 17 frames still count by the modality (counting the whole sequence there would give 20)
    truth2 = truth.copy()
    truth2[30:33] = 2
    wrong2 = HungarianMap().fit(truth2, fitted.labels_, 3).transform(fitted.labels_) != truth2
    split2 = error_kinds.stretch_by(fitted, truth2, wrong2)
    assert split2["impure"] == pytest.approx(100 * 7 / 140)
    assert split2[f"by_{confusing}"] == pytest.approx(100 * 37 / 140)


def test_error_kinds_count_a_sequence_past_max_sequences_as_beyond():
    """max_sequences=3 keeps the three longest of four pure runs in eq. 3's matrix; the shortest (class 1's
    second run, 10 frames) joins its nearest cluster afterwards. Were it misnamed it would count as beyond, not
    as alone or by a modality (it has no row in the matrices): here it is named wrong on purpose by its truth."""
    import error_kinds
    from terrain.clustering import FeatureSwitchingClustering

    lengths = [30, 30, 30, 10]
    audio = np.repeat([[0.0], [10.0], [20.0], [10.0]], lengths, axis=0)
    runs = np.repeat(np.arange(4), lengths)
    fitted = FeatureSwitchingClustering(3, max_sequences=3).fit({"audio": audio, "visual": audio}, sequences=runs)
    assert fitted.n_reference_sequences_ == 3 and fitted.labels_[-1] == fitted.labels_[30]
    truth = np.repeat([0, 1, 2, 0], lengths)  # the short run is class 0, put with class 1's run: misnamed
    wrong = np.zeros(len(truth), dtype=bool)
    wrong[90:] = True
    split = error_kinds.stretch_by(fitted, truth, wrong)
    assert split["beyond"] == pytest.approx(100 * 10 / 100)
    assert split["by_audio"] == split["by_visual"] == split["alone"] == split["impure"] == 0.0


def test_error_kinds_class_distances_average_each_two_classes_sequence_pairs():
    """Two classes, two runs each, given as the sequences: the within-class average is over the class's distinct
    pairs (its zero diagonal left out: 1.0, not 0.5), the between-class one over all pairs; the minimum is taken
    pair by pair, before averaging."""
    import error_kinds
    from terrain.clustering import FeatureSwitchingClustering

    lengths = [10, 10, 10, 10]
    audio = np.repeat([[0.0], [1.0], [3.0], [4.0]], lengths, axis=0)
    visual = np.repeat([[0.0], [4.0], [0.0], [4.0]], lengths, axis=0)
    truth = np.repeat([0, 0, 1, 1], lengths)
    fitted = FeatureSwitchingClustering(2).fit({"audio": audio, "visual": visual},
                                               sequences=np.repeat(np.arange(4), lengths))
    got = error_kinds.class_distances(fitted, truth, 2)
    assert got["audio"] == pytest.approx(np.array([[1.0, 3.0], [3.0, 1.0]]))  # between: 3, 4, 2, 3
    assert got["visual"] == pytest.approx(np.array([[4.0, 2.0], [2.0, 4.0]]))  # between: 0, 4, 4, 0
    # between, pair by pair: min(3, 0), min(4, 4), min(2, 4), min(3, 0) -> 1.5 (the minimum of the two averages
    # would be 2.0); within: min(1, 4) -> 1.0
    assert got["min"] == pytest.approx(np.array([[1.0, 1.5], [1.5, 1.0]]))


def test_sequence_class_table_refuses_negative_and_huge_ids():
    """np.add.at would wrap a negative id onto the last row or column without a word; a huge id would raise
    MemoryError."""
    from terrain.clustering.diagnostics import sequence_class_table

    with pytest.raises(ValueError, match="labels_true and sequence_ids must be non-negative"):
        sequence_class_table([0, -1], [0, 0])
    with pytest.raises(ValueError, match="labels_true and sequence_ids must be non-negative"):
        sequence_class_table([0, 1], [-1, 0])
    # ... and a stray huge id is refused by name before a table with a row per id is allocated
    with pytest.raises(ValueError, match=r"sequence_ids go up to 1000000000000 for 2 frames: they must be below the "
                                         r"frame count"):
        sequence_class_table([0, 1], [0, 10 ** 12])
    assert sequence_class_table([0, 1], [0, 1]).tolist() == [[1, 0], [0, 1]]


def test_texture_scale_at_scale_one_is_the_shipped_statistic_and_coarser_scales_drop_finer_texture():
    """bench/texture_scale.py: scale 1 is image_statistics itself (else the screen's baseline is not what ships);
    at scale 2 one-pixel stripes leave the neighbour differences but not the standard deviation; the heading gap
    is the mean absolute difference of two segments' means, nan without a pair; a scale that leaves fewer than
    two blocks is refused by name."""
    import torch

    import texture_scale
    from terrain.models.components import image_statistics

    images = torch.rand(2, 3, 16, 16)
    np.testing.assert_allclose(texture_scale.pooled_statistics(images, 1), image_statistics(images), rtol=1e-6)
    stripes = torch.zeros(1, 3, 8, 8)
    stripes[..., ::2] = 1.0
    fine, coarse = (texture_scale.pooled_statistics(stripes, s)[0] for s in (1, 2))
    assert fine[9:].tolist() == [1.0] * 3 and coarse[9:].tolist() == [0.0] * 3
    np.testing.assert_allclose(coarse[:6], fine[:6])
    variants = texture_scale.variant_statistics(torch.rand(1, 3, 16, 16))
    assert set(variants) == set(texture_scale.VARIANTS)
    z = np.array([[0.0, 0.0], [2.0, 4.0], [2.0, 4.0]])
    assert texture_scale.heading_gap(z, np.array([0, 1, 1]), [(0, 1)]) == 3.0
    assert np.isnan(texture_scale.heading_gap(z, np.array([0, 1, 1]), []))
    with pytest.raises(ValueError, match="leave at least 2 blocks per side, got 8"):
        texture_scale.pooled_statistics(stripes, 8)


BENCH = Path(__file__).resolve().parent.parent / "bench"


@pytest.mark.parametrize("name", sorted(p.stem for p in BENCH.glob("*.py") if ">>> " in p.read_text()))
def test_the_bench_examples_hold(name):
    """The >>> examples in bench/ (pytest collects doctests from terrain/ only): an example that no longer holds
    after a change to its function fails here."""
    import doctest
    import importlib

    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0
