"""A scene recorded in several drives: one split of several recordings (docs/DATASET.md, "Several drives")."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from helpers import make_cfg, make_recorded_split, read_csv
from terrain.clustering import FeatureSwitchingClustering
from terrain.clustering.sequences import recording_blocks
from terrain.datamodules.features import FeatureConfig, FrameStack, load_split_features
from terrain.datamodules.scene import SceneFormatError, read_scene_info, split_recordings, write_scene_info, write_split

CFG = FeatureConfig(crop_size=None)


def make_drives(root: Path, drives=(("d1", 40, ("A", "B")), ("d2", 50, ("B", "A"))), rate: int = 22050) -> Path:
    """Two drives per split; in each the terrain changes half-way (d1: A then B, d2: B then A)."""
    rng = np.random.default_rng(0)
    root.mkdir(parents=True, exist_ok=True)
    write_scene_info(root, root.name, 30.0, ("A", "B"))
    for split in ("train", "test"):
        for name, n, order in drives:
            labels = [order[0]] * (n // 2) + [order[1]] * (n - n // 2)
            level = {"A": 0.05, "B": 0.3}
            audio = np.concatenate([level[c] * rng.standard_normal(rate // 30) for c in labels] +
                                   [0.1 * rng.standard_normal(rate // 10)]).astype(np.float32)
            frames = [np.full((160, 160, 3), 60 if c == "A" else 180, np.uint8) for c in labels]
            write_split(root / split / name, frames, audio[:, None], rate, 30.0, labels=labels, as_frames_folder=True)
    return root


def test_a_split_of_drives_is_one_split_with_drive_ids(tmp_path):
    root = make_drives(tmp_path / "scene")
    scene = read_scene_info(root)
    assert [p.name for p in split_recordings(scene, "train")] == ["d1", "d2"]
    cache = tmp_path / "cache"
    feats = load_split_features(scene, "train", CFG, cache)
    assert feats.n_frames == 90 and isinstance(feats.images, FrameStack) and feats.images.shape == (90, 128, 128, 3)
    assert feats.recordings == ("d1", "d2") and (feats.recording_ids == np.repeat([0, 1], [40, 50])).all()
    assert feats.labels.tolist() == [0] * 20 + [1] * 20 + [1] * 25 + [0] * 25
    # each drive is extracted and cached on its own, and reads back the same as on its own
    assert sorted(re.sub(r"-[0-9a-f]{20}$", "", p.name) for p in cache.iterdir()) == ["scene-train-d1", "scene-train-d2"]
    alone = load_split_features(read_scene_info(root), "train", CFG, None)  # in memory, not streamed to the cache
    np.testing.assert_array_equal(alone.mfcc, feats.mfcc)
    np.testing.assert_array_equal(np.asarray(alone.images), np.asarray(feats.images))
    # the stacked frames index as one array: ints, slices, index arrays
    whole = np.asarray(feats.images)
    assert whole.shape == (90, 128, 128, 3)
    np.testing.assert_array_equal(feats.images[41], whole[41])
    np.testing.assert_array_equal(feats.images[35:45], whole[35:45])
    np.testing.assert_array_equal(feats.images[[0, 39, 40, 89]], whole[[0, 39, 40, 89]])


def test_drives_are_named_in_natural_order(tmp_path):
    root = make_drives(tmp_path / "scene", drives=(("drive_10", 30, ("A", "B")), ("drive_9", 30, ("B", "A"))))
    assert [p.name for p in split_recordings(read_scene_info(root), "train")] == ["drive_9", "drive_10"]


def test_no_sequence_runs_across_two_drives():
    """The same audio on both sides of a drive boundary: without recording_ids one sequence, with them two."""
    rng = np.random.default_rng(0)
    audio = np.r_[np.zeros((30, 2)), np.full((30, 2), 5.0), np.full((30, 2), 5.0)] + 0.01 * rng.standard_normal((90, 2))
    X = {"audio": audio, "visual": rng.standard_normal((90, 2))}
    drives = np.repeat([0, 1], [45, 45])
    joined = FeatureSwitchingClustering(n_clusters=2, n_sequence_components=2).fit(X)
    apart = FeatureSwitchingClustering(n_clusters=2, n_sequence_components=2).fit(X, recording_ids=drives)
    assert joined.n_sequences_ == 2 and apart.n_sequences_ == 3
    assert (apart.sequence_ids_[:45] < apart.sequence_ids_[45]).all()
    assert len(set(apart.sequence_ids_[:45]) & set(apart.sequence_ids_[45:])) == 0


def test_the_lag_shift_stays_within_each_drive():
    """Audio frame t + lag pairs with camera frame t: at a drive's end it must not take the next drive's audio."""
    audio = np.r_[np.zeros((20, 1)), np.full((20, 1), 9.0)]
    X = {"audio": np.hstack([audio, audio]), "visual": np.zeros((40, 2))}
    model = FeatureSwitchingClustering(n_clusters=2, n_sequence_components=2, lag_frames=5)
    model.fit(X, recording_ids=np.repeat([0, 1], 20))
    assert len(set(model.audio_labels_[:20])) == 1  # without the per-drive shift, frames 15-19 would hear drive 2


@pytest.mark.parametrize("damage, message", [
    ("no_audio", r"train/d2: missing audio \(expected one of audio.wav, audio.flac\)"),
    ("no_video", r"train/d2: a drive folder needs a video"),
    ("mixed", r"train: holds a recording \(video.mp4\) and drive folders \(d1, d2\)"),
    ("labels_in_one", r"train: drives \['d2'\] have no labels.csv while the others have one"),
])
def test_a_malformed_drive_is_named(tmp_path, damage, message):
    root = make_drives(tmp_path / "scene")
    d2 = root / "train" / "d2"
    if damage == "no_audio":
        (d2 / "audio.wav").unlink()
    elif damage == "no_video":
        for f in (d2 / "frames").iterdir():
            f.unlink()
        (d2 / "frames").rmdir()
    elif damage == "mixed":
        (root / "train" / "video.mp4").write_bytes(b"")
    else:
        (d2 / "labels.csv").unlink()
    with pytest.raises(SceneFormatError, match=message):
        load_split_features(read_scene_info(root), "train", CFG, None)


def test_predict_asks_for_one_drive(tmp_path):
    from terrain.predict import frame_source

    root = make_drives(tmp_path / "scene")
    with pytest.raises(SceneFormatError, match=r"test: holds drive folders \(d1, d2\); give one drive's folder"):
        frame_source(root / "test")
    assert frame_source(root / "test" / "d1")[0] == root / "test" / "d1" / "frames"
    scene = make_recorded_split(tmp_path / "whole")  # a scene's root: its folders are splits, not drives
    with pytest.raises(SceneFormatError, match=r"whole: a scene's root \(splits: test, train\); give a split "
                                               r"folder \(whole/test\), one drive of it, or a video"):
        frame_source(scene)
    drives_scene = make_drives(tmp_path / "ds")  # a root whose splits hold drives: no video in train/ itself
    with pytest.raises(SceneFormatError, match=r"ds: a scene's root \(splits: test, train\)"):
        frame_source(drives_scene)


@pytest.mark.slow
def test_a_two_drive_scene_runs_end_to_end(tmp_path):
    from terrain.train import train

    make_drives(tmp_path / "data" / "drives", drives=(("d1", 120, ("A", "B")), ("d2", 150, ("B", "A"))))
    cfg = make_cfg(tmp_path, tmp_path / "data", "debug=fast", "scene=recorded", "scene.name=drives", "threads=1",
                   "data.features.crop_size=null")
    train(cfg)
    rows = read_csv(tmp_path / "run" / "pseudo_labels.csv")
    assert len(rows) == 270 and [r["recording"] for r in rows] == ["d1"] * 120 + ["d2"] * 150
    import json

    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["n_train_frames"] == 270 and metrics["n_test_frames"] == 270 and "accuracy" in metrics["test"]
    tested = read_csv(tmp_path / "run" / "test_predictions.csv")
    assert [r["recording"] for r in tested] == ["d1"] * 120 + ["d2"] * 150


def test_drives_with_frames_of_different_sizes_are_refused(tmp_path):
    import cv2

    root = make_drives(tmp_path / "scene")
    for path in (root / "train" / "d2" / "frames").iterdir():
        cv2.imwrite(str(path), np.zeros((120, 200, 3), np.uint8))
    with pytest.raises(SceneFormatError, match=r"train: its drives have frames of different sizes \(d1 160x160, "
                                               r"d2 200x120\)"):
        load_split_features(read_scene_info(root), "train", CFG, None)


def test_drive_names_that_number_one_drive_twice_are_refused(tmp_path):
    root = make_drives(tmp_path / "scene", drives=(("7", 30, ("A", "B")), ("007", 30, ("B", "A"))))
    with pytest.raises(SceneFormatError, match=r"train: drives 007 and 7 have no order"):
        split_recordings(read_scene_info(root), "train")


def test_frame_stack_indexes_like_the_joined_array():
    parts = [np.arange(n * 2, dtype=np.uint8).reshape(n, 2) + 10 * i for i, n in enumerate((3, 1, 4))]
    stack, whole = FrameStack(parts), np.concatenate(parts)
    for key in (0, -1, 3, slice(None), slice(1, 7, 2), slice(None, None, -1), [], [-1, 0, 3, 3],
                np.array([7, 2]), whole[:, 0] > 20):
        np.testing.assert_array_equal(stack[key], whole[key])
    for bad in (8, -9, [8], np.zeros((2, 2), int)):
        with pytest.raises(IndexError):
            stack[bad]


def test_predict_takes_the_fps_of_a_drives_scene():
    """<scene>/test/<drive>: scene.yaml is two levels up; without it the container rate goes unchecked."""
    from terrain.predict import frame_source

    import tempfile

    root = make_drives(Path(tempfile.mkdtemp()) / "scene")
    assert frame_source(root / "test" / "d1") == (root / "test" / "d1" / "frames", 30.0)


def test_the_lag_estimate_pairs_frames_within_each_drive():
    """Two drives whose audio leads the picture by 4 frames: found with frames paired within each drive (the
    joined length would pair frames across drives). The largest lag tried is bounded by the longest drive."""
    from terrain.clustering.lag import estimate_lag

    rng = np.random.default_rng(0)
    blocks, audio, visual = [], [], []
    for start, n in ((0, 200), (200, 160)):
        terrain = np.repeat(rng.integers(0, 3, n // 20 + 1), 20)[:n]
        visual.append(np.eye(3)[terrain] + 0.05 * rng.standard_normal((n, 3)))
        audio.append(np.eye(3)[np.r_[terrain[:4], terrain[:-4]]] + 0.05 * rng.standard_normal((n, 3)))
        blocks.append(slice(start, start + n))
    lag = estimate_lag(np.concatenate(audio), np.concatenate(visual), 10, 3, 0, blocks)
    assert lag.frames == 4
    with pytest.raises(ValueError, match=r"max_lag must be in \[0, n_frames / 2\) = \[0, 100\) \(longest "
                                         r"recording\), got 100"):
        estimate_lag(np.concatenate(audio), np.concatenate(visual), 100, 3, 0, blocks)


def _drives_with_a_lead(lengths, lead, seed=0):
    """Latents of drives whose camera leads the wheel by ``lead`` frames (terrain stretches of 60 frames)."""
    rng = np.random.default_rng(seed)
    audio, visual, ids = [], [], []
    for drive, n in enumerate(lengths):
        terrain = np.repeat(rng.permutation(np.resize(np.arange(3), n // 60 + 2)), 60)[:n + lead]
        visual.append(np.eye(3)[terrain[lead:]] + 0.3 * rng.standard_normal((n, 3)))
        audio.append(np.eye(3)[terrain[:n]] + 0.3 * rng.standard_normal((n, 3)))
        ids.append(np.full(n, drive))
    return {"audio": np.concatenate(audio), "visual": np.concatenate(visual)}, np.concatenate(ids)


def test_a_short_drive_neither_bounds_nor_joins_the_lag_estimate():
    """A 600-frame drive and a 30-frame one, the camera 25 frames ahead: the short drive cannot pair frames 25
    apart, so it is left out of the estimate and the lead is found on the long one (bounding the search by the
    shortest drive, as before, stopped it at 14 frames: refused at the bound, no lag applied to either drive).
    The shift is applied to both drives."""
    from terrain.clustering.lag import estimate_lag, paired_blocks, shift_earlier

    X, ids = _drives_with_a_lead((600, 30), lead=25)
    blocks = recording_blocks(ids, len(ids))
    assert paired_blocks(blocks, 40) == [slice(0, 600)] and paired_blocks(blocks, 0) == blocks
    assert abs(estimate_lag(X["audio"], X["visual"], 40, 3, 0, blocks).frames - 25) <= 1
    model = FeatureSwitchingClustering(3, scale="median", lag_frames="auto", max_lag_frames=40)
    with pytest.warns(UserWarning, match=r"1 of 2 drives are at most twice the camera-wheel lag \(2[456] frames\) "
                                         r"long \(frames 600-629\)"):
        model.fit(X, recording_ids=ids)
    assert abs(model.lag_frames_ - 25) <= 1 and not model.lag_at_search_bound_
    # the estimate is applied to the short drive too: the fit is that of both drives' audio shifted beforehand
    shifted = np.concatenate([shift_earlier(X["audio"][b], model.lag_frames_) for b in blocks])
    unshifted = FeatureSwitchingClustering(3, scale="median").fit({**X, "audio": shifted}, recording_ids=ids)
    np.testing.assert_array_equal(model.labels_, unshifted.labels_)


def test_the_pairing_rule_and_the_short_drive_warning_at_their_cut_offs():
    """With a lag of 10 frames a drive of 22 frames is paired in the estimate and one of 21 is not (the lag must
    be under half the length, rounded down); a drive of 20 frames, half of them paired with its last audio frame
    repeated, is warned of and one of 21 is not."""
    import warnings

    from terrain.clustering.lag import paired_blocks

    blocks = [slice(0, 100), slice(100, 121), slice(121, 143)]
    assert paired_blocks(blocks, 10) == [slice(0, 100), slice(121, 143)]
    X, ids = _drives_with_a_lead((100, 20), lead=0)
    with pytest.warns(UserWarning, match=r"1 of 2 drives .* \(frames 100-119\)"):
        FeatureSwitchingClustering(3, scale="median", lag_frames=10).fit(X, recording_ids=ids)
    X, ids = _drives_with_a_lead((100, 21), lead=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        FeatureSwitchingClustering(3, scale="median", lag_frames=10).fit(X, recording_ids=ids)


def test_a_drive_no_longer_than_the_lag_hears_its_last_frame_only():
    """An 8-frame drive before a 100-frame one, lag 10: every frame of the short drive is paired with a copy of
    its own last audio frame (not the next drive's audio, as a shift over the whole split would pair it, and not
    an empty or wrapped slice), so it is one sequence with one pseudo label; the long drive keeps its own
    sequences, none shared with the short one; it is warned of. The short drive's audio changes terrain half-way
    and the next drive starts on a third terrain, so unshifted, wrapped or shifted across the drives its frames
    would not all hear one frame."""
    X, ids = _drives_with_a_lead((8, 100), lead=0)
    X["audio"][:8] = np.eye(3)[np.repeat([0, 1], 4)]
    X["audio"][8:30] = np.eye(3)[2]
    model = FeatureSwitchingClustering(3, scale="median", lag_frames=10)
    with pytest.warns(UserWarning, match=r"1 of 2 drives .* \(frames 0-7\)"):
        model.fit(X, recording_ids=ids)
    assert len(model.labels_) == 108
    assert len(set(model.sequence_ids_[:8])) == 1 and len(set(model.labels_[:8])) == 1
    assert model.audio_labels_[0] == model.audio_labels_[7] != model.audio_labels_[8]
    assert not set(model.sequence_ids_[:8]) & set(model.sequence_ids_[8:])


def test_a_consensus_warns_of_a_short_drive_once_at_its_caller():
    """Nine members each fit with the applied lag; the user is told once, at the line that fitted the consensus
    (each member's warning pointed into joblib's threads or the consensus)."""
    import warnings

    from terrain.clustering import ConsensusClustering

    X, ids = _drives_with_a_lead((100, 20), lead=0)
    consensus = ConsensusClustering(FeatureSwitchingClustering(scale="median", lag_frames=10), n_clusters=3,
                                    components_per_cluster=[1, 2, 3], n_seeds=3)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        consensus.fit(X, recording_ids=ids)
    short = [w for w in caught if "at most twice the camera-wheel lag" in str(w.message)]
    assert len(short) == 1 and short[0].filename == __file__, [(w.filename, str(w.message)) for w in short]
    assert "(frames 100-119)" in str(short[0].message)


def test_a_one_frame_drive_is_clustered_with_the_audio_fallback():
    """A drive of a single frame (a split's last frame, say) pairs only with itself: the fallback's agreement at
    lag 0 and a lag search bounded by the longest drive both take it (the shortest drive's bound was "[0, 0)", a
    ValueError whatever the lag)."""
    X, ids = _drives_with_a_lead((300, 1), lead=0)
    X["mfcc"] = X["audio"] + 0.1
    model = FeatureSwitchingClustering(3, scale="median", lag_frames="auto", max_lag_frames=40,
                                       audio_fallback_keys=["mfcc"])
    model.fit(X, recording_ids=ids)
    assert model.audio_agreement_ > 90 and not model.audio_fallback_ and len(model.labels_) == 301


def test_flicker_merging_stays_within_each_drive():
    rng = np.random.default_rng(0)
    audio = np.r_[np.zeros((40, 2)), np.full((2, 2), 5.0), np.zeros((40, 2))] + 0.01 * rng.standard_normal((82, 2))
    X = {"audio": audio, "visual": rng.standard_normal((82, 2))}
    drives = np.repeat([0, 1], [41, 41])  # the 2-frame blip is split 1 + 1 across the boundary
    model = FeatureSwitchingClustering(n_clusters=2, n_sequence_components=2, min_sequence_frames=3)
    model.fit(X, recording_ids=drives)
    assert len(set(model.sequence_ids_[:41]) & set(model.sequence_ids_[41:])) == 0
    with pytest.raises(ValueError, match=r"recording_ids has 10 entries for 82 frames"):
        model.fit(X, recording_ids=np.zeros(10, int))



def test_a_consensus_warns_of_too_few_segments_at_its_caller():
    """Members that each found one sequence for three clusters: the consensus warns once for them and once of its
    own segments, both at the line that fitted it (each member warned from joblib's threads; the consensus's own
    warning pointed into consensus.py)."""
    import warnings

    from terrain.clustering import ConsensusClustering

    X, _ = _drives_with_a_lead((120,), lead=0)
    consensus = ConsensusClustering(FeatureSwitchingClustering(n_sequence_components=1), n_clusters=3,
                                    components_per_cluster=[1, 2], n_seeds=2)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        consensus.fit(X)
    told = [(w.filename, str(w.message)) for w in caught]
    own = [name for name, message in told if "consensus segments to merge" in message]
    members = [(name, text) for name, text in told if "sequences to merge" in text and "consensus" not in text]
    assert own == [__file__], told
    assert members == [(__file__, "4 of 4 fits had only 1 sequences to merge into n_clusters=3: their labels "
                                  "have fewer clusters (the audio EM found too few sequences; raise "
                                  "n_sequence_components)")]


def _warnings_in_turns(silenced, warn) -> tuple[int, int, int]:
    """How many warnings ``warn()`` gives in a worker thread inside ``silenced()``, in this thread meanwhile, and
    in the worker after the block. The two threads take turns: no two catch_warnings blocks overlap."""
    import threading
    import warnings

    def warned() -> int:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            warn()
        return len(caught)

    inside, after = [], []
    entered, done = threading.Event(), threading.Event()

    def worker_fit():
        with silenced():
            inside.append(warned())
            entered.set()
            assert done.wait(5)
        after.append(warned())

    worker = threading.Thread(target=worker_fit)
    worker.start()
    assert entered.wait(5)
    other = warned()  # this thread, while the worker is inside the block
    done.set()
    worker.join(5)
    assert not worker.is_alive()
    return inside[0], other, after[0]


def test_a_members_warnings_are_silenced_in_its_thread_only():
    """A consensus silences its members' warnings in the threads they run in, not process-wide (it may itself be
    fitted in a baseline thread while other fits warn): another thread still warns meanwhile, the silenced thread
    warns again after the block, and an error inside the block does not leave it silenced."""
    from terrain.clustering.lag import warn_short_drives
    from terrain.clustering.quiet import as_member

    def warn():
        warn_short_drives([slice(0, 10)], lag=10)

    assert _warnings_in_turns(as_member, warn) == (0, 1, 1)
    with pytest.raises(RuntimeError, match="a member's fit failed"):
        with as_member():
            raise RuntimeError("a member's fit failed")
    with pytest.warns(UserWarning, match="at most twice the camera-wheel lag"):
        warn()


def test_a_diagnostic_refit_is_unwarned_in_its_thread_only(monkeypatch):
    """true_run_merge_nmi refits the merge on the true runs: fewer runs than clusters would warn of a shortfall the
    run does not have, so the refit gives none of the clustering's warnings; silenced per thread (quiet.unwarned),
    not through the process-wide filters (catch_warnings there silenced every thread's warnings at once): another
    thread still warns meanwhile, and the thread warns again after the block or an error inside it."""
    import warnings

    from terrain.clustering import true_run_merge_nmi
    from terrain.clustering.lag import warn_at_search_bound
    from terrain.clustering.quiet import unwarned

    X, ids = _drives_with_a_lead((200,), lead=0)
    truth = np.repeat([0, 1], 100)  # two true runs for n_clusters=3
    fitted = FeatureSwitchingClustering(3, scale="median").fit(X)
    with pytest.warns(UserWarning, match="only 2 sequences to merge into n_clusters=3"):  # the refit, warned
        FeatureSwitchingClustering(3, scale="median").fit(X, sequences=truth)
    seen_filters = []  # the process-wide filters while the refit runs: left as they were (no "ignore" pushed)
    fit = FeatureSwitchingClustering.fit

    def recording_fit(self, *args, **kwargs):
        seen_filters.append(list(warnings.filters))
        return fit(self, *args, **kwargs)

    monkeypatch.setattr(FeatureSwitchingClustering, "fit", recording_fit)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        before = list(warnings.filters)
        assert 0 <= true_run_merge_nmi(fitted, X, truth) <= 100
    assert seen_filters == [before]

    assert _warnings_in_turns(unwarned, lambda: warn_at_search_bound(90)) == (0, 1, 1)
    with pytest.raises(RuntimeError, match="the refit failed"):
        with unwarned():
            raise RuntimeError("the refit failed")
    with pytest.warns(UserWarning, match="at the search bound"):
        warn_at_search_bound(90)


def test_a_consensus_fitting_members_in_threads_warns_once():
    """With its members in joblib's threads (n_jobs=2), the consensus still gives the short-drive warning once, at
    its caller (lag 10, a 20-frame drive): each member is silenced in the thread it runs in (silencing the calling
    thread around the pool would let the workers warn)."""
    import warnings

    from terrain.clustering import ConsensusClustering

    X, ids = _drives_with_a_lead((100, 20), lead=0)
    consensus = ConsensusClustering(FeatureSwitchingClustering(scale="median", lag_frames=10), n_clusters=3,
                                    components_per_cluster=[1, 2, 3], n_seeds=2, n_jobs=2)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        consensus.fit(X, recording_ids=ids)
    short = [(w.filename, str(w.message)) for w in caught if "at most twice the camera-wheel lag" in str(w.message)]
    assert len(short) == 1 and short[0][0] == __file__, short


def test_drives_at_two_rates_analysed_at_their_own_are_refused(tmp_path):
    """sample_rate=null analyses each recording at its own rate, so drives at 200 and 400 Hz would give MFCCs of
    different bands, joined and standardised as one: refused naming both files; the test split, whose drives
    share one rate, is read."""
    root = make_drives(tmp_path / "scene", rate=400)
    d1 = root / "train" / "d1" / "audio.wav"
    import soundfile as sf

    data, _ = sf.read(str(d1))
    sf.write(str(d1), data[::2], 200)
    scene = read_scene_info(root)
    with pytest.raises(SceneFormatError, match=r"with data.features.sample_rate=null each recording is analysed at "
                                               r"its own rate, but they differ \(train/d1/audio.wav 200 Hz, "
                                               r"train/d2/audio.wav 400 Hz\)"):
        load_split_features(scene, "train", FeatureConfig(crop_size=None, sample_rate=None), None)
    assert load_split_features(scene, "test", FeatureConfig(crop_size=None, sample_rate=None), None).n_frames == 90
