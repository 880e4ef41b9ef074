"""Hostile inputs and faults (issue "Hostile inputs and faults"; docs/RELIABILITY.md lists each case).

Every test reproduces one case that used to run code, write outside the data, finish with a wrong result, or end in
a bare traceback, and checks what happens now: a message naming the file or key, or a warned, documented behaviour.
"""

from __future__ import annotations

import json
import logging
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from helpers import ROOT, make_cfg, make_recorded_split, read_csv
from terrain.clustering import ConsensusClustering, FeatureSwitchingClustering, FrameClustering
from terrain.datamodules import features as F
from terrain.datamodules.features import FeatureConfig, cache_entry, load_split_features
from terrain.datamodules.preprocessing import ImagePreprocessing
from terrain.datamodules.scene import SceneFormatError, iter_frames, read_scene_info, video_source
from terrain.io import (OWNER_FILE, _identity, atomic_directory, atomic_write_json, discard_directory,
                        remove_stale_temporaries)

CFG = FeatureConfig(crop_size=None)


def load(root: Path, split: str = "train", cache: Path | None = None, cfg: FeatureConfig = CFG):
    return load_split_features(read_scene_info(root), split, cfg, cache)


def set_scene_yaml(root: Path, **changes) -> None:
    meta = yaml.safe_load((root / "scene.yaml").read_text())
    (root / "scene.yaml").write_text(yaml.safe_dump({**meta, **changes}))


# ------------------------------------------------------------------------------------------------- security


@pytest.mark.parametrize("name", ["../../escaped", "/tmp/terrain_escaped", "a/../../b"])
def test_scene_name_never_chooses_where_the_cache_is_written(tmp_path, name):
    root = make_recorded_split(tmp_path / "data" / "s", n_frames=30)
    set_scene_yaml(root, name=name)
    cache = tmp_path / "data" / "cache"
    load(root, cache=cache)
    scene = read_scene_info(root)
    entry = cache_entry(scene, scene.split_dir("train"), CFG, cache)
    assert entry.parent == cache and entry.is_dir()
    # where the old code wrote: cache_dir / name, i.e. beside data/, in /tmp, or beside the scene
    assert sorted(p.name for p in tmp_path.iterdir()) == ["data"]
    assert sorted(p.name for p in (tmp_path / "data").iterdir()) == ["cache", "s"]
    assert not list(Path("/tmp").glob("terrain_escaped*")) and not list(tmp_path.parent.glob("escaped*"))


def test_written_files_follow_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        atomic_write_json(tmp_path / "metrics.json", {"a": 1})
        with atomic_directory(tmp_path / "entry") as tmp:
            (tmp / "x.npy").write_bytes(b"x")
        root = make_recorded_split(tmp_path / "s", n_frames=30)
        load(root, cache=tmp_path / "cache")
    finally:
        os.umask(old)
    assert (tmp_path / "metrics.json").stat().st_mode & 0o777 == 0o644
    assert (tmp_path / "entry").stat().st_mode & 0o777 == 0o755
    assert not (tmp_path / "entry" / OWNER_FILE).exists()
    (entry,) = (tmp_path / "cache").iterdir()
    assert entry.stat().st_mode & 0o777 == 0o755


# ------------------------------------------------------------------------------------ silently wrong before


@pytest.mark.parametrize("names", [
    ["frame_9.png", "frame_10.png", "frame_11.png"],
    ["1614028376.25.png", "1614028376.5.png", "1614028377.05.png"],  # timestamps with a decimal part
])
def test_natural_order_of_frame_names(tmp_path, names):
    from terrain.datamodules.scene import frame_files

    for name in reversed(names):
        cv2.imwrite(str(tmp_path / name), np.zeros((8, 8, 3), np.uint8))
    assert [p.name for p in frame_files(tmp_path)] == names


def test_frames_are_sorted_by_number_not_as_text(tmp_path):
    root = make_recorded_split(tmp_path / "s", n_frames=12)
    frames = root / "train" / "frames"
    for i, path in enumerate(sorted(frames.iterdir())):  # 000000.png ... -> 0.png ... 11.png, same images
        path.rename(frames / f"{i}.png")
    got = [int(f[0, 0, 0]) for f in iter_frames(frames)]
    assert got == [(i * 5) % 256 for i in range(12)]  # make_recorded_split paints frame i with grey i * 5


