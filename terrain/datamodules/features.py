"""Per-frame features exactly as the paper states them, cached on disk.

Audio: 26 MFCCs per video frame from a 2.8 s analysis window *centred on the frame's time* (frame i at i / fps),
hop = 1 / fps, FFT size 2^16. The paper's parameter names are those of python_speech_features' ``mfcc(signal,
samplerate, winlen=2.8, winstep=1/30, numcep=26, nfft=65536)``; the transform itself is torchaudio's
:class:`~torchaudio.transforms.MFCC`. Conventions that differ from python_speech_features (docs/DATASET.md):

* window: Hann over the 2.8 s (psf's default is rectangular, which leaks badly with a 2^16 FFT);
* c0 is the DCT's zeroth coefficient (psf's ``appendEnergy`` swaps in the log frame energy);
* no cepstral lifter (psf lifts by 22): a fixed per-coefficient scale, cancelled exactly by the per-coefficient
  standardisation the DataModule applies;
* mel filters are torchaudio's (HTK mel scale, as psf, but interpolated in frequency rather than snapped to bins).
Kept from psf: 26 mel filters, pre-emphasis 0.97, natural log of the mel energies, orthonormal DCT-II, power spectrum.

torchaudio's own framing cannot do this alignment: 1/fps is not a whole number of samples at every rate
(200 Hz / 30 fps) and its centre padding needs a signal longer than n_fft / 2. So the frames are cut here, one per
video frame, reflect-padded at the edges, and each is handed to the MFCC transform as a single n_fft-long frame.

Images: the centre crop of :mod:`terrain.datamodules.preprocessing`, stored as uint8.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import shutil
import tempfile
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Iterable

import numpy as np
import soundfile
import torch
import torchaudio
from tqdm.auto import tqdm

from terrain.checks import as_python_number, is_finite_number, is_int
from terrain.datamodules.preprocessing import crop_resize
from terrain.datamodules.scene import (
    SceneFormatError,
    SceneInfo,
    audio_path,
    check_audio_covers_video,
    estimate_frame_count,
    frame_files,
    split_recordings,
    iter_frames,
    AUDIO_BLOCK,
    open_audio,
    read_clipped,
    read_labels,
    video_source,
)
from terrain.io import atomic_directory, discard_directory, remove_stale_temporaries
from terrain.log import RankedLogger

log = RankedLogger(__name__)

# Bump when the feature code changes meaning: it is part of every cache key. 2: audio streamed in blocks (the
# resampled length is now the exact ceil(new * n / orig); torchaudio's float32 ceil could differ by a few samples
# beyond 2^24 of them, ~13 min at 22,050 Hz, which moved the reflected last frames). 3: videos are checked for
# clock drift against scene.yaml's fps and for frames stamped off their index (an entry made before was not).
# 4: frame timestamps checked as the median of five frames (lost frames among the first, after a stray stamp, a
# clock reset, under jitter).
FEATURE_VERSION = 4


@dataclass(frozen=True)
class FeatureConfig:
    sample_rate: int | None = 22050  # feature rate; None keeps the file's own rate (vibration / IMU channels)
    n_mfcc: int = 26
    n_mels: int = 26
    window_s: float = 2.8
    n_fft: int = 65536
    preemphasis: float = 0.97
    f_min: float = 0.0
    f_max: float | None = None  # None: Nyquist
    image_size: int = 128
    crop_size: int | None = 128  # centre square in source pixels; None: the largest centred square
    audio_tolerance_s: float = 0.1  # how much shorter than the video the audio may be
    chunk_frames: int = 64  # MFCC frames per FFT batch (memory: chunk * n_fft * 4 bytes)

    def __post_init__(self) -> None:
        def positive_int(name, value, none_ok=False):
            if none_ok and value is None:
                return
            if not is_int(value) or value < 1:
                raise ValueError(f"data.features.{name} must be a whole number >= 1{' or null' if none_ok else ''}, "
                                 f"got {value!r}")

        for name in ("n_mfcc", "n_mels", "n_fft", "image_size", "chunk_frames"):
            positive_int(name, getattr(self, name))
        positive_int("sample_rate", self.sample_rate, none_ok=True)
        positive_int("crop_size", self.crop_size, none_ok=True)  # 0 is not "the largest square": that is null
        if self.n_mfcc > self.n_mels:
            raise ValueError(f"data.features.n_mfcc={self.n_mfcc} exceeds n_mels={self.n_mels} (the DCT of "
                             f"{self.n_mels} mel energies has {self.n_mels} coefficients)")
        for name in ("window_s", "audio_tolerance_s", "preemphasis", "f_min"):
            value = getattr(self, name)
            if not is_finite_number(value) or value < 0:
                raise ValueError(f"data.features.{name} must be a number >= 0, got {value!r}")
        if self.window_s <= 0:
            raise ValueError(f"data.features.window_s must be > 0 seconds, got {self.window_s!r}")
        if self.f_max is not None and (not is_finite_number(self.f_max) or not self.f_max > self.f_min):
            raise ValueError(f"data.features.f_max={self.f_max!r} must exceed f_min={self.f_min!r} (or be null)")
        for f in fields(self):  # NumPy scalars as Python numbers: the cache key is JSON
            object.__setattr__(self, f.name, as_python_number(getattr(self, f.name)))


def check_audio_rate(path: Path, rate: int, cfg: FeatureConfig) -> None:
    """Refuse a recording whose rate leaves the MFCCs meaningless; warn where only the top mel filters go empty.

    The analysis window must hold at least two samples per mel filter, and the recording's own band (up to half
    its rate: resampling up adds nothing) must reach at least half of the mel filters; those above it see only
    resampling noise.
    """
    feature_rate = cfg.sample_rate or rate
    window = int(round(cfg.window_s * feature_rate))
    if window > cfg.n_fft:
        raise SceneFormatError(f"{path}: at {feature_rate} Hz a {cfg.window_s:g} s window holds {window} samples, more "
                               f"than n_fft={cfg.n_fft}; set data.features.sample_rate to a lower rate (default "
                               "22050) or raise data.features.n_fft")
    if window < 2 * cfg.n_mels:
        raise SceneFormatError(f"{path}: at {feature_rate} Hz a {cfg.window_s:g} s window holds {window} samples, "
                               f"too few for {cfg.n_mels} mel filters (at least {2 * cfg.n_mels}): the recording's "
                               f"rate ({rate} Hz) is too low for these features")
    f_max = cfg.f_max or feature_rate / 2
    mels = np.linspace(_hz_to_mel(cfg.f_min), _hz_to_mel(f_max), cfg.n_mels + 2)
    empty = int((mels[:cfg.n_mels] >= _hz_to_mel(rate / 2)).sum())  # filters starting above the file's band
    if empty > cfg.n_mels // 2:
        raise SceneFormatError(
            f"{path}: recorded at {rate} Hz, so it holds nothing above {rate / 2:g} Hz, but the mel filters span "
            f"{cfg.f_min:g}-{f_max:g} Hz at the feature rate {feature_rate} Hz: {empty} of {cfg.n_mels} would see "
            "only resampling noise; set data.features.sample_rate=null to analyse it at its own rate"
        )
    if empty:
        log.warning("%s: recorded at %d Hz; %d of the %d mel filters lie above its %g Hz band and see only "
                    "resampling noise (data.features.sample_rate=null analyses it at its own rate)",
                    path, rate, empty, cfg.n_mels, rate / 2)


def _hz_to_mel(hz: float) -> float:  # HTK, as the MFCC transform's mel_scale="htk"
    return 2595.0 * math.log10(1.0 + hz / 700.0)


# ---------------------------------------------------------------------------------------------------- audio


class _ArrayAudio:
    """An in-memory signal behind :class:`AudioFile`'s ``read``: mono mix, zeros outside."""

    def __init__(self, audio: np.ndarray, rate: int):
        audio = np.asarray(audio, dtype=np.float32)
        self.mono = audio.mean(axis=1) if audio.ndim == 2 else audio
        self.rate, self.n_samples = int(rate), len(self.mono)

    def read(self, start: int, stop: int) -> np.ndarray:
        return read_clipped(self.n_samples, start, stop, lambda lo, hi: self.mono[lo:hi])


