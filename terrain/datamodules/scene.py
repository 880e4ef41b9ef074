"""The recorded-scene format (docs/DATASET.md): reading, validating and writing one scene.

    <data_root>/<scene>/scene.yaml        name, fps, classes
    <data_root>/<scene>/<split>/          train | test: one recording, or drive folders <split>/<drive>/ each
        video.mp4 (any container OpenCV reads)  or  frames/ (images in natural name order)
        audio.wav (WAV/FLAC, any rate, any channel count; sample 0 is the time of frame 0)
        labels.csv (header ``frame,label``; optional for training, required for evaluation)

Every problem raises :class:`SceneFormatError` naming the offending file. Synthetic scenes are written through
:func:`write_split`, so nothing downstream can tell them from a recording.
"""

from __future__ import annotations

import csv
import math
import re
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Sequence

import cv2
import numpy as np
import soundfile as sf
import yaml

from terrain.checks import is_finite_number, is_int
from terrain.log import RankedLogger

log = RankedLogger(__name__)

SPLITS = ("train", "test")
VIDEO_NAMES = ("video.mp4", "video.avi", "video.mkv", "video.mov")
AUDIO_NAMES = ("audio.wav", "audio.flac")
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")


class SceneFormatError(ValueError):
    """A scene on disk does not follow the documented format; the message names the file and the problem."""


@dataclass(frozen=True)
class SceneInfo:
    name: str
    fps: float
    classes: tuple[str, ...]
    root: Path
    lag_ceiling_nmi: dict | None = None  # synthetic scenes: per split, the cap of a lag-blind audio-led labelling
    camera_lag_frames: dict | None = None  # synthetic scenes: per split, the true camera -> wheel lag (a diagnostic)

    def split_dir(self, split: str) -> Path:
        return self.root / split


