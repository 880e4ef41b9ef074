"""What the microphone hears: friction noise shaped by each class's spectrum, joint impacts and crackle where the
wheel crosses them, and nuisances (wheel-rotation modulation, motor whine, mains hum, speech-like chatter)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy.signal import lfilter

from terrain.synthetic.nuisance import NUISANCES, Nuisance
from terrain.synthetic.route import AUDIO_RATE, Route, Segment

if TYPE_CHECKING:
    from terrain.synthetic.library import TerrainClass

V_REF = 0.8  # m/s at which the sound levels below are given


@dataclass(frozen=True)
class Sound:
    """Friction spectrum and impacts of a class, at V_REF."""

    bands: tuple[tuple[float, float, float], ...]  # (centre Hz, width in octaves, gain dB)
    tilt_db_per_oct: float
    level: float  # RMS of the friction noise
    joint_m: float | None = None  # joint spacing
    grain: str | None = None  # grid | lines | None: how joints and heading interact
    impact_hz: float = 1000.0
    impact_decay_ms: float = 8.0
    impact_gain: float = 0.5
    heading_shift_oct: float = 0.0  # brightness change when rolling across the grain
    crackle_per_m: float = 0.0
    headings: tuple[float, ...] = (0.0,)  # degrees between travel and grain that a layout draws from


def _envelope_db(freqs: np.ndarray, sound: Sound, shift_oct: float) -> np.ndarray:
    f = np.maximum(freqs, 1.0)
    db = sound.tilt_db_per_oct * np.log2(f / 1000.0)
    for centre, width, g in sound.bands:
        db = db + 30.0 + g - 30.0 * (1 - np.exp(-0.5 * (np.log2(f / (centre * 2 ** shift_oct)) / width) ** 2))
    db = db - 40.0 * (f < 60) - 12.0 * np.maximum(0, np.log2(f / 12000.0))
    return db


def _crossings(seg: Segment, sound: Sound) -> tuple[float | None, float]:
    """Spacing along the path between joint crossings, and the impact strength factor, for this heading."""
    if sound.joint_m is None:
        return None, 0.0
    th = math.radians(seg.heading_deg)
    if sound.grain == "grid":  # two perpendicular joint sets
        rate = (abs(math.cos(th)) + abs(math.sin(th))) / sound.joint_m
        strength = 1.0 if min(abs(math.cos(th)), abs(math.sin(th))) < 0.1 else 0.6
    else:  # one set of lines; rolling along them crosses none
        rate = abs(math.sin(th)) / sound.joint_m
        strength = 1.0
    return (1.0 / rate if rate > 1e-6 else None), strength


def _add_impulse(out: np.ndarray, at: int, ir: np.ndarray, amp: float) -> None:
    end = min(len(out), at + len(ir))
    if 0 <= at < end:
        out[at:end] += amp * ir[:end - at]


def synthesize_audio(rng: np.random.Generator, classes: list[TerrainClass], route: Route,
                     nz: Nuisance = NUISANCES["hard"]) -> np.ndarray:
    n = len(route.wheel_m)
    sr = AUDIO_RATE
    out = np.zeros(n + 8192, dtype=np.float64)
    # friction: overlap-add of spectrally shaped noise blocks (sqrt-Hann, 50 %: constant power)
    block, hop = 4096, 2048
    win = np.sqrt(np.hanning(block + 1)[:-1])
    freqs = np.fft.rfftfreq(block, 1.0 / sr)
    for start in range(0, n, hop):
        centre = min(n - 1, start + block // 2)
        v = route.speed[centre]
        if v < 0.02:
            continue  # a stopped wheel makes no terrain sound
        seg = route.segments[int(route.segment_at(route.wheel_m[centre]))]
        sound = classes[seg.cls].sound
        shift = seg.shift_oct + 0.3 * math.log2(v / V_REF) + sound.heading_shift_oct * abs(math.sin(math.radians(seg.heading_deg)))
        mag = 10 ** (_envelope_db(freqs, sound, shift) / 20)
        spec = (rng.standard_normal(len(freqs)) + 1j * rng.standard_normal(len(freqs))) * mag
        noise = np.fft.irfft(spec, n=block)
        noise *= sound.level * seg.gain * (v / V_REF) ** 0.8 / (noise.std() + 1e-12)
        out[start:start + block] += noise * win
    out = out[:n]
    # wheel-rotation modulation (radius 5 cm)
    out *= 1.0 + 0.2 * np.sin(route.wheel_m / 0.05)
    # joint impacts and crackle where the wheel crosses them
    # (wheel_m is non-decreasing) the sample index as float64 once: np.interp would convert an int index of the
    # whole recording on every call, which made an hour of audio take hours
    sample_index = np.arange(n, dtype=np.float64)
    t_of = lambda pos: np.interp(pos, route.wheel_m, sample_index)  # noqa: E731
    for seg in route.segments:
        lo, hi = max(seg.start_m, route.wheel_m[0]), min(seg.end_m, route.wheel_m[-1])
        if hi <= lo:
            continue
        sound = classes[seg.cls].sound
        spacing, strength = _crossings(seg, sound)
        if spacing is not None:
            decay = sound.impact_decay_ms / 1000 * sr
            m = np.arange(int(5 * decay))
            pos = np.arange(seg.start_m + rng.uniform(0, spacing), hi, spacing)
            for p in pos[pos >= lo] + rng.normal(0, 0.03 * spacing, size=(pos >= lo).sum()):
                at = int(t_of(p))
                v = route.speed[min(at, n - 1)]
                if v < 0.05:
                    continue
                f = sound.impact_hz * rng.uniform(0.9, 1.1)
                ir = np.exp(-m / decay) * (np.sin(2 * np.pi * f * m / sr) + 0.4 * rng.standard_normal(len(m)))
                _add_impulse(out, at, ir, sound.impact_gain * sound.level * strength * seg.gain * (v / V_REF) * rng.uniform(0.7, 1.3) * 3)
        if sound.crackle_per_m:
            count = rng.poisson(sound.crackle_per_m * (hi - lo))
            m = np.arange(int(0.003 * sr))
            for p in rng.uniform(lo, hi, size=count):
                at = int(t_of(p))
                v = route.speed[min(at, n - 1)]
                if v < 0.05:
                    continue
                ir = np.exp(-m / (0.0007 * sr)) * rng.standard_normal(len(m))
                _add_impulse(out, at, ir, sound.level * seg.gain * (v / V_REF) * rng.exponential(1.0) * 1.5)
    t = np.arange(n) / sr
    # motor whine follows the speed; mains hum and microphone self-noise never stop
    motor_phase = 2 * np.pi * np.cumsum(300.0 * route.speed / V_REF) / sr
    out += 0.004 * np.minimum(route.speed / V_REF, 2) * np.sin(motor_phase)
    hum_amp = 0.004 * (1 + 0.3 * np.sin(2 * np.pi * t / 17.0))
    out += hum_amp * (np.sin(2 * np.pi * 60 * t) + 0.5 * np.sin(2 * np.pi * 120 * t) + 0.25 * np.sin(2 * np.pi * 180 * t))
    out += 0.002 * rng.standard_normal(n)
    out += _chatter(rng, n, nz)
    return np.clip(0.6 * out, -1.0, 1.0).astype(np.float32)  # fixed gain: headroom for impacts, levels comparable


_VOWELS = ((730, 1090, 2440), (270, 2290, 3010), (300, 870, 2240), (530, 1840, 2480), (570, 840, 2410),
           (660, 1720, 2410), (440, 1020, 2240))


def _resonator(f: float, bw: float, sr: int):
    r = math.exp(-math.pi * bw / sr)
    return [1 - r], [1, -2 * r * math.cos(2 * math.pi * f / sr), r * r]


def _chatter(rng: np.random.Generator, n: int, nz: Nuisance) -> np.ndarray:
    """Speech-like bursts: a jittered glottal pulse train through changing formants, syllable by syllable."""
    sr = AUDIO_RATE
    out = np.zeros(n)
    t = int(rng.exponential(nz.chatter_first_s * sr))
    while t < n:
        dur = int(rng.uniform(*nz.chatter_s) * sr)
        level = rng.uniform(*nz.chatter_level)
        f0 = rng.uniform(100, 230)
        s = t
        while s < min(n, t + dur):
            syl = int(rng.uniform(0.12, 0.3) * sr)
            period = sr / (f0 * rng.uniform(0.9, 1.1))
            src = np.zeros(syl)
            src[(np.arange(0, syl, period)).astype(int)] = 1.0
            src += 0.05 * rng.standard_normal(syl)
            y = np.zeros(syl)
            for f in _VOWELS[int(rng.integers(len(_VOWELS)))]:
                b, a = _resonator(f * rng.uniform(0.95, 1.05), 80 + f * 0.05, sr)
                y += lfilter(b, a, src)
            y *= np.hanning(syl) * level / (np.std(y) + 1e-9)
            end = min(n, s + syl)
            out[s:end] += y[:end - s]
            s += syl + int(rng.uniform(0.0, 0.12) * sr)
        t += dur + int(rng.exponential(nz.chatter_every_s * sr))
    return out
