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


@pytest.mark.parametrize("rate, feature_rate, seconds", [(22050, 22050, 4), (300, None, 4), (22050, 22050, 1)],
                         ids=["22k", "300Hz_rate_kept", "shorter_than_a_window"])
def test_values_are_torchaudios_mfcc_of_each_centred_window(rate, feature_rate, seconds):
    """The hand-written pipeline (one rfft per frame, |X|^2 as re^2 + im^2) gives what torchaudio's MFCC transform
    gives for the same n_fft-long frame: a wrong window centre, power, filter bank or DCT would not. A 1 s signal
    under a 2.8 s window is reflected more than once at each end, as np.pad's "reflect" does."""
    cfg = FeatureConfig(sample_rate=feature_rate)
    audio = (0.1 * np.random.default_rng(0).standard_normal(rate * seconds)).astype(np.float32)
    out = mfcc_per_frame(audio, rate, 60 if seconds == 4 else 30, 30.0, cfg)
    signal = torchaudio.functional.preemphasis(torch.from_numpy(audio)[None], coeff=cfg.preemphasis)[0].numpy()
    win = int(round(cfg.window_s * rate))
    padded = np.pad(signal, (win // 2, win), mode="reflect")
    transform = torchaudio.transforms.MFCC(
        sample_rate=rate, n_mfcc=26, dct_type=2, norm="ortho", log_mels=True,
        melkwargs=dict(n_fft=cfg.n_fft, win_length=win, hop_length=cfg.n_fft, center=False, n_mels=26,
                       window_fn=torch.hann_window, power=2.0, mel_scale="htk"))
    for i in (0, 17, len(out) - 1):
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
    # equal up to float32 rounding: the FFT library may pick other kernels for another batch size (AMD EPYC:
    # 1e-5 on values up to 55); a stale row or a misplaced chunk differs by whole units
    np.testing.assert_allclose(mfcc_per_frame(audio, 22050, 80, 30.0, FeatureConfig(chunk_frames=7)), whole,
                               atol=1e-4, rtol=1e-5)
    odd = mfcc_per_frame(audio[:22049 * 3], 22049, 80, 30.0, FeatureConfig(sample_rate=None, chunk_frames=9))
    assert odd.shape == (80, 26) and np.isfinite(odd).all()


@pytest.mark.parametrize("rate, channels, feature_rate", [(44100, 2, 22050), (48000, 1, 22050), (22050, 1, 22050),
                                                          (300, 1, None)],
                         ids=["44k_stereo", "48k", "22k_kept", "300Hz_kept"])
def test_a_file_streamed_in_small_blocks_gives_the_whole_signals_features(tmp_path, monkeypatch, rate, channels,
                                                                          feature_rate):
    """Reading, resampling and pre-emphasising block by block (here 4,096-sample blocks, so every block border,
    resampler margin and the pre-emphasis carry-over is crossed) equals processing the whole recording at once;
    and no read asks for more than a block or one FFT batch's span (a 1-hour file stays in bounded memory)."""
    import soundfile as sf

    from terrain.datamodules.scene import AudioFile, open_audio

    seconds, fps = 6.0, 30.0
    n_frames = int(seconds * fps)
    audio = (0.1 * np.random.default_rng(3).standard_normal((int(seconds * rate), channels))).astype(np.float32)
    wav = tmp_path / "audio.wav"
    sf.write(str(wav), audio, rate, subtype="FLOAT")
    cfg = FeatureConfig(sample_rate=feature_rate, chunk_frames=16)
    # reference: the whole signal resampled and pre-emphasised in one call, then analysed with both steps off
    mono = torch.from_numpy(audio.mean(axis=1))
    sr = feature_rate or rate
    whole = torchaudio.functional.resample(mono, rate, sr) if sr != rate else mono
    whole = torchaudio.functional.preemphasis(whole[None], coeff=cfg.preemphasis)[0].numpy()
    expected = mfcc_per_frame(whole, sr, n_frames, fps, FeatureConfig(sample_rate=None, preemphasis=0.0,
                                                                       chunk_frames=n_frames))
    requests = []
    read = AudioFile.read
    monkeypatch.setattr(AudioFile, "read", lambda self, a, b: requests.append(b - a) or read(self, a, b))
    monkeypatch.setattr(F, "AUDIO_BLOCK", 4096)
    streamed = mfcc_per_frame(open_audio(wav), rate, n_frames, fps, cfg)
    np.testing.assert_allclose(streamed, expected, atol=2e-4, rtol=1e-5)
    chunk_span = (cfg.chunk_frames - 1) * sr / fps + cfg.window_s * sr + 2  # feature samples one FFT batch spans
    bound = max(chunk_span, 4096) * rate / sr + 4000  # + resampler margins, in source samples
    assert max(requests) <= bound
    assert len(requests) > 3 or len(audio) < 4 * bound  # many reads unless the whole file is one block


def test_open_audio_checks_the_file_in_blocks(tmp_path, monkeypatch):
    """The checks see every block: a NaN, or the one non-zero sample, in the last block of many."""
    import soundfile as sf

    from terrain.datamodules import scene as S
    from terrain.datamodules.scene import SceneFormatError, open_audio

    monkeypatch.setattr(S, "AUDIO_BLOCK", 1000)
    silent = np.zeros((22050, 1), np.float32)
    late = silent.copy()
    late[-3] = 0.5
    sf.write(str(tmp_path / "late.wav"), late, 22050, subtype="FLOAT")
    info = open_audio(tmp_path / "late.wav")
    assert (info.rate, info.n_samples, info.channels) == (22050, 22050, 1)
    assert info.read(22040, 22060).tolist()[7] == 0.5 and info.read(22040, 22060)[10:].tolist() == [0.0] * 10
    nan = late.copy()
    nan[-2] = np.nan
    sf.write(str(tmp_path / "nan.wav"), nan, 22050, subtype="FLOAT")
    with pytest.raises(SceneFormatError, match=r"nan.wav: the audio contains NaN or Inf \(1 samples\)"):
        open_audio(tmp_path / "nan.wav")
    sf.write(str(tmp_path / "zeros.wav"), silent, 22050, subtype="FLOAT")
    with pytest.raises(SceneFormatError, match=r"zeros.wav: the audio is all zeros"):
        open_audio(tmp_path / "zeros.wav")


@pytest.mark.parametrize("rate, feature_rate", [(44100, 22050), (48000, 22050), (22050, 22050)])
def test_the_feature_signal_is_the_whole_signal_resampled_and_pre_emphasised(monkeypatch, rate, feature_rate):
    """Block by block (1,000-sample blocks), at starts on and beside the resampler's period, going backwards and
    overlapping: every sample equals the whole signal's (resampled and pre-emphasised in one call), to 1e-6. A
    margin too narrow, a block misaligned by one sample or a pre-emphasis that forgets the previous block would
    not."""
    import math

    monkeypatch.setattr(F, "AUDIO_BLOCK", 1000)
    signal = (0.1 * np.random.default_rng(5).standard_normal(rate * 2)).astype(np.float32)
    whole = torch.from_numpy(signal)
    if feature_rate != rate:
        whole = torchaudio.transforms.Resample(rate, feature_rate, dtype=torch.float32)(whole)
    whole = torchaudio.functional.preemphasis(whole[None], coeff=0.97)[0].numpy()
    streamed = F._FeatureSignal(F._ArrayAudio(signal, rate), feature_rate, 0.97)
    assert streamed.n == len(whole)
    period = feature_rate // math.gcd(rate, feature_rate)
    n = streamed.n
    for lo, hi in [(0, 5), (1, 700), (3 * period - 1, 3 * period + 2500), (3 * period, n), (3 * period + 1, 9000),
                   (17, 18), (n - 3, n), (2000, 2600), (100, 4000)]:
        np.testing.assert_allclose(streamed.get(lo, hi), whole[lo:hi], atol=1e-6, err_msg=f"samples {lo}:{hi}")


def test_open_audio_mixes_and_checks_across_blocks(tmp_path, monkeypatch):
    """The energy and min/max checks add up over blocks: channels that cancel in every block, and a constant value
    spread over many blocks, are still refused; channels that cancel in one block only are not."""
    import soundfile as sf

    from terrain.datamodules import scene as S
    from terrain.datamodules.scene import SceneFormatError, open_audio

    monkeypatch.setattr(S, "AUDIO_BLOCK", 1000)
    left = (0.1 * np.random.default_rng(0).standard_normal(5000)).astype(np.float32)
    sf.write(str(tmp_path / "cancel.wav"), np.stack([left, -left], 1), 22050, subtype="FLOAT")
    with pytest.raises(SceneFormatError, match=r"cancel.wav: the 2 channels cancel to silence"):
        open_audio(tmp_path / "cancel.wav")
    right = -left.copy()
    right[4500:] = left[4500:]  # the last block carries signal
    sf.write(str(tmp_path / "partly.wav"), np.stack([left, right], 1), 22050, subtype="FLOAT")
    assert open_audio(tmp_path / "partly.wav").channels == 2
    sf.write(str(tmp_path / "flat.wav"), np.full((5000, 1), 0.25, np.float32), 22050, subtype="FLOAT")
    with pytest.raises(SceneFormatError, match=r"flat.wav: the audio is one constant value \(0.25\) throughout"):
        open_audio(tmp_path / "flat.wav")


@pytest.mark.parametrize("crop_size", [None, 100, 128], ids=["largest_square_resized", "crop_resized", "crop_only"])
def test_crops_cut_from_bgr_frames_are_those_of_the_rgb_frames(crop_size):
    """Extraction and predict swap the channels of the crop, not of the frame: bit for bit the same crops."""
    import cv2

    from terrain.datamodules.preprocessing import crop_resize

    rgb = np.random.default_rng(2).integers(0, 256, (150, 210, 3), dtype=np.uint8)
    bgr = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
    expected = crop_resize(rgb, crop_size, 128 if crop_size != 100 else 64)
    got = crop_resize(bgr, crop_size, 128 if crop_size != 100 else 64, from_bgr=True)
    assert got.flags.c_contiguous and got.dtype == np.uint8
    np.testing.assert_array_equal(got, expected)
