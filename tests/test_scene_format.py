"""The recorded-scene format: round trips and every bad-input message."""

from __future__ import annotations

import logging
import re
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from helpers import make_recorded_split
from terrain.datamodules.features import FeatureConfig, load_split_features
from terrain.datamodules.scene import SceneFormatError, iter_frames, read_scene_info, video_source
from terrain.io import atomic_directory

CFG = FeatureConfig(crop_size=None)


def load(root: Path, split: str = "train", cache: Path | None = None, cfg: FeatureConfig = CFG):
    return load_split_features(read_scene_info(root), split, cfg, cache)


@pytest.mark.parametrize("frames_folder", [True, False], ids=["frames_folder", "video_file"])
def test_round_trip(tmp_path, frames_folder):
    root = make_recorded_split(tmp_path / "hall", n_frames=45, frames_folder=frames_folder)
    info = read_scene_info(root)
    assert info.name == "hall" and info.fps == 30.0 and info.classes == ("A", "B")
    source = video_source(root / "train")
    assert source.name == ("frames" if frames_folder else "video.mp4")
    frames = list(iter_frames(source, info.fps))
    assert len(frames) == 45 and frames[0].shape == (160, 160, 3)
    # lossless PNGs come back exactly; the mp4 codec is lossy but keeps plain colours close
    tol = 0 if frames_folder else 4
    assert all(abs(float(f.mean()) - (i * 5) % 256) <= tol for i, f in enumerate(frames))
    feats = load(root)
    assert feats.images.shape == (45, 128, 128, 3) and feats.mfcc.shape == (45, 26)
    np.testing.assert_array_equal(feats.labels, [(i * 2) // 45 for i in range(45)])


def test_scene_usable_by_directory_name(tmp_path):
    from terrain.datamodules import resolve_scene_dir

    make_recorded_split(tmp_path / "my_corridor", n_frames=30)
    assert resolve_scene_dir("my_corridor", tmp_path) == tmp_path / "my_corridor"
    with pytest.raises(SceneFormatError, match=re.escape(str(tmp_path / "elsewhere" / "scene.yaml")) + ".*missing"):
        resolve_scene_dir("elsewhere", tmp_path)


# ------------------------------------------------------------------------------------------- bad input


def write_yaml(root: Path, text: str) -> None:
    (root / "scene.yaml").write_text(text)


@pytest.mark.parametrize("text, message", [
    ("name: x\nclasses: [A, B]\n", r"no 'fps' given"),
    ("name: x\nfps: 30\n", r"no 'classes' given"),
    ("name: x\nfps: 30\nclasses: []\n", r"no 'classes' given"),
    ("name: x\nfps: -3\nclasses: [A]\n", r"'fps' must be a positive number"),
    # YAML reads `yes` as True and `.nan` as a float: neither is a frame rate
    ("name: x\nfps: yes\nclasses: [A]\n", r"'fps' must be a positive number, got True"),
    ("name: x\nfps: .nan\nclasses: [A]\n", r"'fps' must be a positive number, got nan"),
    ("name: x\nfps: 30\nclasses: [A, A]\n", r"lists a name twice"),
    ("fps: [30\n", r"not valid YAML"),
    ("- just\n- a list\n", r"expected a mapping with name, fps and classes"),
    ("fps: 30\nclasses: [A, 3]\n", r"'classes' must be a list of non-empty names"),
])
def test_bad_scene_yaml(tmp_path, text, message):
    root = make_recorded_split(tmp_path / "s", n_frames=30)
    write_yaml(root, text)
    with pytest.raises(SceneFormatError, match=re.escape(str(root / "scene.yaml")) + ".*" + message):
        read_scene_info(root)


def test_missing_scene_yaml(tmp_path):
    (tmp_path / "s").mkdir()
    with pytest.raises(SceneFormatError, match=r"scene.yaml: missing"):
        read_scene_info(tmp_path / "s")


def test_missing_video(tmp_path):
    root = make_recorded_split(tmp_path / "s", n_frames=30)
    for p in (root / "train" / "frames").iterdir():
        p.unlink()
    (root / "train" / "frames").rmdir()
    with pytest.raises(SceneFormatError, match=re.escape(str(root / "train")) + r": missing video"):
        load(root)


def test_missing_audio(tmp_path):
    root = make_recorded_split(tmp_path / "s", n_frames=30)
    (root / "train" / "audio.wav").unlink()
    with pytest.raises(SceneFormatError, match=re.escape(str(root / "train")) + r": missing audio"):
        load(root)


def test_missing_split(tmp_path):
    root = make_recorded_split(tmp_path / "s", n_frames=30)
    import shutil

    shutil.rmtree(root / "test")
    with pytest.raises(SceneFormatError, match=re.escape(str(root / "test")) + r": split directory missing"):
        load(root, "test")


def test_unreadable_video(tmp_path):
    root = make_recorded_split(tmp_path / "s", n_frames=30, frames_folder=False)
    (root / "train" / "video.mp4").write_bytes(b"this is not a video")
    with pytest.raises(SceneFormatError, match=r"video.mp4: OpenCV cannot open this video"):
        load(root)


def test_empty_frames_folder(tmp_path):
    root = make_recorded_split(tmp_path / "s", n_frames=30)
    for p in (root / "train" / "frames").iterdir():
        p.unlink()
    with pytest.raises(SceneFormatError, match=r"frames: frames folder holds no images"):
        load(root)


def test_unreadable_frame(tmp_path):
    root = make_recorded_split(tmp_path / "s", n_frames=30)
    (root / "train" / "frames" / "000003.png").write_bytes(b"garbage")
    with pytest.raises(SceneFormatError, match=r"000003.png: not a readable image"):
        load(root)


def test_container_fps_disagrees(tmp_path):
    root = make_recorded_split(tmp_path / "s", n_frames=30, frames_folder=False)
    write_yaml(root, "name: s\nfps: 25\nclasses: [A, B]\n")
    with pytest.raises(SceneFormatError, match=r"video.mp4: the container says 30 fps but scene.yaml says 25; .*set fps: 30 in scene.yaml"):
        load(root)


def test_audio_too_short(tmp_path):
    root = make_recorded_split(tmp_path / "s", n_frames=60, audio_s=1.5)
    with pytest.raises(SceneFormatError,
                       match=r"audio.wav: the audio lasts 1.500 s but the video has 60 frames at 30 fps \(2.000 s\); "
                             r"it is 0.500 s short, beyond the tolerance of 0.1 s"):
        load(root)


def test_audio_short_within_tolerance_is_padded(tmp_path):
    root = make_recorded_split(tmp_path / "s", n_frames=60, audio_s=1.95)
    assert load(root).mfcc.shape == (60, 26)


@pytest.mark.parametrize("case, message", [
    ("empty", r"the audio is empty \(0 samples\)"),
    ("zeros", r"the audio is all zeros"),
    ("nan", r"the audio contains NaN or Inf \(1 samples\)"),
    ("inf", r"the audio contains NaN or Inf"),
    ("garbage", r"not a readable WAV/FLAC file"),
])
def test_bad_audio(tmp_path, case, message):
    root = make_recorded_split(tmp_path / "s", n_frames=30)
    wav = root / "train" / "audio.wav"
    if case == "garbage":
        wav.write_bytes(b"RIFF....nonsense")
    else:
        data = {"empty": np.zeros((0, 1)), "zeros": np.zeros((22050, 1))}.get(case)
        if data is None:
            data = np.full((22050, 1), 0.1)
            data[100] = np.nan if case == "nan" else np.inf
        sf.write(str(wav), data.astype(np.float32), 22050, subtype="FLOAT")
    with pytest.raises(SceneFormatError, match=re.escape(str(wav)) + ": " + message):
        load(root)


def _write_labels(root: Path, rows: list[str]) -> Path:
    path = root / "train" / "labels.csv"
    path.write_text("\n".join(rows) + "\n")
    return path


@pytest.mark.parametrize("rows, message", [
    (["frame,label"] + [f"{i},A" for i in range(29)] + ["29,Carpett"], r"line 31: label 'Carpett' is not a class of scene.yaml \(A, B\)"),
    (["frame,label"] + [f"{i},A" for i in range(29)] + ["30,A"], r"line 31: frame 30 is out of range 0..29"),
    (["frame,label"] + [f"{i},A" for i in range(29)] + ["3,A"], r"line 31: frame 3 is labelled twice"),
    (["frame,label"] + [f"{i},A" for i in range(25)], r"25 label rows but the video has 30 frames; frames without a label start with \[25, 26, 27, 28, 29\]"),
    (["frame,label"] + [f"{i},A" for i in range(31)], r"31 label rows but the video has 30 frames"),
    (["frame,label"] + [f"{i},A" for i in range(29)] + ["x,A"], r"line 31: frame 'x' is not an integer"),
    (["frame;label"] + [f"{i};A" for i in range(30)], r"the header must be 'frame,label'"),
    (["frame,label"] + [f"{i},A" for i in range(29)] + ["29,A,extra"], r"line 31: expected 'frame,label'"),
])
def test_bad_labels(tmp_path, rows, message):
    root = make_recorded_split(tmp_path / "s", n_frames=30)
    path = _write_labels(root, rows)
    with pytest.raises(SceneFormatError, match=re.escape(str(path)) + ".*" + message):
        load(root)


def test_crop_larger_than_frame(tmp_path):
    root = make_recorded_split(tmp_path / "s", n_frames=30, size=(120, 100))
    with pytest.raises(SceneFormatError, match=r"frames: frames are 120x100, smaller than the 128x128 centre crop"):
        load(root, cfg=FeatureConfig(crop_size=128))


def test_failed_extraction_leaves_no_cache_entry(tmp_path):
    root = make_recorded_split(tmp_path / "s", n_frames=60, audio_s=1.0)
    cache = tmp_path / "cache"
    with pytest.raises(SceneFormatError):
        load(root, cache=cache)
    assert not cache.exists() or list(cache.iterdir()) == []


def test_atomic_directory_discards_on_error(tmp_path):
    target = tmp_path / "scene"
    with pytest.raises(RuntimeError):
        with atomic_directory(target) as tmp:
            (tmp / "half.txt").write_text("half")
            raise RuntimeError("boom")
    assert not target.exists() and list(tmp_path.iterdir()) == []


def test_a_frame_rate_that_drifts_over_the_video_is_refused(tmp_path):
    """29.97 fps recorded, 30 in scene.yaml: within 1 %, but over 1,100 frames the clocks drift apart by more than
    a frame (0.04 s; 0.6 s after ten minutes). The old 1 % rule let it through; a few frames at the same pair of
    rates drift less than a frame and pass."""
    root = make_recorded_split(tmp_path / "s", n_frames=1100, fps=29.97, frames_folder=False, size=(32, 32))
    write_yaml(root, "name: s\nfps: 30\nclasses: [A, B]\n")
    with pytest.raises(SceneFormatError, match=r"video.mp4: the container says 29.97\d* fps but scene.yaml says "
                                               r"30; over its 1100 frames the two clocks drift 0.04 s apart; set "
                                               r"fps: 29.97\d* in scene.yaml, or, if the camera recorded at a "
                                               r"variable rate .* re-encode the video at a constant rate \(e.g. "
                                               r"ffmpeg -i IN -vf fps=30 OUT\)"):
        load(root)
    short = make_recorded_split(tmp_path / "short", n_frames=30, fps=29.97, frames_folder=False, size=(32, 32))
    write_yaml(short, "name: short\nfps: 30\nclasses: [A, B]\n")
    assert load(short).mfcc.shape == (30, 26)


def _truncated_avi(split_dir: Path, n_frames: int, keep: float) -> None:
    """An MJPG video.avi of n_frames in place of the split's frames/, cut to the first ``keep`` of its bytes."""
    import shutil

    import cv2

    shutil.rmtree(split_dir / "frames")
    path = split_dir / "video.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (64, 64))
    rng = np.random.default_rng(0)
    for _ in range(n_frames):
        writer.write(rng.integers(0, 255, (64, 64, 3), dtype=np.uint8))
    writer.release()
    data = path.read_bytes()
    path.write_bytes(data[:int(len(data) * keep)])


def test_a_truncated_video_is_warned_of_by_name_and_its_labels_refused(tmp_path, caplog):
    """A video cut short decodes fewer frames than its container lists: warned of naming the video (the count
    alone is not refused: some containers only estimate it), and a labelled split is then refused by its
    labels' row count, not taken as a short recording."""
    root = make_recorded_split(tmp_path / "s", n_frames=120)
    _truncated_avi(root / "train", 120, keep=0.5)
    with caplog.at_level(logging.WARNING), pytest.raises(SceneFormatError, match=r"labels.csv"):
        load(root)
    assert re.search(r"video.avi: the container lists 120 frames but \d+ were decoded \(\d+\.\d s fewer\)",
                     caplog.text)


def test_the_decoded_frame_count_is_checked_against_the_listed_one(caplog):
    """A frame short is an estimate's rounding (nothing said), more a warning with the time missing (the count
    alone without a rate); a container that lists no count is not checked."""
    from terrain.datamodules.scene import check_decoded_count

    video = Path("video.mp4")
    with caplog.at_level(logging.WARNING):
        check_decoded_count(video, 299, 300, 30.0)
        check_decoded_count(video, 100, 0, 30.0)
        assert not caplog.text
        check_decoded_count(video, 270, 300, 30.0)
    assert "video.mp4: the container lists 300 frames but 270 were decoded (1.0 s fewer)" in caplog.text
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        check_decoded_count(video, 270, 300, 0.0)  # no rate: the count alone, still warned of
    assert "video.mp4: the container lists 300 frames but 270 were decoded; if the file" in caplog.text


def test_frames_stamped_off_their_index_are_refused():
    """Frames are paired with audio by index / fps: where the median offset of five stamped frames from that is
    more than 1.5 frame periods from the start's (lost frames, a variable rate), the video is refused naming the
    run's first frame; lost frames among the first six show as frame 0 stamped early. What OpenCV's FFmpeg
    backend reports for ordinary constant-rate videos passes: jitter, a clock that starts later than 0, a first
    frame stamped with its (negative) decode time, last B-frames stamped 0, stray stamps (two in five too, and
    among the frames that set the start: a mean, or frame 1 alone, would take them as the start), stamps that are
    not numbers, no timestamps at all, and one lost frame in all (a frame's misalignment)."""
    from terrain.datamodules.scene import FrameTimes

    video, period = Path("video.mp4"), 1000 / 30

    def feed(stamps):
        times = FrameTimes(video, 30.0)
        for i, t in enumerate(stamps):
            times.check(i, t)

    def lost(at, n_lost, n=100):  # frames from ``at`` on are stamped ``n_lost`` periods late
        return [(i + (n_lost if i >= at else 0)) * period for i in range(n)]

    def stamped(stamps, **at):  # stamps[i] replaced for each f{i}=value
        return [at.get(f"f{i}", t) for i, t in enumerate(stamps)]

    feed([500.0 + i * period + (10.0 if i % 2 else -10.0) for i in range(100)])  # jitter, a late start
    feed([0.0] * 100)  # no timestamps
    for early in (2, 4):  # frame 0 stamped with its (negative) decode time
        feed([-early * period] + [i * period for i in range(1, 100)])
    feed([i * period for i in range(98)] + [0.0, 0.0])  # the last B-frames without a pts
    feed(stamped(lost(0, 0), f50=53 * period))  # one stray stamp
    feed(stamped(lost(0, 0), f50=3.6e6))  # one stamp an hour off does not move the start or switch the check off
    feed(stamped(lost(0, 0), f50=3.6e6, f52=3.6e6))  # two in five
    feed(stamped(lost(0, 0), f1=40 * period, f2=3.6e6))  # strays among the frames that set the start
    feed(stamped(lost(0, 0), f3=float("nan"), f60=float("inf")))  # not a number: no stamp
    feed(lost(40, 1))  # one lost frame in all
    feed(lost(1, 1))  # ... right after frame 0
    feed([(i + (1.4 if i >= 40 else 0)) * period for i in range(100)])  # within 1.5 periods
    with pytest.raises(SceneFormatError, match=r"video.mp4: from frame 40 on, frames are stamped \+2.0 frame "
                                               r"periods off the time their index stands for at 30 fps \(the "
                                               r"median of 5 frames; the start is where frames 1-5 put it, 0.000 "
                                               r"s\): frame 40 is stamped 1.400 s after it but stands for 1.333 "
                                               r"s; the video has a variable frame rate or lost frames"):
        feed(lost(40, 2))  # two frames lost
    with pytest.raises(SceneFormatError, match=r"from frame 40 on, frames are stamped \+1.6 frame periods off"):
        feed([(i + (1.6 if i >= 40 else 0)) * period for i in range(100)])
    with pytest.raises(SceneFormatError, match=r"from frame 15\d on"):  # 1 % fast: 1.5 periods off at ~150
        feed([i * period / 1.01 for i in range(300)])
    with pytest.raises(SceneFormatError, match=r"from frame 500 on"):  # after a stamp an hour off
        feed(stamped(lost(500, 60, 700), f50=3.6e6))
    with pytest.raises(SceneFormatError, match=r"from frame 40 on, frames are stamped \+5.0"):  # not the stray
        feed(stamped(lost(40, 5), f39=3.6e6))
    with pytest.raises(SceneFormatError, match=r"from frame 300 on, frames are stamped -299.0"):  # a clock reset
        feed([(i if i < 300 else i - 299) * period for i in range(1000)])
    with pytest.raises(SceneFormatError, match=r"from frame 4\d on"):  # two lost where the stamps jitter
        feed([(i + (2 if i >= 40 else 0) + (0.6 if i % 2 else -0.6)) * period for i in range(100)])
    with pytest.raises(SceneFormatError, match=r"from frame 4 on"):  # lost after the start's median frame
        feed(lost(4, 2))
    with pytest.raises(SceneFormatError, match=r"video.mp4: frame 0 is stamped 0.000 s, but frames 1-5 are "
                                               r"stamped as if the video started at 3.000 s, 90.0 frame periods "
                                               r"at 30 fps later: frames are lost among the first ones"):
        feed(lost(1, 90))
    for at in (1, 2, 3):  # two lost before frame 1, 2 or 3 (a frame 0 stamped 0 or later is no decode time)
        with pytest.raises(SceneFormatError, match=r"frame 0 is stamped 0.000 s, but frames 1-5 are stamped as "
                                                   r"if the video started at 0.067 s, 2.0 frame periods"):
            feed(lost(at, 2))
    with pytest.raises(SceneFormatError, match=r"frame 0 is stamped -0.167 s, .* 5.0 frame periods"):
        feed([-5 * period] + [i * period for i in range(1, 100)])  # beyond a decoder's delay
    with pytest.raises(SceneFormatError, match=r"video.mp4: 0.0 is no frame rate"):
        FrameTimes(video, 0.0)


class _Capture:
    """cv2.VideoCapture with the frame count hidden and/or the timestamps replaced (what a container that lists
    no count, or a video with lost frames, reports)."""

    real = None

    def __init__(self, path, stamp=None, hide_count=False):
        self.cap, self.stamp, self.hide_count, self.index = self.real(path), stamp, hide_count, -1

    def isOpened(self):
        return self.cap.isOpened()

    def get(self, prop):
        import cv2

        if prop == cv2.CAP_PROP_FRAME_COUNT and self.hide_count:
            return 0.0
        if prop == cv2.CAP_PROP_POS_MSEC and self.stamp is not None:
            return self.stamp(self.index)
        return self.cap.get(prop)

    def read(self):
        ok, frame = self.cap.read()
        self.index += ok
        return ok, frame

    def release(self):
        self.cap.release()


def test_iter_frames_checks_the_timestamps_and_the_drift_after_decoding(tmp_path, monkeypatch):
    """The wiring of both checks in iter_frames: lost frames (stamps jump by two periods at frame 20) are
    refused; a container that lists no frame count and a backend without timestamps still have the drift checked
    on the decoded count (with timestamps, FrameTimes finds the drift first)."""
    import cv2

    root = make_recorded_split(tmp_path / "s", n_frames=1100, fps=29.97, frames_folder=False, size=(32, 32))
    video = root / "train" / "video.mp4"
    _Capture.real = cv2.VideoCapture
    monkeypatch.setattr(cv2, "VideoCapture",
                        lambda p: _Capture(p, stamp=lambda i: (i + 2 * (i >= 20)) * 1000 / 29.97))
    with pytest.raises(SceneFormatError, match=r"video.mp4: from frame 20 on, frames are stamped"):
        list(iter_frames(video, 29.97))
    monkeypatch.setattr(cv2, "VideoCapture", lambda p: _Capture(p, stamp=lambda i: 0.0, hide_count=True))
    with pytest.raises(SceneFormatError, match=r"over its 1100 frames the two clocks drift 0.04 s apart"):
        list(iter_frames(video, 30.0))


def test_two_audio_files_in_a_split_are_refused(tmp_path):
    root = make_recorded_split(tmp_path / "s", n_frames=30)
    data, rate = sf.read(str(root / "train" / "audio.wav"))
    sf.write(str(root / "train" / "audio.flac"), data, rate)
    with pytest.raises(SceneFormatError, match=r"train: holds audio.wav and audio.flac; a split has one audio file"):
        load(root)


def test_labels_saved_with_a_byte_order_mark_are_read(tmp_path):
    """A spreadsheet's "CSV UTF-8" starts the file with a BOM; the header is still 'frame,label'."""
    root = make_recorded_split(tmp_path / "s", n_frames=30)
    path = root / "train" / "labels.csv"
    path.write_bytes(b"\xef\xbb\xbf" + path.read_bytes())
    assert load(root).labels.tolist() == [0] * 15 + [1] * 15


def test_a_window_longer_than_the_fft_at_the_files_own_rate_is_refused_by_name(tmp_path):
    """sample_rate=null on 48 kHz audio: the 2.8 s window is 134,400 samples, over n_fft = 65,536. Refused before
    any frame is decoded, naming the audio file (it was a bare ValueError after decoding)."""
    root = make_recorded_split(tmp_path / "s", n_frames=30, rate=48000)
    with pytest.raises(SceneFormatError, match=r"audio.wav: at 48000 Hz a 2.8 s window holds 134400 samples, more "
                                               r"than n_fft=65536"):
        load(root, cfg=FeatureConfig(crop_size=None, sample_rate=None))


def _encoded_video(path: Path, codec: str, n_frames: int, lost=(), options=None, pix_fmt="yuv420p") -> Path:
    """A 30 fps video written by FFmpeg's encoders (PyAV), with the frames in ``lost`` left out: their
    timestamps leave a gap, as a camera that drops frames writes them. Skips where this FFmpeg build lacks the
    encoder (LGPL builds have no libx264)."""
    import fractions

    av = pytest.importorskip("av")  # a dev dependency (pyproject); skipped only where it is not installed
    try:
        av.codec.Codec(codec, "w")
    except Exception:  # av's UnknownCodecError is not exported under one name across versions
        pytest.skip(f"this FFmpeg build has no {codec} encoder")
    with av.open(str(path), "w") as container:
        stream = container.add_stream(codec, rate=fractions.Fraction(30), options=options or {})
        stream.width, stream.height, stream.pix_fmt = 64, 48, pix_fmt
        for i in range(n_frames):
            if i in lost:
                continue
            image = np.full((48, 64, 3), (i * 7) % 255, np.uint8)
            image[:, : i % 64] = 200
            frame = av.VideoFrame.from_ndarray(image, format="rgb24")
            frame.pts, frame.time_base = i, fractions.Fraction(1, 30)
            container.mux(stream.encode(frame))
        container.mux(stream.encode())
    return path


def test_encoded_videos_with_b_frames_pass_and_lost_frames_are_refused(tmp_path, monkeypatch):
    """Real containers and decoders, not stubbed stamps: H.264 with B-frames in MP4, MKV, MPEG-TS and AVI and
    MPEG-2 in a program stream decode at their index's time, with their stamps checked (not all 0: at least five
    stamped frames set a start); with PyAV 18.1 and OpenCV 4.8-5.1, OpenCV stamps the AVI's frames two periods
    late and its last two 0, and the program stream's last frame 0. Frames lost in the middle, right after frame
    0 or after frame 1 are refused, naming where (the rate check does not see them in MKV)."""
    from terrain.datamodules import scene
    from terrain.datamodules.scene import iter_frames

    starts = []
    check = scene.FrameTimes.check

    def recording_check(self, index, time_ms):
        check(self, index, time_ms)
        if index == 119:
            starts.append(self.start_ms)

    monkeypatch.setattr(scene.FrameTimes, "check", recording_check)
    bframes = {"bf": "3", "g": "30"}
    for name, codec, options in (("b.mp4", "libx264", bframes), ("b.mkv", "libx264", bframes),
                                 ("b.ts", "libx264", bframes), ("b.avi", "libx264", bframes),
                                 ("b.mpg", "mpeg2video", {"bf": "2"})):
        video = _encoded_video(tmp_path / name, codec, 120, options=options)
        assert sum(1 for _ in iter_frames(video, fps=30)) == 120, name
        assert starts.pop() is not None, f"{name}: no start set, so its stamps were not checked"
    for name, lost, message in (
            ("mid.mkv", range(100, 103), r"mid.mkv: from frame 100 on, frames are stamped \+3.0 frame periods off"),
            ("after0.mkv", range(1, 31), r"after0.mkv: frame 0 is stamped 0.000 s, but frames 1-5 are stamped as if "
                                         r"the video started at 1.000 s, 30.0 frame periods"),
            ("after1.mkv", range(2, 5), r"after1.mkv: frame 0 is stamped 0.000 s, .* 3.0 frame periods")):
        video = _encoded_video(tmp_path / name, "libx264", 120, lost=lost, options=bframes)
        with pytest.raises(SceneFormatError, match=message):
            for _ in iter_frames(video, fps=30):
                pass
