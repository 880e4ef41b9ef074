"""Audio features at the paper's parameters: ours against what a user would otherwise run, in one process.

    .venv/bin/pip install -e '.[bench]'        # python_speech_features, librosa
    .venv/bin/python bench/mfcc_speed.py [--seconds 60] [--repeats 3]

60 s of 22,050 Hz noise with a slow envelope, 30 frames/s, 26 MFCCs, 2.8 s window, FFT 2^16 (psf's
``mfcc(signal, 22050, winlen=2.8, winstep=1/30, numcep=26, nfft=65536)``). Peers, each timed on the same signal:

* python_speech_features — the API the paper's wording follows (rectangular window, its own framing);
* librosa ``feature.mfcc`` (centred stft frames, hop 735 samples);
* torchaudio's MFCC transform on the frames of the previous implementation (every frame gathered by an index
  tensor, one transform call per chunk): the reference our values are checked against;
* ours: ``terrain.datamodules.features.mfcc_per_frame`` (frames centred on the video clock).

Prints frames/s (median of ``--repeats``), the ratio to python_speech_features, and the largest difference of our
MFCCs from the torchaudio reference. Peers compute slightly different things (windows, framing); the ratio
compares the work a user waits for, not identical outputs.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import numpy as np
import torch
import torchaudio

from terrain.datamodules.features import FeatureConfig, mfcc_per_frame

RATE, FPS = 22050, 30.0


def torchaudio_reference(signal: np.ndarray, n_frames: int, cfg: FeatureConfig) -> np.ndarray:
    """One MFCC per frame, each window centred on the frame's time, by torchaudio's MFCC transform."""
    x = torchaudio.functional.preemphasis(torch.from_numpy(signal)[None], coeff=cfg.preemphasis)[0]
    win = int(round(cfg.window_s * RATE))
    centres = np.round(np.arange(n_frames) * RATE / FPS).astype(np.int64)
    left = win // 2
    right = max(win - left, int(centres[-1]) + (win - left) - (len(x) - 1))
    padded = torch.from_numpy(np.pad(x.numpy(), (left, right), mode="reflect"))
    transform = torchaudio.transforms.MFCC(
        sample_rate=RATE, n_mfcc=cfg.n_mfcc, dct_type=2, norm="ortho", log_mels=True,
        melkwargs=dict(n_fft=cfg.n_fft, win_length=win, hop_length=cfg.n_fft, center=False, n_mels=cfg.n_mels,
                       window_fn=torch.hann_window, power=2.0, mel_scale="htk"))
    offset, taps = (cfg.n_fft - win) // 2, torch.arange(win)
    out = np.empty((n_frames, cfg.n_mfcc), np.float32)
    with torch.no_grad():
        for start in range(0, n_frames, cfg.chunk_frames):
            idx = torch.from_numpy(centres[start:start + cfg.chunk_frames])
            frames = torch.zeros(len(idx), cfg.n_fft)
            frames[:, offset:offset + win] = padded[idx[:, None] + taps[None, :]]
            out[start:start + len(idx)] = transform(frames)[..., 0].numpy()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    import librosa
    import python_speech_features as psf

    rng = np.random.default_rng(0)
    n = int(args.seconds * RATE)
    signal = (0.1 * rng.standard_normal(n) * (1 + np.sin(np.arange(n) / RATE))).astype(np.float32)
    n_frames = int(args.seconds * FPS)
    cfg = FeatureConfig()
    win = int(round(cfg.window_s * RATE))
    peers = {
        "python_speech_features": lambda: psf.mfcc(signal, RATE, winlen=2.8, winstep=1 / FPS, numcep=26, nfilt=26,
                                                   nfft=65536),
        "librosa": lambda: librosa.feature.mfcc(y=signal, sr=RATE, n_mfcc=26, n_fft=65536, win_length=win,
                                                hop_length=int(round(RATE / FPS)), n_mels=26, htk=True),
        "torchaudio (previous implementation)": lambda: torchaudio_reference(signal, n_frames, cfg),
        "ours (mfcc_per_frame)": lambda: mfcc_per_frame(signal, RATE, n_frames, FPS, cfg),
    }
    times = {name: [] for name in peers}
    for _ in range(args.repeats):  # interleaved, so that a slow moment of the machine hits every peer
        for name, fn in peers.items():
            start = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - start)
    reference = torchaudio_reference(signal, n_frames, cfg)
    diff = np.abs(mfcc_per_frame(signal, RATE, n_frames, FPS, cfg) - reference)
    print(f"{platform.processor() or platform.machine()}, torch {torch.__version__}, {torch.get_num_threads()} threads, "
          f"{args.seconds:g} s of audio = {n_frames} frames, median of {args.repeats}\n")
    print("| implementation | frames/s | × python_speech_features |\n|---|---|---|")
    base = n_frames / statistics.median(times["python_speech_features"])
    for name, ts in times.items():
        rate = n_frames / statistics.median(ts)
        print(f"| {name} | {rate:,.0f} | {rate / base:.1f} |")
    print(f"\nlargest |ours - torchaudio reference|: {diff.max():.2e} (|values| up to {np.abs(reference).max():.1f})")


if __name__ == "__main__":
    main()