def test_frame_names_that_number_one_frame_twice_are_refused(tmp_path):
    root = make_recorded_split(tmp_path / "s", n_frames=12)
    frames = root / "train" / "frames"
    (frames / "000007.png").rename(frames / "7.png")
    (frames / "000008.png").rename(frames / "007.png")
    with pytest.raises(SceneFormatError, match=r"frames: 007.png and 7.png number the same frame"):
        load(root)


def test_frames_folder_with_mixed_sizes_is_refused(tmp_path):
    root = make_recorded_split(tmp_path / "s", n_frames=12)
    odd = root / "train" / "frames" / "000005.png"
    cv2.imwrite(str(odd), np.zeros((100, 150, 3), np.uint8))
    with pytest.raises(SceneFormatError, match=re.escape(str(odd)) + r": 150x100 pixels, but 000000.png is 160x160"):
        load(root)


def test_a_split_with_two_video_sources_is_refused(tmp_path):
    root = make_recorded_split(tmp_path / "s", n_frames=12, frames_folder=False)
    (root / "train" / "frames").mkdir()
    with pytest.raises(SceneFormatError, match=r"train: holds video.mp4 and frames; a split has one video source"):
        video_source(root / "train")


def test_predict_reads_a_split_directory_as_its_video_whatever_image_lies_beside(tmp_path, caplog):
    from terrain.predict import frame_source

    root = make_recorded_split(tmp_path / "s", n_frames=12, frames_folder=False)
    cv2.imwrite(str(root / "test" / "snapshot.png"), np.zeros((160, 160, 3), np.uint8))
    with caplog.at_level(logging.WARNING):
        source, fps = frame_source(root / "test")
    assert source == root / "test" / "video.mp4" and fps == 30.0
    assert "ignoring 1 image(s) beside video.mp4 (snapshot.png)" in caplog.text


def test_class_names_with_surrounding_spaces_are_refused(tmp_path):
    root = make_recorded_split(tmp_path / "s", n_frames=12)
    set_scene_yaml(root, classes=["Tile ", "B"])
    with pytest.raises(SceneFormatError, match=r"scene.yaml: class names must not start or end with spaces: \['Tile '\]"):
        read_scene_info(root)


@pytest.mark.parametrize("lag", [{"train": -3}, {"train": 2.5}, [22], {"train": True}, {"val": 3}])
def test_a_true_lag_that_is_no_frame_count_is_refused(tmp_path, lag):
    root = make_recorded_split(tmp_path / "s", n_frames=12)
    set_scene_yaml(root, synthetic={"camera_lag_frames": lag})
    with pytest.raises(SceneFormatError, match=r"scene.yaml: 'synthetic.camera_lag_frames' must map splits \(train, "
                                               r"test\) to non-negative whole frame counts, got " + re.escape(repr(lag))):
        read_scene_info(root)


@pytest.mark.parametrize("case, message", [
    ("anti_phase", r"the 2 channels cancel to silence when mixed to mono \(one channel in anti-phase\?\)"),
    ("constant", r"the audio is one constant value \(0.25\) throughout"),
])
def test_audio_is_checked_as_the_features_see_it(tmp_path, case, message):
    noise = 0.1 * np.random.default_rng(0).standard_normal(22050).astype(np.float32)
    audio = np.stack([noise, -noise], axis=1) if case == "anti_phase" else np.full((22050, 1), 0.25, np.float32)
    root = make_recorded_split(tmp_path / "s", n_frames=30, audio=audio)
    with pytest.raises(SceneFormatError, match=re.escape(str(root / "train" / "audio.wav")) + ": " + message):
        load(root)


@pytest.mark.parametrize("rate, sample_rate, message", [
    (1, None, r"at 1 Hz a 2.8 s window holds 3 samples, too few for 26 mel filters"),
    (1, 22050, r"recorded at 1 Hz, so it holds nothing above 0.5 Hz.*25 of 26 would see only resampling noise"),
    (2000, 22050, r"recorded at 2000 Hz.*set data.features.sample_rate=null"),
])
def test_a_rate_too_low_for_the_features_is_refused(tmp_path, rate, sample_rate, message):
    root = make_recorded_split(tmp_path / "s", n_frames=30, rate=rate, audio_s=1.0 + 3 / rate)
    with pytest.raises(SceneFormatError, match=message):
        load(root, cfg=FeatureConfig(crop_size=None, sample_rate=sample_rate))