def read_scene_info(scene_dir: str | Path) -> SceneInfo:
    scene_dir = Path(scene_dir)
    path = scene_dir / "scene.yaml"
    if not path.is_file():
        raise SceneFormatError(f"{path}: missing; every scene directory needs a scene.yaml (see docs/DATASET.md)")
    try:
        meta = yaml.safe_load(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError as err:
        raise SceneFormatError(f"{path}: not UTF-8 text ({err.reason} at byte {err.start}); scene.yaml is a "
                               "UTF-8 YAML file with name, fps and classes") from None
    except yaml.YAMLError as err:
        raise SceneFormatError(f"{path}: not valid YAML ({err})") from err
    if not isinstance(meta, dict):
        raise SceneFormatError(f"{path}: expected a mapping with name, fps and classes")
    if "fps" not in meta:
        raise SceneFormatError(f"{path}: no 'fps' given; add the video frame rate, e.g. 'fps: 30'")
    fps = meta["fps"]
    if not is_finite_number(fps) or fps <= 0:
        raise SceneFormatError(f"{path}: 'fps' must be a positive number, got {fps!r}")
    classes = meta.get("classes")
    if not classes:
        raise SceneFormatError(f"{path}: no 'classes' given; list the terrain class names, e.g. 'classes: [Tile, Carpet]'")
    if not isinstance(classes, list) or not all(isinstance(c, str) and c.strip() for c in classes):
        raise SceneFormatError(f"{path}: 'classes' must be a list of non-empty names, got {classes!r}")
    padded = [c for c in classes if c != c.strip()]
    if padded:  # labels.csv entries are stripped, so "Tile " could never match one
        raise SceneFormatError(f"{path}: class names must not start or end with spaces: {padded}")
    if len(set(classes)) != len(classes):
        raise SceneFormatError(f"{path}: 'classes' lists a name twice: {classes}")
    synthetic = meta.get("synthetic") if isinstance(meta.get("synthetic"), dict) else {}
    ceiling = synthetic.get("lag_ceiling_nmi")
    lag = synthetic.get("camera_lag_frames")
    if lag is not None and not (isinstance(lag, dict) and set(lag) <= set(SPLITS)
                                and all(is_int(v) and v >= 0 for v in lag.values())):
        raise SceneFormatError(f"{path}: 'synthetic.camera_lag_frames' must map splits ({', '.join(SPLITS)}) to "
                               f"non-negative whole frame counts, got {lag!r}")
    return SceneInfo(name=str(meta.get("name") or scene_dir.name), fps=float(fps), classes=tuple(classes), root=scene_dir,
                     lag_ceiling_nmi=dict(ceiling) if isinstance(ceiling, dict) else None,
                     camera_lag_frames={str(k): int(v) for k, v in lag.items()} if lag is not None else None)


# ------------------------------------------------------------------------------------------------ recordings


def split_recordings(scene: SceneInfo, split: str) -> list[Path]:
    """The recordings of a split: the split directory itself when it holds a video and audio, or else its drive
    folders (``<split>/<drive>/`` with their own video, audio and labels.csv), in natural name order.

    A scene recorded in several sessions keeps one drive per session: features are cached per drive and
    sequences never run across two drives.
    """
    split_dir = scene.split_dir(split)
    if not split_dir.is_dir():
        raise SceneFormatError(f"{split_dir}: split directory missing (expected {scene.root}/{{train,test}}/)")
    own = [n for n in VIDEO_NAMES + ("frames",) + AUDIO_NAMES + ("labels.csv",) if (split_dir / n).exists()]
    drives = [d for d in split_dir.iterdir() if d.is_dir() and d.name != "frames" and not d.name.startswith(".")]
    if own or not drives:
        if own and any((d / n).exists() for d in drives for n in VIDEO_NAMES + ("frames",) + AUDIO_NAMES):
            raise SceneFormatError(f"{split_dir}: holds a recording ({', '.join(own)}) and drive folders "
                                   f"({', '.join(sorted(d.name for d in drives))}); a split is one or the other")
        return [split_dir]  # one recording (what is missing in it is reported when it is read)
    for drive in drives:
        if not any((drive / n).exists() for n in VIDEO_NAMES + ("frames",)):
            raise SceneFormatError(f"{drive}: a drive folder needs a video ({', '.join(VIDEO_NAMES)} or frames/), "
                                   f"an audio file ({', '.join(AUDIO_NAMES)}) and, to be scored, labels.csv")
    return _in_natural_order(drives, lambda d: d.name, lambda a, b: SceneFormatError(
        f"{split_dir}: drives {a.name} and {b.name} have no order; name them so that each number occurs once"))


# --------------------------------------------------------------------------------------------------- frames


def _find_one(split_dir: Path, names: Sequence[str], what: str, one: str, expected: str) -> Path:
    """The one of ``names`` that the split holds (its ``what``, "a split has one ``one``"): refused where it
    holds none, or more than one."""
    found = [split_dir / n for n in names if (split_dir / n).exists()]
    if len(found) > 1:
        raise SceneFormatError(f"{split_dir}: holds {' and '.join(p.name for p in found)}; a split has one {one}, "
                               "remove the others")
    if not found:
        raise SceneFormatError(f"{split_dir}: missing {what} (expected one of {expected})")
    return found[0]


def video_source(split_dir: Path) -> Path:
    """The split's video file or frames/ folder (exactly one of them)."""
    return _find_one(split_dir, VIDEO_NAMES + ("frames",), "video", "video source",
                     f"{', '.join(VIDEO_NAMES)} or frames/")


def _natural_key(name: str) -> tuple:
    """``frame_10`` after ``frame_9``, ``1614028376.25`` before ``1614028376.5``: numbers (with a decimal part,
    as timestamp exporters write them) compare as numbers, the text between them as text."""
    parts = re.split(r"(\d+(?:\.\d+)?)", name)
    return tuple((1, float(p)) if i % 2 else (0, p) for i, p in enumerate(parts))


def frame_files(folder: Path) -> list[Path]:
    """The images of a frames folder in time order: names sorted naturally (``2.png`` before ``10.png``).

    Two names that differ only in zero padding (``7.png``, ``007.png``) have no order: refused.
    """
    files = [p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES and not p.name.startswith(".")]
    if not files:
        raise SceneFormatError(f"{folder}: frames folder holds no images ({', '.join(IMAGE_SUFFIXES)})")
    return _in_natural_order(files, lambda p: p.stem, lambda a, b: SceneFormatError(
        f"{folder}: {a.name} and {b.name} number the same frame; name frames so that each number occurs once "
        "(e.g. 000000.png, 000001.png, ...)"))


def _in_natural_order(paths: list[Path], name_of, clash) -> list[Path]:
    """``paths`` sorted by the natural key of ``name_of(path)``; two with one key have no order: ``clash(a, b)``
    is raised."""
    keyed = sorted(((_natural_key(name_of(p)), p) for p in paths), key=lambda kp: (kp[0], kp[1].name))
    for (k1, p1), (k2, p2) in zip(keyed, keyed[1:]):
        if k1 == k2:
            raise clash(p1, p2)
    return [p for _, p in keyed]


def _container_property(source: Path, prop: int) -> float:
    """One property a video's container states (OpenCV's 0 where it states none)."""
    cap = cv2.VideoCapture(str(source))
    try:
        return cap.get(prop)
    finally:
        cap.release()


def estimate_frame_count(source: Path) -> int | None:
    """Frames to expect (exact for a folder; the container's estimate for a video): for progress bars only."""
    if source.is_dir():
        return len(frame_files(source))
    n = int(_container_property(source, cv2.CAP_PROP_FRAME_COUNT))
    return n if n > 0 else None


def container_frame_rate(source: Path) -> float | None:
    """The frame rate a video's container states (None for a frames folder or a container without one)."""
    if source.is_dir():
        return None
    rate = _container_property(source, cv2.CAP_PROP_FPS)
    return rate if math.isfinite(rate) and rate > 0 else None


def iter_frames(source: Path, fps: float | None = None, bgr: bool = False) -> Iterator[np.ndarray]:
    """Yield RGB uint8 frames (H, W, 3) from a video file or a frames/ folder, in time order.

    ``bgr``: OpenCV's channel order, as decoded. A caller that crops and resizes first swaps the channels of the
    small crop instead of the whole frame (the swap commutes with both: the same values, less work).

    Raises SceneFormatError for an unreadable or empty source, or a container frame rate that disagrees with
    scene.yaml's (that would misalign audio and video).
    """
    if source.is_dir():
        first = None
        for path in frame_files(source):
            img = cv2.imread(str(path), cv2.IMREAD_COLOR)
            if img is None:
                raise SceneFormatError(f"{path}: not a readable image")
            if first is None:
                first = (path, img.shape)
            elif img.shape != first[1]:  # a fixed-pixel crop would cover another field of view
                raise SceneFormatError(f"{path}: {img.shape[1]}x{img.shape[0]} pixels, but {first[0].name} is "
                                       f"{first[1][1]}x{first[1][0]}; every frame of a folder must have one size")
            yield img if bgr else cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
        return
    if not source.is_file():
        raise SceneFormatError(f"{source}: video file missing")
    cap = cv2.VideoCapture(str(source))
    try:
        if not cap.isOpened():
            raise SceneFormatError(f"{source}: OpenCV cannot open this video (unreadable or unsupported container)")
        container_fps = cap.get(cv2.CAP_PROP_FPS)
        listed = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))  # the container's count (an estimate in some formats)
        if fps is not None and container_fps > 0:
            check_frame_rate(source, container_fps, fps, listed)
        rate = fps or container_fps  # the rate frames are paired with audio at
        frame_times = FrameTimes(source, rate) if rate > 0 else None
        n = 0
        while True:
            ok, frame = cap.read()
            if not ok:
                break
            if frame_times is not None:
                frame_times.check(n, cap.get(cv2.CAP_PROP_POS_MSEC))
            n += 1
            yield frame if bgr else cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)
        if n == 0:
            raise SceneFormatError(f"{source}: the video holds no decodable frames")
        if fps is not None and container_fps > 0:
            check_frame_rate(source, container_fps, fps, n)
        check_decoded_count(source, n, listed, rate)
    finally:
        cap.release()


