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
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Iterable

import numpy as np
import torch
import torchaudio
from tqdm.auto import tqdm

from terrain.datamodules.preprocessing import crop_resize
from terrain.datamodules.scene import (
    SceneFormatError,
    SceneInfo,
    audio_path,
    check_audio_covers_video,
    iter_frames,
    read_audio,
    read_labels,
    video_source,
)
from terrain.io import atomic_directory
from terrain.log import RankedLogger

log = RankedLogger(__name__)

# Bump when the feature code changes meaning: it is part of every cache key.
FEATURE_VERSION = 1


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


# ---------------------------------------------------------------------------------------------------- audio


def mfcc_per_frame(audio: np.ndarray, rate: int, n_frames: int, fps: float, cfg: FeatureConfig = FeatureConfig(),
                   progress: bool = False) -> np.ndarray:
    """Exactly one MFCC vector per video frame: (n_frames, n_mfcc) float32.

    ``audio`` is (samples,) or (samples, channels); channels are averaged to mono.
    """
    signal = torch.as_tensor(np.asarray(audio, dtype=np.float32))
    if signal.ndim == 2:
        signal = signal.mean(dim=1)
    sr = rate
    if cfg.sample_rate is not None and cfg.sample_rate != rate:
        signal = torchaudio.functional.resample(signal, orig_freq=rate, new_freq=cfg.sample_rate)
        sr = cfg.sample_rate
    if cfg.preemphasis:
        signal = torchaudio.functional.preemphasis(signal[None], coeff=cfg.preemphasis)[0]
    win = int(round(cfg.window_s * sr))
    if win > cfg.n_fft:
        raise ValueError(
            f"a {cfg.window_s} s window at {sr} Hz is {win} samples, more than n_fft={cfg.n_fft}; "
            "lower the feature sample_rate (default 22050) or raise n_fft"
        )
    if win < 2:
        raise ValueError(f"a {cfg.window_s} s window at {sr} Hz is under two samples")
    centres = np.round(np.arange(n_frames) * sr / fps).astype(np.int64)
    left = win // 2
    right = max(win - left, int(centres[-1]) + (win - left) - (signal.numel() - 1))
    padded = torch.from_numpy(np.pad(signal.numpy(), (left, right), mode="reflect"))
    transform = torchaudio.transforms.MFCC(
        sample_rate=sr,
        n_mfcc=cfg.n_mfcc,
        dct_type=2,
        norm="ortho",
        log_mels=True,
        melkwargs=dict(n_fft=cfg.n_fft, win_length=win, hop_length=cfg.n_fft, center=False, n_mels=cfg.n_mels,
                       f_min=cfg.f_min, f_max=cfg.f_max, window_fn=torch.hann_window, power=2.0, mel_scale="htk"),
    )
    # torch.stft centres a window shorter than n_fft inside the frame: put the samples where the window is.
    offset = (cfg.n_fft - win) // 2
    taps = torch.arange(win)
    out = np.empty((n_frames, cfg.n_mfcc), dtype=np.float32)
    chunks = range(0, n_frames, cfg.chunk_frames)
    with torch.no_grad():
        for start in tqdm(chunks, desc="MFCC", unit="chunk", disable=not progress, leave=False):
            idx = torch.from_numpy(centres[start:start + cfg.chunk_frames])
            frames = torch.zeros(len(idx), cfg.n_fft)
            frames[:, offset:offset + win] = padded[idx[:, None] + taps[None, :]]  # padded index c+left-left
            out[start:start + len(idx)] = transform(frames)[..., 0].numpy()
    return out


# --------------------------------------------------------------------------------------------------- images


def read_images(source: Path, fps: float, cfg: FeatureConfig, progress: bool = False) -> np.ndarray:
    frames = [crop_resize(f, cfg.crop_size, cfg.image_size, source) for f in
              tqdm(iter_frames(source, fps), desc=f"frames {source.parent.name}", unit="fr", disable=not progress,
                   leave=False)]
    return np.stack(frames)


# ---------------------------------------------------------------------------------------------------- cache


@dataclass
class SplitFeatures:
    """One split's per-frame features; row i of every array belongs to video frame i."""

    mfcc: np.ndarray  # (N, n_mfcc) float32
    images: np.ndarray  # (N, S, S, 3) uint8, RGB
    labels: np.ndarray | None  # (N,) int64 class indices, None when the split has no labels.csv

    @property
    def n_frames(self) -> int:
        return len(self.mfcc)