def test_a_rate_that_leaves_only_the_top_filters_empty_is_warned(tmp_path, caplog):
    root = make_recorded_split(tmp_path / "s", n_frames=30, rate=16000)
    with caplog.at_level(logging.WARNING):
        load(root)
    assert re.search(r"recorded at 16000 Hz; \d of the 26 mel filters lie above its 8000 Hz band", caplog.text)


def test_the_realdev_vibration_rate_is_accepted():
    F.check_audio_rate(Path("audio.wav"), 300, FeatureConfig(sample_rate=None))  # realdev: 300 Hz, own rate


def test_more_clusters_than_frames_is_an_error():
    X = {"audio": np.random.default_rng(0).standard_normal((5, 2)), "visual": np.zeros((5, 2))}
    with pytest.raises(ValueError, match=r"n_clusters=6 exceeds the 5 frames to cluster"):
        FrameClustering(n_clusters=6).fit(X)
    with pytest.raises(ValueError, match=r"n_clusters=6 exceeds the 5 frames to cluster"):
        FeatureSwitchingClustering(n_clusters=6).fit(X)


def test_fewer_sequences_than_clusters_is_warned():
    rng = np.random.default_rng(0)
    audio = np.repeat([[0.0, 0.0], [5.0, 5.0]], 50, axis=0) + 0.01 * rng.standard_normal((100, 2))
    X = {"audio": audio, "visual": rng.standard_normal((100, 2))}
    with pytest.warns(UserWarning, match=r"only 2 sequences to merge into n_clusters=4: the pseudo labels have 2"):
        model = FeatureSwitchingClustering(n_clusters=4, components_per_cluster=1, n_sequence_components=2).fit(X)
    assert model.n_clusters_ == 2
    consensus = ConsensusClustering(FeatureSwitchingClustering(components_per_cluster=1, n_sequence_components=2),
                                    n_clusters=4, components_per_cluster=[1], n_seeds=2)
    with pytest.warns(UserWarning) as told:
        consensus.fit(X)
    assert consensus.n_clusters_ == 2
    messages = [str(w.message) for w in told]
    assert any(m.startswith("only 2 consensus segments to merge into n_clusters=4: the pseudo labels have 2 clusters")
               for m in messages), messages
    # its members' shortfall once, from the consensus (each member's own warning would be one per fit)
    assert [m for m in messages if "sequences to merge" in m and "consensus" not in m] == [
        "2 of 2 fits had only 2 sequences to merge into n_clusters=4: their labels have fewer clusters (the audio EM "
        "found too few sequences; raise n_sequence_components)"], messages


@pytest.mark.parametrize("key, value, message", [
    ("crop_size", 0, r"data.features.crop_size must be a whole number >= 1 or null, got 0"),
    ("image_size", 0, r"data.features.image_size must be a whole number >= 1, got 0"),
    ("chunk_frames", True, r"data.features.chunk_frames must be a whole number >= 1, got True"),
    ("window_s", float("nan"), r"data.features.window_s must be a number >= 0, got nan"),
    ("f_max", True, r"data.features.f_max=True must exceed f_min=0.0 \(or be null\)"),
    ("n_mfcc", 40, r"data.features.n_mfcc=40 exceeds n_mels=26"),
    ("window_s", 0.0, r"data.features.window_s must be > 0 seconds"),
])
def test_feature_parameters_without_a_meaning_are_refused(key, value, message):
    with pytest.raises(ValueError, match=message):
        FeatureConfig(**{key: value})


def test_numpy_feature_parameters_become_python_numbers():
    """The cache key is JSON: a NumPy scalar from a script's own config must not fail it later."""
    import numpy as np

    cfg = FeatureConfig(n_mfcc=np.int64(20), window_s=np.float32(2.5))
    assert type(cfg.n_mfcc) is int and type(cfg.window_s) is float and cfg.window_s == 2.5
    assert cfg == FeatureConfig(n_mfcc=20, window_s=2.5)