def reencode_advice(fps: float) -> str:
    """How to make a video's frames sit at index / fps, for the errors that refuse one."""
    return f"re-encode the video at a constant rate (e.g. ffmpeg -i IN -vf fps={fps:.10g} OUT)"


def check_frame_rate(source: Path, container_fps: float, fps: float, n_frames: int) -> None:
    """Refuse a video whose container rate disagrees with scene.yaml's by more than 1 %, or by enough that over
    its ``n_frames`` frames the two clocks drift apart by more than one frame (29.97 against 30 fps: 0.6 s after
    ten minutes, beyond which every MFCC window would be taken from the wrong stretch of audio)."""
    drift_s = max(n_frames, 0) * abs(1 / container_fps - 1 / fps)
    if abs(container_fps - fps) > 0.01 * fps or drift_s > 1 / fps:
        # the rate in full: over a long drive a rounded one would drift past a frame again
        raise SceneFormatError(
            f"{source}: the container says {container_fps:.10g} fps but scene.yaml says {fps:g}; over its "
            f"{n_frames} frames the two clocks drift {drift_s:.2f} s apart; set fps: {container_fps:.10g} in "
            "scene.yaml, or, if the camera recorded at a variable rate (the container's is then an average), "
            f"{reencode_advice(fps)}; a wrong rate would misalign audio and video"
        )