def _hash_files(paths: Iterable[Path]) -> list[list]:
    out = []
    for path in paths:
        digest = hashlib.sha256()
        with path.open("rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                digest.update(block)
        out.append([path.name, path.stat().st_size, digest.hexdigest()])
    return out


def cache_key(scene: SceneInfo, split: str, cfg: FeatureConfig) -> str:
    split_dir = existing_split_dir(scene, split)
    source = video_source(split_dir)
    files = sorted(source.iterdir()) if source.is_dir() else [source]
    payload = {
        "version": FEATURE_VERSION,
        "fps": scene.fps,
        "config": {k: v for k, v in asdict(cfg).items() if k != "chunk_frames"},
        "video": _hash_files(files),
        "audio": _hash_files([audio_path(split_dir)]),
    }
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


def existing_split_dir(scene: SceneInfo, split: str) -> Path:
    split_dir = scene.split_dir(split)
    if not split_dir.is_dir():
        raise SceneFormatError(f"{split_dir}: split directory missing (expected {scene.root}/{{train,test}}/)")
    return split_dir


def extract_split(scene: SceneInfo, split: str, cfg: FeatureConfig, progress: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Decode and validate one split: (mfcc, images). No caching."""
    split_dir = existing_split_dir(scene, split)
    source = video_source(split_dir)
    wav = audio_path(split_dir)
    audio, rate = read_audio(wav)  # cheap checks first: a bad audio file fails before the video is decoded
    images = read_images(source, scene.fps, cfg, progress)
    check_audio_covers_video(wav, audio.shape[0], rate, len(images), scene.fps, cfg.audio_tolerance_s)
    extra_s = audio.shape[0] / rate - len(images) / scene.fps
    if extra_s > 1.0:
        log.warning("%s: the audio runs %.2f s past the last video frame; only its start is used "
                    "(sample 0 is taken as the time of frame 0)", wav, extra_s)
    mfcc = mfcc_per_frame(audio, rate, len(images), scene.fps, cfg, progress)
    return mfcc, images


def cache_entry(scene: SceneInfo, split: str, cfg: FeatureConfig, cache_dir: str | Path) -> Path:
    """The cache directory of one split's features: named by the split's content hash (every input file is read
    once here; call it once per run and keep the path)."""
    return Path(cache_dir) / f"{scene.name}-{split}-{cache_key(scene, split, cfg)[:20]}"


def ensure_cached(scene: SceneInfo, split: str, cfg: FeatureConfig, entry: Path, progress: bool = False) -> None:
    """Extract one split into ``entry`` unless it is there (written atomically: a killed run leaves nothing)."""
    if (entry / "meta.json").is_file():
        log.info("reusing cached features %s", entry)
        return
    mfcc, images = extract_split(scene, split, cfg, progress)
    with atomic_directory(entry) as tmp:
        np.save(tmp / "mfcc.npy", mfcc)
        np.save(tmp / "images.npy", images)
        (tmp / "meta.json").write_text(json.dumps({"n_frames": len(mfcc), "config": asdict(cfg)}))
    log.info("cached features of %s/%s in %s", scene.name, split, entry)


def read_split(scene: SceneInfo, split: str, mfcc: np.ndarray, images: np.ndarray) -> SplitFeatures:
    """Features plus the split's labels.csv, when it has one."""
    labels_file = scene.split_dir(split) / "labels.csv"
    labels = read_labels(labels_file, scene.classes, len(mfcc)) if labels_file.exists() else None
    return SplitFeatures(mfcc=mfcc, images=images, labels=labels)


def read_cached(scene: SceneInfo, split: str, entry: Path) -> SplitFeatures:
    """A cache entry's features (images memory-mapped)."""
    return read_split(scene, split, np.load(entry / "mfcc.npy"), np.load(entry / "images.npy", mmap_mode="r"))


def load_split_features(scene: SceneInfo, split: str, cfg: FeatureConfig, cache_dir: str | Path | None,
                        progress: bool = False) -> SplitFeatures:
    """Features of one split, from the cache when the inputs and parameters are unchanged (``cache_dir=None``:
    extracted in memory)."""
    if cache_dir is None:
        return read_split(scene, split, *extract_split(scene, split, cfg, progress))
    entry = cache_entry(scene, split, cfg, cache_dir)
    ensure_cached(scene, split, cfg, entry, progress)
    return read_cached(scene, split, entry)
