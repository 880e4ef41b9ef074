"""Per-frame MFCCs: count, alignment, content; the feature cache."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import torchaudio

from helpers import make_recorded_split
from terrain.datamodules import features as F
from terrain.datamodules.features import FeatureConfig, load_split_features, mfcc_per_frame
from terrain.datamodules.scene import read_scene_info


def log_mel(mfcc: np.ndarray) -> np.ndarray:
    """Invert the orthonormal DCT (26 cepstra from 26 mel bands: a square, orthonormal matrix)."""
    dct = torchaudio.functional.create_dct(26, 26, norm="ortho").numpy()  # (n_mels, n_mfcc)
    return mfcc @ np.linalg.inv(dct)


def band_centres(sr: int, n_mels: int = 26) -> np.ndarray:
    fb = torchaudio.functional.melscale_fbanks(65536 // 2 + 1, 0.0, sr / 2, n_mels, sr, mel_scale="htk")
    freqs = np.linspace(0, sr / 2, 65536 // 2 + 1)
    return freqs[fb.numpy().argmax(axis=0)]


def tone(freq: float, seconds: float, sr: int) -> np.ndarray:
    t = np.arange(int(seconds * sr)) / sr
    return (0.3 * np.sin(2 * np.pi * freq * t)).astype(np.float32)


@pytest.mark.parametrize("rate, channels, feature_rate", [(22050, 1, 22050), (44100, 2, 22050), (200, 1, None)],
                         ids=["22k_mono", "44k_stereo", "200Hz_rate_kept"])
def test_one_vector_per_frame(rate, channels, feature_rate):
    rng = np.random.default_rng(0)
    n_frames = 95  # not a multiple of anything convenient
    audio = rng.standard_normal((int(n_frames / 30 * rate), channels)).astype(np.float32)
    out = mfcc_per_frame(audio, rate, n_frames, 30.0, FeatureConfig(sample_rate=feature_rate))
    assert out.shape == (n_frames, 26) and out.dtype == np.float32 and np.isfinite(out).all()


@pytest.mark.parametrize("freq", [300.0, 1000.0, 4000.0])
def test_pure_tone_lands_in_its_mel_band(freq):
    sr = 22050
    out = mfcc_per_frame(tone(freq, 4.0, sr), sr, 120, 30.0, FeatureConfig(preemphasis=0.0))
    band = log_mel(out[60]).argmax()
    assert band == np.abs(band_centres(sr) - freq).argmin()


def test_stereo_is_mixed_to_mono_and_resampled():
    sr = 44100
    left, right = tone(1000.0, 4.0, sr), tone(1000.0, 4.0, sr)
    stereo = np.stack([left, right], axis=1)
    mono22 = torchaudio.functional.resample(torch.from_numpy(left), sr, 22050).numpy()
    a = mfcc_per_frame(stereo, sr, 100, 30.0)
    b = mfcc_per_frame(mono22, 22050, 100, 30.0)
    np.testing.assert_allclose(a, b, atol=1e-3)


def test_windows_are_centred_on_frame_times():
    """A tone switch at t = 5 s: frames whose 2.8 s window lies wholly on one side see only that tone."""
    sr, fps = 22050, 30.0
    audio = np.concatenate([tone(500.0, 5.0, sr), tone(3000.0, 5.0, sr)])
    out = mfcc_per_frame(audio, sr, 300, fps, FeatureConfig(preemphasis=0.0))
    centres = band_centres(sr)
    low, high = np.abs(centres - 500).argmin(), np.abs(centres - 3000).argmin()
    mel = log_mel(out)
    half = 1.4 * fps  # half window in frames
    before = np.arange(300) < 150 - half - 1
    after = np.arange(300) > 150 + half + 1
    assert (mel[before, low] > mel[before, high] + 5).all()
    assert (mel[after, high] > mel[after, low] + 5).all()
    # the frame exactly at the switch sees both tones about equally (centred window, not a leading one)
    assert abs(mel[150, low] - mel[150, high]) < 2.0


def test_200hz_channel_keeps_its_rate():
    sr = 200
    out = mfcc_per_frame(tone(20.0, 4.0, sr), sr, 120, 30.0, FeatureConfig(sample_rate=None, preemphasis=0.0))
    assert log_mel(out[60]).argmax() == np.abs(band_centres(sr) - 20.0).argmin()


def test_window_larger_than_fft_is_refused():
    with pytest.raises(ValueError, match=r"a 2.8 s window at 44100 Hz is 123480 samples, more than n_fft=65536"):
        mfcc_per_frame(np.ones(44100 * 3, np.float32), 44100, 10, 30.0, FeatureConfig(sample_rate=None))


def test_cache_is_reused_and_keyed_by_content_and_parameters(tmp_path, monkeypatch):
    root = make_recorded_split(tmp_path / "s", n_frames=40)
    scene = read_scene_info(root)
    cache = tmp_path / "cache"
    cfg = FeatureConfig(crop_size=None)
    first = load_split_features(scene, "train", cfg, cache)
    assert len(list(cache.iterdir())) == 1

    def boom(*args, **kwargs):
        raise AssertionError("features were recomputed although inputs did not change")

    monkeypatch.setattr(F, "extract_recording", boom)
    again = load_split_features(scene, "train", cfg, cache)
    np.testing.assert_array_equal(first.mfcc, again.mfcc)
    np.testing.assert_array_equal(first.images, again.images)
    monkeypatch.undo()
    # a new parameter and new audio content each get their own entry
    load_split_features(scene, "train", FeatureConfig(crop_size=None, n_mfcc=20), cache)
    assert len(list(cache.iterdir())) == 2
    import soundfile as sf

    wav = root / "train" / "audio.wav"
    data, sr = sf.read(str(wav))
    sf.write(str(wav), data * 0.5, sr, subtype="PCM_16")
    load_split_features(scene, "train", cfg, cache)
    assert len(list(cache.iterdir())) == 3


@pytest.mark.parametrize("rate, feature_rate", [(22050, 22050), (300, None)], ids=["22k", "300Hz_rate_kept"])
def test_values_are_torchaudios_mfcc_of_each_centred_window(rate, feature_rate):
    """The hand-written pipeline (one rfft per frame, |X|^2 as re^2 + im^2) gives what torchaudio's MFCC transform
    gives for the same n_fft-long frame: a wrong window centre, power, filter bank or DCT would not."""
    cfg = FeatureConfig(sample_rate=feature_rate)
    audio = (0.1 * np.random.default_rng(0).standard_normal(rate * 4)).astype(np.float32)
    out = mfcc_per_frame(audio, rate, 60, 30.0, cfg)
    signal = torchaudio.functional.preemphasis(torch.from_numpy(audio)[None], coeff=cfg.preemphasis)[0].numpy()
    win = int(round(cfg.window_s * rate))
    padded = np.pad(signal, (win // 2, win), mode="reflect")
    transform = torchaudio.transforms.MFCC(
        sample_rate=rate, n_mfcc=26, dct_type=2, norm="ortho", log_mels=True,
        melkwargs=dict(n_fft=cfg.n_fft, win_length=win, hop_length=cfg.n_fft, center=False, n_mels=26,
                       window_fn=torch.hann_window, power=2.0, mel_scale="htk"))
    for i in (0, 17, 59):
        c = int(round(i * rate / 30.0))
        frame = torch.zeros(cfg.n_fft)
        start = (cfg.n_fft - win) // 2
        frame[start:start + win] = torch.from_numpy(padded[c:c + win])
        expected = transform(frame[None])[0, :, 0].numpy()
        np.testing.assert_allclose(out[i], expected, atol=1e-4, rtol=1e-5)


def test_chunks_and_the_reused_buffer_change_nothing():
    """Short last chunk, buffer reused across chunks (stale rows must not leak into the next frames)."""
    audio = (0.1 * np.random.default_rng(1).standard_normal(22050 * 3)).astype(np.float32)
    whole = mfcc_per_frame(audio, 22050, 80, 30.0, FeatureConfig(chunk_frames=80))
    np.testing.assert_array_equal(mfcc_per_frame(audio, 22050, 80, 30.0, FeatureConfig(chunk_frames=7)), whole)
    odd = mfcc_per_frame(audio[:22049 * 3], 22049, 80, 30.0, FeatureConfig(sample_rate=None, chunk_frames=9))
    assert odd.shape == (80, 26) and np.isfinite(odd).all()