def test_predict_warns_when_frames_differ_in_size_from_training(tmp_path, caplog):
    from terrain.predict import CameraFrames

    root = make_recorded_split(tmp_path / "s", n_frames=4, size=(200, 160))
    prep = ImagePreprocessing(128, 64, (0.5,) * 3, (0.2,) * 3, source_size=(160, 160))
    with caplog.at_level(logging.WARNING):
        items = list(CameraFrames(root / "test" / "frames", None, prep, progress=False))
    assert len(items) == 4 and items[0]["image"].shape == (3, 64, 64)
    assert caplog.text.count("frames are 200x160 but the classifier was trained on 160x160 frames") == 1
    # the largest centred square of a frame of the same aspect ratio shows the same view: no warning
    square = ImagePreprocessing(None, 64, (0.5,) * 3, (0.2,) * 3, source_size=(100, 100))
    assert square.field_of_view_warning(np.zeros((160, 160, 3), np.uint8)) is None
    assert square.field_of_view_warning(np.zeros((160, 200, 3), np.uint8)) is not None


def test_predict_advice_for_a_small_video_names_no_training_key(tmp_path):
    prep = ImagePreprocessing(128, 64, (0.5,) * 3, (0.2,) * 3, source_size=(160, 160))
    with pytest.raises(SceneFormatError, match=r"smaller than the 128x128 centre crop \(the classifier was trained "
                                               r"on centre crops of 160x160 frames") as err:
        prep.crop(np.zeros((100, 120, 3), np.uint8), Path("small.mp4"))
    assert "data.features" not in str(err.value)


@pytest.mark.parametrize("damage", ["zeroed", "truncated", "shortened", "no_digests"])
def test_a_damaged_cache_entry_is_discarded_and_extracted_again(tmp_path, damage, caplog):
    root = make_recorded_split(tmp_path / "s", n_frames=30)
    cache = tmp_path / "cache"
    fresh = load(root, cache=cache).mfcc.copy()
    (entry,) = cache.iterdir()
    mfcc = entry / "mfcc.npy"
    if damage == "zeroed":
        np.save(mfcc, np.zeros_like(fresh))
    elif damage == "truncated":
        mfcc.write_bytes(mfcc.read_bytes()[:200])
    elif damage == "shortened":
        np.save(mfcc, fresh[:20])
    else:  # an entry written before digests existed
        meta = json.loads((entry / "meta.json").read_text())
        del meta["arrays"]
        (entry / "meta.json").write_text(json.dumps(meta))
    with caplog.at_level(logging.WARNING):
        again = load(root, cache=cache)
    assert "discarding this cache entry and extracting again" in caplog.text
    np.testing.assert_array_equal(again.mfcc, fresh)
    assert F.verify_entry(entry) is None