class _FeatureSignal:
    """The signal the MFCCs analyse (resampled to the feature rate, pre-emphasised), computed block by block.

    ``get(lo, hi)`` returns samples ``lo:hi`` of it. Values are those of resampling and pre-emphasising the whole
    recording at once: blocks are resampled from source samples aligned to the resampler's period, with a margin
    of zeros-or-neighbours wider than its kernel, exactly as the whole-signal call pads its ends with zeros.
    Memory: one block (``AUDIO_BLOCK`` samples and the request) whatever the recording's length.
    """

    def __init__(self, source, feature_rate: int, preemphasis: float):
        self.source, self.rate, self.preemphasis = source, feature_rate, preemphasis
        self.resampler = None
        if feature_rate != source.rate:
            # the kernel in float32, as torchaudio.functional.resample builds it for a float32 signal
            self.resampler = torchaudio.transforms.Resample(source.rate, feature_rate, dtype=torch.float32)
            g = math.gcd(source.rate, feature_rate)
            self.orig, self.new = source.rate // g, feature_rate // g  # periods in source / feature samples
            self.n = -(-self.new * source.n_samples // self.orig)  # torchaudio's ceil(new * length / orig)
            self.margin = self.orig * (2 + -(-(self.resampler.width + self.orig) // self.orig))  # source samples
        else:
            self.n = source.n_samples
        self.cached_lo, self.cached = 0, np.empty(0, np.float32)

    def _resampled(self, lo: int, hi: int) -> np.ndarray:
        """Samples lo:hi (0 <= lo < hi <= n) of the feature-rate signal, before pre-emphasis."""
        if self.resampler is None:
            return self.source.read(lo, hi)
        first, last = lo // self.new, -(-hi // self.new)  # whole resampler periods covering lo:hi
        raw = self.source.read(first * self.orig - self.margin, last * self.orig + self.margin)
        with torch.no_grad():
            out = self.resampler(torch.from_numpy(raw)).numpy()
        skip = self.margin // self.orig * self.new  # feature samples that come from the margin
        return out[skip + lo - first * self.new:skip + hi - first * self.new]

    def get(self, lo: int, hi: int) -> np.ndarray:
        if not (self.cached_lo <= lo and hi <= self.cached_lo + len(self.cached)):
            block_hi = min(self.n, max(hi, lo + AUDIO_BLOCK))
            start = max(lo - 1, 0)  # pre-emphasis needs the sample before the block
            x = self._resampled(start, block_hi)
            if self.preemphasis:
                y = x.copy()
                y[1:] -= self.preemphasis * x[:-1]  # y[t] = x[t] - a x[t-1]; y[0] = x[0], as torchaudio's
                x = y
            self.cached_lo, self.cached = lo, x[lo - start:]
        return self.cached[lo - self.cached_lo:hi - self.cached_lo]


def _reflect(index: np.ndarray, n: int) -> np.ndarray:
    """``np.pad(..., mode="reflect")``'s source index for padded positions ``index`` (relative to sample 0)."""
    if n == 1:
        return np.zeros_like(index)
    period = 2 * (n - 1)
    folded = np.mod(index, period)
    return np.where(folded < n, folded, period - folded)


def mfcc_per_frame(audio, rate: int, n_frames: int, fps: float, cfg: FeatureConfig = FeatureConfig(),
                   progress: bool = False) -> np.ndarray:
    """Exactly one MFCC vector per video frame: (n_frames, n_mfcc) float32.

    ``audio``: an :class:`AudioFile` (read in blocks: a recording of any length takes bounded memory) or an array
    of samples (samples,) or (samples, channels); channels are averaged to mono. ``rate``: its sample rate.
    """
    source = audio if hasattr(audio, "read") else _ArrayAudio(audio, rate)
    if source.rate != rate:
        raise ValueError(f"rate={rate} but the audio is at {source.rate} Hz")
    sr = cfg.sample_rate if cfg.sample_rate is not None else rate
    win = int(round(cfg.window_s * sr))
    if win > cfg.n_fft:
        raise ValueError(
            f"a {cfg.window_s} s window at {sr} Hz is {win} samples, more than n_fft={cfg.n_fft}; "
            "lower the feature sample_rate (default 22050) or raise n_fft"
        )
    if win < 2:
        raise ValueError(f"a {cfg.window_s} s window at {sr} Hz is under two samples")
    signal = _FeatureSignal(source, sr, cfg.preemphasis)
    centres = np.round(np.arange(n_frames) * sr / fps).astype(np.int64)
    left = win // 2  # frame i's window: samples centres[i] - left ... + win, reflected at the signal's ends
    # What torchaudio's MFCC transform computes for one n_fft-long frame (center=False), done directly: its stft
    # centres the win-long window inside the frame and zero-pads around it; |rfft|^2, HTK mel filters, log(+1e-6),
    # orthonormal DCT-II. Written out, the frame and spectrum buffers are allocated once, frames are filled by
    # slice copies (not a gathered index tensor) and |X|^2 is re^2 + im^2, summed into the filters in one
    # matmul: 3.2x faster (bench/mfcc_speed.py), the values the transform's to float32 rounding
    # (tests/test_features.py).
    f_max = cfg.f_max if cfg.f_max is not None else float(sr // 2)
    mel_filters = torchaudio.functional.melscale_fbanks(cfg.n_fft // 2 + 1, cfg.f_min, f_max, cfg.n_mels, sr,
                                                        norm=None, mel_scale="htk")
    mel_filters2 = mel_filters.repeat_interleave(2, dim=0)
    dct = torchaudio.functional.create_dct(cfg.n_mfcc, cfg.n_mels, norm="ortho")
    window = torch.hann_window(win)
    offset = (cfg.n_fft - win) // 2
    buffer = torch.zeros(min(cfg.chunk_frames, n_frames), cfg.n_fft)
    spectrum = torch.empty(len(buffer), cfg.n_fft // 2 + 1, dtype=torch.complex64)
    frames = buffer[:, offset:offset + win]
    out = np.empty((n_frames, cfg.n_mfcc), dtype=np.float32)
    chunks = range(0, n_frames, cfg.chunk_frames)
    with torch.no_grad():
        for start in tqdm(chunks, desc="MFCC", unit="chunk", disable=not progress):
            idx = centres[start:start + cfg.chunk_frames]
            first, stop = int(idx[0]) - left, int(idx[-1]) - left + win  # this chunk's span, in signal samples
            if first >= 0 and stop <= signal.n:
                span = torch.from_numpy(signal.get(first, stop))
            else:  # a chunk at an end of the signal: gather its reflected samples once
                where = _reflect(np.arange(first, stop), signal.n)
                lo = int(where.min())
                span = torch.from_numpy(signal.get(lo, int(where.max()) + 1)[where - lo])
            for j, c in enumerate(idx - idx[0]):
                frames[j] = span[c:c + win]
            frames[:len(idx)] *= window
            spec = torch.fft.rfft(buffer[:len(idx)], out=spectrum[:len(idx)])
            # |X|^2 @ filters as (re^2, im^2 interleaved) @ (each filter row twice): one pass, no square root
            squares = torch.view_as_real(spec).square_().reshape(len(idx), -1)
            out[start:start + len(idx)] = (torch.log(squares @ mel_filters2 + 1e-6) @ dct).numpy()
    return out


# --------------------------------------------------------------------------------------------------- images


def read_images(source: Path, fps: float, cfg: FeatureConfig, progress: bool = False,
                into: Path | None = None) -> tuple[np.ndarray, tuple[int, int]]:
    """Centre crops of every frame, and the frames' (width, height).

    ``into`` (a .npy path): the crops stream to disk and come back memory-mapped, so that hours of frames never sit
    in memory (what the cache does). Otherwise they go straight into one array sized by the expected frame count
    (grown by half when a container undercounts), not into a list stacked at the end (twice the memory).
    """
    if into is not None:
        return _stream_images(source, fps, cfg, progress, Path(into))
    total = estimate_frame_count(source)
    # a container's count can be far off (some report duration x fps): trust it only up to ~1 h of frames
    capacity = total if total and total <= 120_000 else 1024
    crops = np.empty((capacity, cfg.image_size, cfg.image_size, 3), dtype=np.uint8)
    n, size = 0, None
    for frame in tqdm(iter_frames(source, fps, bgr=True), total=total, desc=f"frames {source.parent.name}",
                      unit="fr", disable=not progress):
        size = size or (frame.shape[1], frame.shape[0])
        if n == len(crops):  # more frames than expected: grow by half
            grown = np.empty((len(crops) + len(crops) // 2 + 1,) + crops.shape[1:], dtype=np.uint8)
            grown[:n] = crops
            crops = grown
        crops[n] = crop_resize(frame, cfg.crop_size, cfg.image_size, source, from_bgr=True)
        n += 1
    return crops[:n], size


def _stream_images(source: Path, fps: float, cfg: FeatureConfig, progress: bool, into: Path):
    # crops appended to a raw file as they come (the count is known only at the end), then copied behind a .npy
    # header: memory stays at one frame and one copy block whatever the recording's length
    raw = into.with_suffix(".raw")
    n, size = 0, None
    total = estimate_frame_count(source)
    with raw.open("wb") as f:
        for frame in tqdm(iter_frames(source, fps, bgr=True), total=total, desc=f"frames {source.parent.name}",
                          unit="fr", disable=not progress):
            size = size or (frame.shape[1], frame.shape[0])
            f.write(crop_resize(frame, cfg.crop_size, cfg.image_size, source, from_bgr=True).tobytes())
            n += 1
    shape = (n, cfg.image_size, cfg.image_size, 3)
    with into.open("wb") as out, raw.open("rb") as body:  # plain file copies: no mapped pages resident
        np.lib.format.write_array_header_1_0(out, {"descr": np.lib.format.dtype_to_descr(np.dtype(np.uint8)),
                                                   "fortran_order": False, "shape": shape})
        shutil.copyfileobj(body, out, 1 << 24)
    raw.unlink()
    return np.load(into, mmap_mode="r"), size


@dataclass
class SplitFeatures:
    """One split's per-frame features; row i of every array belongs to video frame i."""

    mfcc: np.ndarray  # (N, n_mfcc) float32
    images: np.ndarray  # (N, S, S, 3) uint8, RGB
    labels: np.ndarray | None  # (N,) int64 class indices, None when the split has no labels.csv
    frame_size: tuple[int, int] | None = None  # (width, height) of the source frames
    recording_ids: np.ndarray | None = None  # (N,) int64: which recording (drive) each frame comes from
    recordings: tuple[str, ...] = ()  # the recordings' folder names, by id

    @property
    def n_frames(self) -> int:
        return len(self.mfcc)


class FrameStack:
    """The frames of several recordings as one read-only array (N, S, S, 3): an int, a slice or an int array reads
    from each recording's (memory-mapped) array; nothing is copied up front, so hours of drives stay on disk."""

    def __init__(self, parts: list):
        self.parts = parts
        self.offsets = np.cumsum([0] + [len(p) for p in parts])
        self.shape = (int(self.offsets[-1]),) + tuple(parts[0].shape[1:])
        self.dtype = parts[0].dtype
        self.ndim = len(self.shape)

    def __len__(self) -> int:
        return self.shape[0]

    def __getitem__(self, key):
        if isinstance(key, (int, np.integer)):
            i = int(key) + (len(self) if key < 0 else 0)
            if not 0 <= i < len(self):
                raise IndexError(f"frame {key} out of range for {len(self)} frames")
            r = int(np.searchsorted(self.offsets, i, side="right")) - 1
            return self.parts[r][i - self.offsets[r]]
        if isinstance(key, slice):
            index = np.arange(*key.indices(len(self)))
        else:
            index = np.asarray(key)
            if index.dtype == bool:  # a mask over the frames
                if index.shape != (len(self),):
                    raise IndexError(f"a boolean mask over {len(self)} frames has shape {index.shape}")
                index = np.flatnonzero(index)
            if index.ndim != 1 or (index.size and not np.issubdtype(index.dtype, np.integer)):
                raise IndexError(f"FrameStack takes an int, a slice, a 1-D int array or a mask, got {key!r:.80}")
            index = np.where(index < 0, index + len(self), index.astype(np.int64))
            if index.size and (index.min() < 0 or index.max() >= len(self)):
                raise IndexError(f"frame index out of range for {len(self)} frames")
        out = np.empty((len(index),) + self.shape[1:], dtype=self.dtype)
        which = np.searchsorted(self.offsets, index, side="right") - 1
        for r in np.unique(which):
            mask = which == r
            out[mask] = self.parts[r][index[mask] - self.offsets[r]]
        return out

    def __array__(self, dtype=None, copy=None):
        out = np.concatenate([np.asarray(p) for p in self.parts])
        return out if dtype is None else out.astype(dtype)


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _hash_files(paths: Iterable[Path]) -> list[list]:
    """[name, size, sha256] of each input file (the cache key)."""
    return [[path.name, path.stat().st_size, _sha256(path)] for path in paths]


def cache_key(scene: SceneInfo, recording: Path, cfg: FeatureConfig) -> str:
    """Hash of one recording's video and audio files, the frame rate and every feature parameter."""
    source = video_source(recording)
    files = frame_files(source) if source.is_dir() else [source]
    payload = {
        "version": FEATURE_VERSION,
        "fps": scene.fps,
        "config": {k: v for k, v in asdict(cfg).items() if k != "chunk_frames"},
        "video": _hash_files(files),
        "audio": _hash_files([audio_path(recording)]),
    }
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


def extract_recording(scene: SceneInfo, recording: Path, cfg: FeatureConfig, progress: bool = False,
                      images_into: Path | None = None) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
    """Decode and validate one recording (a split, or one drive of it): (mfcc, images, frame size).

    ``images_into``: stream the crops into that .npy (memory-mapped result); otherwise they are held in memory.
    """
    source = video_source(recording)
    wav = audio_path(recording)
    audio = open_audio(wav)  # cheap checks first: a bad audio file fails before the video is decoded
    rate = audio.rate
    check_audio_rate(wav, rate, cfg)
    images, frame_size = read_images(source, scene.fps, cfg, progress, into=images_into)
    check_audio_covers_video(wav, audio.n_samples, rate, len(images), scene.fps, cfg.audio_tolerance_s)
    extra_s = audio.n_samples / rate - len(images) / scene.fps
    if extra_s > 1.0:
        log.warning("%s: the audio runs %.2f s past the last video frame; only its start is used "
                    "(sample 0 is taken as the time of frame 0)", wav, extra_s)
    mfcc = mfcc_per_frame(audio, rate, len(images), scene.fps, cfg, progress)
    return mfcc, images, frame_size


def _slug(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_-]+", "_", name).strip("_")[:40]


def cache_entry(scene: SceneInfo, recording: Path, cfg: FeatureConfig, cache_dir: str | Path) -> Path:
    """The cache directory of one recording's features: safe slugs of the scene's and the recording's names plus
    its content hash, always directly inside ``cache_dir`` whatever scene.yaml or a folder name says (every input
    file is read once here; call it once per run and keep the path)."""
    where = "-".join(_slug(part) for part in recording.relative_to(scene.root).parts)
    return Path(cache_dir) / f"{_slug(scene.name) or 'scene'}-{where}-{cache_key(scene, recording, cfg)[:20]}"


CACHED_ARRAYS = ("mfcc", "images")


def _array_record(path: Path) -> dict:
    array = np.load(path, mmap_mode="r")
    return {"shape": list(array.shape), "dtype": str(array.dtype), "bytes": path.stat().st_size,
            "sha256": _sha256(path)}


class CacheReadError(OSError):
    """Reading a cache entry failed for a reason that says nothing about its content (I/O error, too many open
    files, a stale NFS handle): the entry is left alone."""


def verify_entry(entry: Path) -> str | None:
    """None when every array of a cache entry has the shape, dtype, size and digest its meta.json recorded;
    otherwise what is wrong with its content. Raises CacheReadError when it cannot be read at all."""
    try:
        meta = json.loads((entry / "meta.json").read_text())
        records = meta["arrays"]
    except (ValueError, KeyError, TypeError):
        return "meta.json is unreadable or has no array digests (written by an older terrain?)"
    except FileNotFoundError:
        return "meta.json is missing"
    except OSError as err:
        raise CacheReadError(f"{entry / 'meta.json'}: {err}") from err
    for name in CACHED_ARRAYS:
        path = entry / f"{name}.npy"
        try:
            found = _array_record(path)
        except FileNotFoundError:
            return f"{path.name} is missing"
        except ValueError as err:  # numpy: a header or length that does not fit the file
            return f"{path.name} is unreadable ({err})"
        except OSError as err:
            raise CacheReadError(f"{path}: {err}") from err
        expected = records.get(name) if isinstance(records, dict) else None
        if found != expected:
            what = [k for k in ("shape", "dtype", "bytes", "sha256") if not expected or found[k] != expected.get(k)]
            return f"{path.name} differs from what was written ({', '.join(what)})"
        if found["shape"][0] != meta.get("n_frames"):
            return f"{path.name} has {found['shape'][0]} rows for {meta.get('n_frames')} frames"
    return None


def writable(directory: Path) -> bool:
    try:
        directory.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=directory):
            return True
    except OSError:
        return False


def ensure_cached(scene: SceneInfo, recording: Path, cfg: FeatureConfig, entry: Path, progress: bool = False) -> bool:
    """Make ``entry`` hold the recording's verified features; False when the cache cannot be written (read-only
    directory: the caller extracts in memory).

    An existing entry is verified against the digests in its meta.json; a damaged one (zeroed, truncated,
    replaced) is discarded with a warning and extracted again. Writing is atomic: a killed run leaves only a
    hidden temporary folder, removed by the next run once its writer is gone.
    """
    if entry.exists():
        try:
            problem = verify_entry(entry)
        except CacheReadError as err:
            log.warning("cannot read cache entry (%s); extracting %s in memory, the entry is left as it is",
                        err, _name(scene, recording))
            return False
        if problem is None:
            log.info("reusing cached features %s", entry)
            return True
        log.warning("%s: %s; discarding this cache entry and extracting again", entry, problem)
        if not discard_directory(entry):  # renamed away first: a run reading it keeps its open files
            log.warning("%s: cannot remove the damaged entry; extracting in memory", entry)
            return False
    if not writable(entry.parent):
        log.warning("%s: the cache directory is not writable; extracting %s in memory (nothing is cached: "
                    "set paths.cache_dir to a writable folder to reuse features)", entry.parent, _name(scene, recording))
        return False
    for stale in remove_stale_temporaries(entry.parent):
        log.info("removed %s, left unfinished by a killed run", stale)
    with atomic_directory(entry) as tmp:  # a failure or a kill here leaves only the hidden temporary folder
        mfcc, images, frame_size = extract_recording(scene, recording, cfg, progress, images_into=tmp / "images.npy")
        del images  # memory-mapped from tmp: released before the folder is renamed
        np.save(tmp / "mfcc.npy", mfcc)
        arrays = {name: _array_record(tmp / f"{name}.npy") for name in CACHED_ARRAYS}
        (tmp / "meta.json").write_text(json.dumps({"n_frames": len(mfcc), "config": asdict(cfg), "arrays": arrays,
                                                  "frame_size": list(frame_size)}))
    log.info("cached features of %s in %s", _name(scene, recording), entry)
    return True


def _name(scene: SceneInfo, recording: Path) -> str:
    return "/".join((scene.name,) + recording.relative_to(scene.root).parts)


def read_recording(scene: SceneInfo, recording: Path, mfcc: np.ndarray, images: np.ndarray,
                   frame_size: tuple[int, int] | None) -> SplitFeatures:
    """One recording's features plus its labels.csv, when it has one."""
    labels_file = recording / "labels.csv"
    labels = read_labels(labels_file, scene.classes, len(mfcc)) if labels_file.exists() else None
    return SplitFeatures(mfcc=mfcc, images=images, labels=labels,
                         frame_size=None if frame_size is None else tuple(frame_size),
                         recording_ids=np.zeros(len(mfcc), dtype=np.int64), recordings=(recording.name,))


def read_cached(scene: SceneInfo, recording: Path, entry: Path) -> SplitFeatures:
    """A cache entry's features (images memory-mapped)."""
    meta = json.loads((entry / "meta.json").read_text())
    return read_recording(scene, recording, np.load(entry / "mfcc.npy"),
                          np.load(entry / "images.npy", mmap_mode="r"), meta.get("frame_size"))


def join_recordings(split_dir: Path, parts: list[SplitFeatures]) -> SplitFeatures:
    """The drives of one split as one split: frames in drive order, ``recording_ids`` telling them apart."""
    if len(parts) == 1:
        return parts[0]
    sizes = {p.frame_size for p in parts}
    if len(sizes) > 1:  # a fixed-pixel crop would cover another part of the view in some drives
        raise SceneFormatError(f"{split_dir}: its drives have frames of different sizes "
                               f"({', '.join(f'{p.recordings[0]} {p.frame_size[0]}x{p.frame_size[1]}' for p in parts)}); "
                               "record every drive of a scene with the same camera settings")
    labelled = [p.labels is not None for p in parts]
    if any(labelled) and not all(labelled):
        missing = [p.recordings[0] for p in parts if p.labels is None]
        raise SceneFormatError(f"{split_dir}: drives {missing} have no labels.csv while the others have one; "
                               "label every drive of a split or none")
    return SplitFeatures(
        mfcc=np.concatenate([p.mfcc for p in parts]), images=FrameStack([p.images for p in parts]),
        labels=np.concatenate([p.labels for p in parts]) if all(labelled) else None, frame_size=parts[0].frame_size,
        recording_ids=np.concatenate([np.full(p.n_frames, i, dtype=np.int64) for i, p in enumerate(parts)]),
        recordings=tuple(p.recordings[0] for p in parts))


def recording_features(scene: SceneInfo, recording: Path, cfg: FeatureConfig, cache_dir: str | Path | None,
                       progress: bool = False) -> SplitFeatures:
    """One recording's features, from the cache when its files and the parameters are unchanged
    (``cache_dir=None``, or a cache that cannot be written: extracted in memory)."""
    if cache_dir is not None:
        entry = cache_entry(scene, recording, cfg, cache_dir)
        if ensure_cached(scene, recording, cfg, entry, progress):
            return read_cached(scene, recording, entry)
    return read_recording(scene, recording, *extract_recording(scene, recording, cfg, progress))


def check_one_audio_rate(scene: SceneInfo, cfg: FeatureConfig, splits: Iterable[str] = ("train", "test")) -> None:
    """With ``sample_rate=None`` every recording is analysed at its own rate, so its mel filters span its own band:
    recordings of one scene at different rates would give MFCCs that mean different things, standardised and
    clustered together. Refused, naming each file's rate (an unreadable file is left to its own check)."""
    if cfg.sample_rate is not None:
        return
    rates = {}
    for split in splits:
        for recording in split_recordings(scene, split):
            path = audio_path(recording)
            try:
                rates[path] = soundfile.info(str(path)).samplerate
            except (RuntimeError, soundfile.LibsndfileError):
                continue
    if len(set(rates.values())) > 1:
        listed = ", ".join(f"{p.relative_to(scene.root)} {r} Hz" for p, r in rates.items())
        raise SceneFormatError(f"{scene.root}: with data.features.sample_rate=null each recording is analysed at its "
                               f"own rate, but they differ ({listed}); their MFCCs would cover different bands. "
                               "Resample them to one rate, or set data.features.sample_rate")


def load_split_features(scene: SceneInfo, split: str, cfg: FeatureConfig, cache_dir: str | Path | None,
                        progress: bool = False) -> SplitFeatures:
    """Features of one split: its recording, or its drives joined in name order (docs/DATASET.md)."""
    check_one_audio_rate(scene, cfg, (split,))
    return join_recordings(scene.split_dir(split), [recording_features(scene, r, cfg, cache_dir, progress)
                                                    for r in split_recordings(scene, split)])