class FrameTimes:
    """Checks each decoded frame's timestamp against the time its index stands for (index / fps, from the
    video's start), which is how frames are paired with audio. A variable-frame-rate video (phones drop frames in
    low light) or one with lost frames drifts from it.

    The start is the median offset (stamp - index / fps) of the first ``WINDOW`` stamped frames after frame 0;
    the video is refused once the median offset of the last ``WINDOW`` stamped frames is more than ``TOLERANCE``
    frame periods from it, naming the first frame of that run: two or more lost frames, anywhere after frame 5, or
    a drifting rate. A median over a few frames lets stray stamps pass (up to two in five), and one lost frame in
    all (a frame's misalignment, 33 ms at 30 fps, about 1 % of the 2.8 s MFCC window) where the stamps jitter by
    less than a quarter period either way (the start's own median moves with the jitter). Frames lost before
    frames 1-3 show as frame 0 stamped before that start: refused beyond ``TOLERANCE`` periods. OpenCV's FFmpeg
    backend falls back to a frame's decode time where its pts is 0 or missing, which can stamp frame 0 early by
    the decoder's delay; that time is negative, so a negative frame 0 is refused only beyond ``DECODE_DELAY``
    periods (and up to that many frames lost before frames 1-3 then pass). Stamps of 0 after frame 0 (OpenCV's
    "none"; an AVI's last B-frames) or not finite are skipped. A backend without timestamps (all 0) is not checked, nor a
    video with fewer than ``WINDOW`` stamped frames after frame 0."""

    WINDOW = 5  # stamped frames in a median (odd)
    TOLERANCE = 1.5  # frame periods: a lost frame is one period, rounding of a 1 ms time base well under half
    DECODE_DELAY = 4  # frame periods a negative frame 0 may be early (B-frame reordering delays decoding)

    def __init__(self, source: Path, fps: float):
        if not (is_finite_number(fps) and fps > 0):
            raise SceneFormatError(f"{source}: {fps!r} is no frame rate to check its timestamps against; set a "
                                   "positive fps in scene.yaml")
        self.source, self.fps, self.period_ms = source, float(fps), 1000.0 / fps
        self.frame0_ms: float | None = None
        self.recent: deque[tuple[int, float]] = deque(maxlen=self.WINDOW)  # (index, offset in ms)
        self.start_ms: float | None = None
        self.anchors = ""  # the frames that set the start, for messages

    def check(self, index: int, time_ms: float) -> None:
        if not math.isfinite(time_ms):
            return
        if index == 0:
            self.frame0_ms = time_ms
            return
        if time_ms == 0:  # no stamp
            return
        self.recent.append((index, time_ms - index * self.period_ms))
        if len(self.recent) < self.WINDOW:
            return
        median = sorted(o for _, o in self.recent)[self.WINDOW // 2]
        if self.start_ms is None:
            self.start_ms, self.anchors = median, f"frames {self.recent[0][0]}-{self.recent[-1][0]}"
            self._check_frame0()
        elif abs(median - self.start_ms) > self.TOLERANCE * self.period_ms:
            self._refuse(median)

    def _check_frame0(self) -> None:
        if self.frame0_ms is None:
            return
        early = (self.start_ms - self.frame0_ms) / self.period_ms
        if early > (self.DECODE_DELAY if self.frame0_ms < 0 else self.TOLERANCE):
            raise SceneFormatError(
                f"{self.source}: frame 0 is stamped {self.frame0_ms / 1000:.3f} s, but {self.anchors} are stamped "
                f"as if the video started at {self.start_ms / 1000:.3f} s, {early:.1f} frame periods at "
                f"{self.fps:.10g} fps later: frames are lost among the first ones, or its rate is not scene.yaml's "
                f"fps, so frames would be paired with the wrong audio; {reencode_advice(self.fps)}")

    def _refuse(self, median: float) -> None:
        tolerance = self.TOLERANCE * self.period_ms
        first, offset = next((i, o) for i, o in self.recent
                             if abs(o - self.start_ms) > tolerance and abs(o - median) <= tolerance)
        off = (median - self.start_ms) / self.period_ms
        raise SceneFormatError(
            f"{self.source}: from frame {first} on, frames are stamped {off:+.1f} "
            f"frame periods off the time their index stands for at {self.fps:.10g} fps (the median of {self.WINDOW} "
            f"frames; the start is where {self.anchors} put it, {self.start_ms / 1000:.3f} s): frame {first} is "
            f"stamped {(offset - self.start_ms + first * self.period_ms) / 1000:.3f} s after it but stands for "
            f"{first * self.period_ms / 1000:.3f} s; the video has a variable frame rate or lost frames, or its "
            f"rate is not scene.yaml's fps, so frames would be paired with the wrong audio; "
            f"{reencode_advice(self.fps)}")


def check_decoded_count(source: Path, decoded: int, listed: int, fps: float) -> None:
    """Warn when a video decodes 2 or more frames short of the count its container lists: a file cut short has
    lost its end (the frames that decode stay paired with the right audio, and frame timestamps catch a gap in
    the middle, FrameTimes), but the count is only an estimate from the duration in some containers (MKV, whose
    duration can include a longer audio track), so a shortfall alone is not refused. A labelled split cut short
    is refused by labels.csv's row count."""
    missing = listed - decoded
    if listed <= 0 or missing < 2:  # no count listed, or an estimate off by one
        return
    seconds = f" ({missing / fps:.1f} s fewer)" if fps > 0 else ""  # without a rate, the count alone
    log.warning("%s: the container lists %d frames but %d were decoded%s; if the file was cut short or is corrupt "
                "its end is missing, re-export it", source, listed, decoded, seconds)


# ---------------------------------------------------------------------------------------------------- audio


def audio_path(split_dir: Path) -> Path:
    """The split's audio file (exactly one of AUDIO_NAMES)."""
    return _find_one(split_dir, AUDIO_NAMES, "audio", "audio file", ", ".join(AUDIO_NAMES))


@dataclass(frozen=True)
class AudioFile:
    """A recording's audio, read in blocks: ``read(start, stop)`` gives the mono mix (channels averaged, as the
    features use it) of samples ``start:stop`` as float32, zeros outside the file. Made by :func:`open_audio`,
    which has checked the whole file."""

    path: Path
    rate: int
    n_samples: int
    channels: int

    def read(self, start: int, stop: int) -> np.ndarray:
        return read_clipped(self.n_samples, start, stop, self._mono)

    def _mono(self, lo: int, hi: int) -> np.ndarray:
        with sf.SoundFile(str(self.path)) as f:
            f.seek(lo)
            data = f.read(hi - lo, dtype="float32", always_2d=True)
        if len(data) != hi - lo:
            raise SceneFormatError(f"{self.path}: holds {lo + len(data)} readable samples, its header says "
                                   f"{self.n_samples} (a truncated file?)")
        return data.mean(axis=1) if data.shape[1] > 1 else data[:, 0]


def read_clipped(n_samples: int, start: int, stop: int, fetch) -> np.ndarray:
    """Samples ``start:stop`` of a signal of ``n_samples`` as float32, zeros outside it; ``fetch(lo, hi)`` gives
    the samples inside (0 <= lo < hi <= n_samples)."""
    out = np.zeros(max(stop - start, 0), dtype=np.float32)
    lo, hi = max(start, 0), min(stop, n_samples)
    if hi > lo:
        out[lo - start:hi - start] = fetch(lo, hi)
    return out


AUDIO_BLOCK = 1 << 20  # samples per read: what audio ever takes in memory, whatever the recording's length


def open_audio(path: Path) -> AudioFile:
    """Check a WAV/FLAC file in one pass of bounded blocks and return it as an :class:`AudioFile`.

    Rejects empty and non-finite audio, and a mono mix that carries nothing: all zeros (also channels that cancel
    each other, e.g. a stereo pair in anti-phase) or one constant value.
    """
    if not path.is_file():
        raise SceneFormatError(f"{path}: audio file missing")
    n, nonfinite, any_signal = 0, 0, False
    mono_energy = channel_energy = 0.0
    low, high, first = math.inf, -math.inf, 0.0
    try:
        with sf.SoundFile(str(path)) as f:
            rate, channels = int(f.samplerate), int(f.channels)
            while True:  # f.read, not f.blocks: a block's length is what was read (a file shorter than its header)
                data = f.read(AUDIO_BLOCK, dtype="float32", always_2d=True)
                if not len(data):
                    break
                finite = np.isfinite(data)
                if not finite.all():
                    nonfinite += int((~finite).any(axis=1).sum())
                    n += len(data)
                    continue
                mono = data.mean(axis=1) if channels > 1 else data[:, 0]
                if n == 0:
                    first = float(mono[0])
                n += len(data)
                any_signal = any_signal or bool(np.any(data))
                mono_energy += float(np.dot(mono, mono))
                channel_energy += float(np.vdot(data, data))
                low, high = min(low, float(mono.min())), max(high, float(mono.max()))
    except (sf.LibsndfileError, RuntimeError) as err:
        raise SceneFormatError(f"{path}: not a readable WAV/FLAC file ({err})") from err
    if n == 0:
        raise SceneFormatError(f"{path}: the audio is empty (0 samples)")
    if nonfinite:
        raise SceneFormatError(f"{path}: the audio contains NaN or Inf ({nonfinite} samples)")
    if not any_signal:
        raise SceneFormatError(f"{path}: the audio is all zeros (was the microphone connected?)")
    # cancelling channels leave at most rounding noise: 60 dB below the channels themselves
    if channels > 1 and math.sqrt(mono_energy) < 1e-3 * math.sqrt(channel_energy) / math.sqrt(channels):
        raise SceneFormatError(f"{path}: the {channels} channels cancel to silence when mixed to mono "
                               "(one channel in anti-phase?); keep the microphone's channel only")
    if high == low:
        raise SceneFormatError(f"{path}: the audio is one constant value ({first:g}) throughout: no signal")
    return AudioFile(path, rate, n, channels)


def check_audio_covers_video(path: Path, n_samples: int, rate: int, n_frames: int, fps: float,
                             tolerance_s: float) -> None:
    """Audio must last as long as the video (frame count / fps), up to ``tolerance_s`` seconds."""
    audio_s = n_samples / rate
    video_s = n_frames / fps
    if audio_s + tolerance_s < video_s:
        raise SceneFormatError(
            f"{path}: the audio lasts {audio_s:.3f} s but the video has {n_frames} frames at {fps:g} fps "
            f"({video_s:.3f} s); it is {video_s - audio_s:.3f} s short, beyond the tolerance of {tolerance_s:g} s"
        )


# --------------------------------------------------------------------------------------------------- labels


def read_labels(path: Path, classes: Sequence[str], n_frames: int) -> np.ndarray:
    """Return int64 class indices, one per frame, from a ``frame,label`` CSV covering every frame exactly once."""
    if not path.is_file():
        raise SceneFormatError(f"{path}: labels file missing")
    index = {name: i for i, name in enumerate(classes)}
    try:
        with path.open(newline="", encoding="utf-8-sig") as f:  # -sig: a spreadsheet's "CSV UTF-8" starts with a BOM
            rows = list(csv.reader(f))
    except UnicodeDecodeError as err:
        raise SceneFormatError(f"{path}: not UTF-8 text ({err.reason} at byte {err.start}); save labels.csv as "
                               "UTF-8 (class names must match scene.yaml's)") from None
    if not rows or [c.strip() for c in rows[0]] != ["frame", "label"]:
        raise SceneFormatError(f"{path}: the header must be 'frame,label', got {','.join(rows[0]) if rows else 'nothing'!r}")
    body = [r for r in rows[1:] if r]
    if len(body) != n_frames:
        given = {int(r[0]) for r in body if r and r[0].strip().lstrip("-").isdigit()}
        missing = [i for i in range(n_frames) if i not in given]
        hint = f"; frames without a label start with {missing[:5]}" if missing else ""
        raise SceneFormatError(f"{path}: {len(body)} label rows but the video has {n_frames} frames{hint}")
    labels = np.full(n_frames, -1, dtype=np.int64)
    for line, row in enumerate(body, start=2):
        if len(row) != 2:
            raise SceneFormatError(f"{path} line {line}: expected 'frame,label', got {row}")
        try:
            frame = int(row[0])
        except ValueError:
            raise SceneFormatError(f"{path} line {line}: frame {row[0]!r} is not an integer") from None
        if not 0 <= frame < n_frames:
            raise SceneFormatError(f"{path} line {line}: frame {frame} is out of range 0..{n_frames - 1}")
        name = row[1].strip()
        if name not in index:
            raise SceneFormatError(
                f"{path} line {line}: label {name!r} is not a class of scene.yaml ({', '.join(classes)})"
            )
        if labels[frame] != -1:
            raise SceneFormatError(f"{path} line {line}: frame {frame} is labelled twice")
        labels[frame] = index[name]
    # equal counts, every frame in range and none twice: every frame is labelled exactly once
    return labels


# ---------------------------------------------------------------------------------------------------- write


def write_scene_info(scene_dir: Path, name: str, fps: float, classes: Sequence[str], extra: dict | None = None) -> None:
    meta = {"name": name, "fps": fps, "classes": list(classes)}
    if extra:
        meta.update(extra)
    (scene_dir / "scene.yaml").write_text(yaml.safe_dump(meta, sort_keys=False))


def write_split(split_dir: Path, frames: Sequence[np.ndarray] | Iterator[np.ndarray], audio: np.ndarray, rate: int,
                fps: float, labels: Sequence[str] | None = None, as_frames_folder: bool = False) -> int:
    """Write one split in the documented format; returns the number of frames written.

    Callers write into a temporary directory (see :func:`terrain.io.atomic_directory`), so a crash leaves nothing.
    """
    split_dir.mkdir(parents=True, exist_ok=True)
    n = 0
    writer = None
    try:
        for frame in frames:
            bgr = cv2.cvtColor(np.ascontiguousarray(frame), cv2.COLOR_RGB2BGR)
            if as_frames_folder:
                (split_dir / "frames").mkdir(exist_ok=True)
                cv2.imwrite(str(split_dir / "frames" / f"{n:06d}.png"), bgr)
            else:
                if writer is None:
                    h, w = bgr.shape[:2]
                    writer = cv2.VideoWriter(str(split_dir / "video.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
                    if not writer.isOpened():
                        raise RuntimeError(f"{split_dir / 'video.mp4'}: OpenCV could not open an mp4v writer")
                writer.write(bgr)
            n += 1
    finally:
        if writer is not None:
            writer.release()
    sf.write(str(split_dir / "audio.wav"), audio, rate, subtype="PCM_16")
    if labels is not None:
        if len(labels) != n:
            raise ValueError(f"{len(labels)} labels for {n} frames")
        with (split_dir / "labels.csv").open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["frame", "label"])
            w.writerows((i, name) for i, name in enumerate(labels))
    return n