def test_leftovers_of_a_killed_extraction_are_removed_but_not_a_live_one(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    ident = _identity()
    hour_ago = time.time() - 3600
    for name, pid, when in ((".GHC-train-abc.partial-dead", dead.pid, hour_ago),
                            (".GHC-train-abc.partial-live", os.getpid(), hour_ago),
                            (".GHC-train-abc.partial-just-killed", dead.pid, time.time())):
        (tmp_path / name).mkdir()
        (tmp_path / name / OWNER_FILE).write_text(json.dumps({**ident, "pid": pid}))
        os.utime(tmp_path / name, (when, when))
    foreign = tmp_path / ".GHC-test-abc.partial-foreign"  # another machine's: judged by age only
    other_tool = tmp_path / ".com.google.Chrome.abc"  # not ours, however old
    for folder in (foreign, other_tool):
        folder.mkdir()
        (folder / OWNER_FILE).write_text(json.dumps({"host": "elsewhere", "pid": 1}))
        os.utime(folder, (time.time() - 3 * 86400,) * 2)
    removed = remove_stale_temporaries(tmp_path)
    assert sorted(p.name for p in removed) == [".GHC-test-abc.partial-foreign", ".GHC-train-abc.partial-dead"]
    assert all((tmp_path / n).is_dir() for n in (".GHC-train-abc.partial-live", ".GHC-train-abc.partial-just-killed",
                                                 ".com.google.Chrome.abc"))


def test_a_damaged_entry_is_moved_away_before_it_is_deleted(tmp_path, monkeypatch):
    """A run reading the entry keeps its files; a writer renaming a fresh copy into place finds the name free."""
    entry = tmp_path / "e"
    entry.mkdir()
    (entry / "mfcc.npy").write_bytes(b"x")
    seen = []
    real_rmtree = shutil.rmtree
    monkeypatch.setattr(shutil, "rmtree", lambda p, **kw: seen.append((Path(p).name, entry.exists())) or
                        real_rmtree(p, **kw))
    assert discard_directory(entry) and not entry.exists()
    assert len(seen) == 1 and seen[0][0].startswith(".e.partial-discard-") and seen[0][1] is False


def test_an_unreadable_entry_is_left_alone_and_features_come_from_memory(tmp_path, monkeypatch, caplog):
    root = make_recorded_split(tmp_path / "s", n_frames=30)
    cache = tmp_path / "cache"
    fresh = load(root, cache=cache).mfcc.copy()
    entries = sorted(cache.iterdir())

    def io_error(entry):
        raise F.CacheReadError(f"{entry}: [Errno 5] Input/output error")

    monkeypatch.setattr(F, "verify_entry", io_error)
    with caplog.at_level(logging.WARNING):
        got = load(root, cache=cache)
    assert "Input/output error); extracting s/train in memory, the entry is left as it is" in caplog.text
    assert sorted(cache.iterdir()) == entries
    np.testing.assert_array_equal(got.mfcc, fresh)


def test_report_counts_only_finished_runs(tmp_path):
    from terrain.report import collect
    from terrain.runs import write_run

    for name, status in (("done", "done"), ("failed", "failed"), ("killed", "running"), ("garbled", None)):
        run = tmp_path / name
        (run / ".hydra").mkdir(parents=True)
        (run / "metrics.json").write_text(json.dumps({"experiment": "ours", "scene": "GHC", "seed": 0,
                                                      "cluster": {"nmi": 50.0}}))
        if status:
            write_run(run, {"status": status})
        else:
            (run / "run.json").write_bytes(b"\xff not json")
    runs, unfinished = collect(tmp_path)
    assert [r.name for r, _ in runs] == ["done"]
    assert sorted(p.name for p in unfinished) == ["failed", "garbled", "killed"]


def test_a_fresh_run_in_a_reused_directory_drops_what_the_old_one_left(tmp_path):
    """Its metrics.json would be counted, its checkpoints resumed from."""
    from terrain.train import start_run

    cfg = make_cfg(tmp_path, tmp_path / "data", "debug=fast")
    (tmp_path / "run" / "checkpoints").mkdir(parents=True)
    left = [tmp_path / "run" / "metrics.json"] + [tmp_path / "run" / "checkpoints" / n for n in
                                                   ("representation.ckpt", "classifier.ckpt", "pseudo_labels.npz",
                                                    ".classifier.ckpt.partial")]
    for path in left:
        path.write_text("{}")
    record = start_run(cfg, tmp_path / "run")
    assert record["status"] == "running" and not any(p.exists() for p in left)


# ------------------------------------------------------------------------------------ bare tracebacks before


def test_scene_yaml_of_random_bytes(tmp_path):
    root = make_recorded_split(tmp_path / "s", n_frames=12)
    (root / "scene.yaml").write_bytes(np.random.default_rng(0).bytes(256))
    with pytest.raises(SceneFormatError, match=r"scene.yaml: not (UTF-8 text|valid YAML)"):
        read_scene_info(root)


def test_labels_csv_in_latin1(tmp_path):
    root = make_recorded_split(tmp_path / "s", n_frames=12, classes=("Béton", "B"))
    path = root / "train" / "labels.csv"
    path.write_bytes(path.read_text().encode("latin-1"))
    with pytest.raises(SceneFormatError, match=re.escape(str(path)) + r": not UTF-8 text .*save labels.csv as UTF-8"):
        load(root)


@pytest.mark.parametrize("override, message", [
    ("seed=abc", r"seed must be a whole number >= 0, got 'abc'"),
    ("threads=0", r"threads must be a whole number >= 1 or null, got 0"),
    ("threads=true", r"threads must be a whole number >= 1 or null, got True"),
    ("stages.representation.max_epochs=0", r"stages.representation.max_epochs must be a whole number >= 1, got 0"),
])
def test_config_values_without_a_meaning_are_refused_by_key(tmp_path, override, message):
    from terrain.train import check_config

    with pytest.raises(ValueError, match=message):
        check_config(make_cfg(tmp_path, tmp_path / "data", "debug=fast", override))


def test_random_bytes_and_representation_checkpoints_get_messages():
    """Covered where a trained run exists: tests/test_pipeline.py::test_predict_refuses_bad_checkpoints_and_inputs
    (random bytes, a representation checkpoint) and ::test_predict_never_runs_code_from_a_checkpoint (a pickle
    with code). Here: the refusal of a truncated checkpoint, which needs no run."""
    import torch

    from terrain.predict import load_classifier

    path = Path(os.environ.get("TMPDIR", "/tmp")) / f"terrain_truncated_{os.getpid()}.ckpt"
    try:
        torch.save({"state_dict": {"w": torch.zeros(1000)}}, path)
        path.write_bytes(path.read_bytes()[:300])
        with pytest.raises(ValueError, match=re.escape(str(path)) + r": refused: not a checkpoint of plain tensors"):
            load_classifier(path)
    finally:
        path.unlink(missing_ok=True)


# ----------------------------------------------------------------------------------------------------- faults


def test_a_read_only_cache_falls_back_to_memory_with_a_warning(tmp_path, monkeypatch, caplog):
    root = make_recorded_split(tmp_path / "s", n_frames=30)
    expected = load(root).mfcc
    monkeypatch.setattr(F, "writable", lambda directory: False)  # tests run as root: chmod would not stop us
    with caplog.at_level(logging.WARNING):
        got = load(root, cache=tmp_path / "ro")
    assert "the cache directory is not writable; extracting" in caplog.text
    np.testing.assert_array_equal(got.mfcc, expected)
    assert not (tmp_path / "ro").exists() or list((tmp_path / "ro").iterdir()) == []


def test_writable_says_no_where_a_folder_cannot_be_made(tmp_path):
    (tmp_path / "file").write_text("x")
    assert F.writable(tmp_path / "cache") and not F.writable(tmp_path / "file" / "cache")


def _train_command(tmp_path: Path, data_dir: Path, run_dir: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "terrain.train", "debug=fast", "threads=1", f"paths.root_dir={tmp_path}",
            f"paths.data_dir={data_dir}", f"paths.log_dir={tmp_path}/logs", "stages.representation.max_epochs=8",
            "data.frame_stride.representation=1", f"hydra.run.dir={run_dir}", *extra]


def _run(cmd: list[str], **kw) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600, **kw)


@pytest.mark.slow
def test_a_run_killed_mid_stage_resumes_to_the_same_pseudo_labels(tmp_path, data_dir, tiny_scene):
    whole, killed = tmp_path / "whole", tmp_path / "killed"
    done = _run(_train_command(tmp_path, data_dir, whole))
    assert done.returncode == 0, done.stderr[-3000:]

    proc = subprocess.Popen(_train_command(tmp_path, data_dir, killed), cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    ckpt = killed / "checkpoints" / "representation.ckpt"
    deadline = time.time() + 300
    while not ckpt.exists() and proc.poll() is None and time.time() < deadline:
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    record = json.loads((killed / "run.json").read_text())
    assert record["status"] == "running" and record["stages"] == {}, "not killed during the representation stage"
    assert not (killed / "metrics.json").exists()

    # a refused resume (changed seed) changes nothing of the run's own record
    overrides = (killed / ".hydra" / "overrides.yaml").read_text()
    refused = _run([sys.executable, "-m", "terrain.train", f"resume={killed}", "seed=3"])
    assert refused.returncode != 0 and "the configuration differs from the run's own (seed: 0 -> 3)" in refused.stderr
    assert (killed / ".hydra" / "overrides.yaml").read_text() == overrides

    resumed = _run([sys.executable, "-m", "terrain.train", f"resume={killed}"])
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert "representation: continuing from" in resumed.stderr + resumed.stdout
    assert read_csv(killed / "pseudo_labels.csv") == read_csv(whole / "pseudo_labels.csv")
    a, b = (json.loads((d / "metrics.json").read_text()) for d in (whole, killed))
    assert a["cluster"] == b["cluster"] and a["test"] == {**b["test"], "frames_per_s": a["test"]["frames_per_s"]}
    assert_same_weights(whole, killed, "classifier")
    assert b["resumed"] and json.loads((killed / "run.json").read_text())["status"] == "done"

    def pretend_killed(after_stage1: bool, *remove: str) -> None:
        (killed / "metrics.json").unlink()
        for name in remove:
            (killed / "checkpoints" / name).unlink()
        record = {**json.loads((killed / "run.json").read_text()), "status": "running"}
        if not after_stage1:
            record["stages"] = {}
        (killed / "run.json").write_text(json.dumps(record))

    # killed while clustering, after the last representation epoch: the labels are computed again
    pretend_killed(False, "pseudo_labels.npz", "classifier.ckpt")
    again = _run([sys.executable, "-m", "terrain.train", f"resume={killed}"])
    assert again.returncode == 0, again.stderr[-3000:]
    assert read_csv(killed / "pseudo_labels.csv") == read_csv(whole / "pseudo_labels.csv")
    assert_same_weights(whole, killed, "classifier")

    # killed after stage 1: the saved pseudo labels are taken; only the classifier trains
    pretend_killed(True, "classifier.ckpt")
    again = _run([sys.executable, "-m", "terrain.train", f"resume={killed}"])
    assert again.returncode == 0, again.stderr[-3000:]
    assert "representation: finished before" in again.stderr + again.stdout
    resumed = json.loads((killed / "metrics.json").read_text())
    assert resumed["cluster"] == a["cluster"]
    # the reloaded pseudo_labels.npz carries the majority map to the classifier's test
    assert resumed["test"]["accuracy_majority_map"] == a["test"]["accuracy_majority_map"]
    assert_same_weights(whole, killed, "classifier")


def assert_same_weights(run_a: Path, run_b: Path, stage: str) -> None:
    import torch

    sa, sb = (torch.load(r / "checkpoints" / f"{stage}.ckpt", weights_only=True)["state_dict"] for r in (run_a, run_b))
    assert sa.keys() == sb.keys() and all(torch.equal(sa[k], sb[k]) for k in sa), f"{stage} weights differ"


def test_resume_refuses_a_finished_run_and_a_changed_config(tmp_path):
    from terrain.runs import write_run
    from terrain.train import start_run

    cfg = make_cfg(tmp_path, tmp_path / "data", "debug=fast")
    (tmp_path / "run").mkdir()
    record = start_run(cfg, tmp_path / "run")
    write_run(tmp_path / "run", record)
    changed = make_cfg(tmp_path, tmp_path / "data", "debug=fast", "seed=3", f"resume={tmp_path}/run")
    with pytest.raises(ValueError, match=r"the configuration differs from the run's own \(seed: 0 -> 3\)"):
        start_run(changed, tmp_path / "run")
    write_run(tmp_path / "run", {**record, "status": "done"})
    same = make_cfg(tmp_path, tmp_path / "data", "debug=fast", f"resume={tmp_path}/run")
    with pytest.raises(ValueError, match=r"that run finished already"):
        start_run(same, tmp_path / "run")


def test_resume_takes_the_runs_overrides_from_run_json(tmp_path):
    from terrain.runs import write_run
    from terrain.train import with_run_overrides

    with pytest.raises(SystemExit, match=r"run.json missing or unreadable; give the directory of a terrain.train run"):
        with_run_overrides([f"resume={tmp_path}"])
    write_run(tmp_path, {"status": "running", "overrides": ["scene=SH", "seed=2", "hparams_search=nmi_optuna"]})
    assert with_run_overrides([f"resume={tmp_path}", "seed=5"]) == [
        "scene=SH", "hparams_search=nmi_optuna", f"resume={tmp_path}", "seed=5", "hydra.mode=RUN",
        "hydra.output_subdir=.hydra/resume"]


# ---------------------------------------------------------------------------------------------------------- UX


def test_predict_help_lists_only_its_own_keys():
    out = _run([sys.executable, "-m", "terrain.predict", "--help"])
    assert out.returncode == 0 and "ckpt_path: ???" in out.stdout
    assert "scene:" not in out.stdout and "Configuration groups" not in out.stdout



def test_peak_memory_is_this_programs_not_its_parents(tmp_path):
    """A run started by a process that once held a lot (a launcher that generated an hour of scene) reports its
    own peak: getrusage's ru_maxrss would have carried the parent's over into the child."""
    import subprocess
    import sys

    code = ("import numpy as np, subprocess, sys; a = np.ones(400 * 2**20 // 8); a += 1; "
            "print(subprocess.run([sys.executable, '-c', 'from terrain.runs import peak_rss_mib; "
            "print(peak_rss_mib())'], capture_output=True, text=True, check=True).stdout)")
    child_peak = float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                      check=True).stdout.strip())
    assert 0 < child_peak < 300  # the child imported little; the parent held 400 MiB
