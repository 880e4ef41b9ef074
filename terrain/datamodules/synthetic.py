"""Synthetic audio-visual terrain scenes, written in the recorded-scene format.

A wheeled platform drives a route of terrain segments. The camera looks at the floor *ahead* of the wheel
(``CAMERA_NEAR_M`` to ``CAMERA_NEAR_M + view height``); the super-directional microphone hears the wheel. Frames are
cut from one ground strip rendered for the whole route, so textures move continuously under the camera; audio is
overlap-add noise shaped by per-class friction spectra, plus joint impacts and crackle at the positions where the
wheel crosses them. What makes the real problem hard is reproduced on purpose, not tuned for the method:

* one class looks different in different places (carpet in several colours, pavement in several stones);
* look-alikes that sound different (grey-brown carpet vs rough concrete; dirt-like pavers vs mulch);
* heading relative to grain / joints changes the sound (joint crossing rate, spectral brightness), so audio
  over-segments a class;
* image noise: feet and legs entering the view, wall edges, lighting drift, motion blur, sensor noise, codec;
* audio noise: speech-like chatter, mains hum, motor whine, speed changes and stops (a stopped wheel is silent);
* ground truth is the terrain at the image centre, which the wheel reaches only later: images lead the audio.

Everything is drawn from one numpy Generator seeded by (seed, preset, split): the same seed gives the same scene.
"""

from __future__ import annotations

import logging
import math
import zlib
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from scipy.signal import lfilter
from tqdm.auto import tqdm

from terrain.datamodules.scene import SPLITS, write_scene_info, write_split
from terrain.io import atomic_directory

log = logging.getLogger(__name__)

GENERATOR_VERSION = 1
FPS = 30.0
AUDIO_RATE = 44100
FRAME_W, FRAME_H = 192, 144
M_PER_PX = 0.005  # ground sampling: the view is 0.96 m wide and 0.72 m deep
CAMERA_NEAR_M = 0.35  # the bottom image row lies this far ahead of the wheel
MARGIN_PX = 32  # ground strip is wider than the frame for lateral wobble
V_REF = 0.8  # m/s at which the sound levels below are given
EXPOSURE_S = 1 / 60  # motion blur length = speed * exposure

# frames per split, and the range of segment lengths in metres
SIZES = {
    "tiny": {"train": 240, "test": 150, "segment_m": (1.5, 3.0)},
    "default": {"train": 2700, "test": 1350, "segment_m": (4.0, 12.0)},
    "paper": {"train": 8000, "test": 8000, "segment_m": (4.0, 14.0)},
}


# ----------------------------------------------------------------------------------------- class library


@dataclass(frozen=True)
class Look:
    """One appearance of a class: a texture kind and its parameters."""

    kind: str  # tiles | carpet | smooth | rough | linoleum | asphalt | pavers | grass | planks | mulch
    rgb: tuple[float, float, float]
    grain: float = 0.05  # amplitude of fine noise
    mottle: float = 0.03  # amplitude of coarse noise
    joint_rgb: tuple[float, float, float] | None = None
    joint_contrast: float = 1.0
    name: str = ""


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


@dataclass(frozen=True)
class TerrainClass:
    name: str
    looks: tuple[Look, ...]
    sound: Sound


_GREY_BROWN = (0.47, 0.44, 0.40)  # shared by a carpet look and rough concrete: they look alike
_DIRT = (0.40, 0.30, 0.21)  # shared by dirt-like pavers and mulch

CLASS_LIBRARY: dict[str, TerrainClass] = {
    c.name: c
    for c in [
        TerrainClass("Tile", (
            Look("tiles", (0.85, 0.82, 0.75), grain=0.02, mottle=0.02, joint_rgb=(0.50, 0.49, 0.46), name="cream"),
            Look("tiles", (0.78, 0.79, 0.80), grain=0.02, mottle=0.02, joint_rgb=(0.42, 0.42, 0.42), name="grey"),
        ), Sound(((2500, 1.0, 0), (6000, 0.8, -4)), -2.0, 0.10, joint_m=0.30, grain="grid", impact_hz=1800,
                 impact_decay_ms=8, impact_gain=0.6, heading_shift_oct=0.35, headings=(0.0, 45.0))),
        TerrainClass("Carpet", (
            Look("carpet", (0.50, 0.16, 0.18), grain=0.08, mottle=0.03, name="burgundy"),
            Look("carpet", (0.20, 0.26, 0.46), grain=0.08, mottle=0.03, name="blue"),
            Look("carpet", _GREY_BROWN, grain=0.09, mottle=0.04, name="grey-brown"),
        ), Sound(((250, 1.2, 0), (900, 1.0, -8)), -6.0, 0.05, grain="lines", heading_shift_oct=0.3,
                 headings=(0.0, 90.0))),
        TerrainClass("Concrete flooring", (
            Look("smooth", (0.70, 0.70, 0.68), grain=0.015, mottle=0.05, joint_rgb=(0.35, 0.35, 0.35), name="light"),
            Look("smooth", (0.60, 0.61, 0.62), grain=0.015, mottle=0.05, joint_rgb=(0.30, 0.30, 0.30), name="sealed"),
        ), Sound(((1500, 1.5, 0),), -3.0, 0.07, joint_m=3.0, grain="lines", impact_hz=900, impact_gain=0.4,
                 headings=(90.0,))),
        TerrainClass("Rough concrete", (
            Look("rough", _GREY_BROWN, grain=0.09, mottle=0.04, name="grey-brown"),
        ), Sound(((700, 1.3, 0), (3000, 1.2, -2)), -1.5, 0.16, crackle_per_m=40)),
        TerrainClass("Linoleum", (
            Look("linoleum", (0.62, 0.66, 0.58), grain=0.02, mottle=0.03, joint_rgb=(0.40, 0.42, 0.38), name="sage"),
            Look("linoleum", (0.72, 0.63, 0.52), grain=0.02, mottle=0.03, joint_rgb=(0.45, 0.40, 0.33), name="sand"),
        ), Sound(((3200, 0.5, 0), (1000, 1.0, -10)), -4.0, 0.045, joint_m=2.0, grain="lines", impact_hz=1200,
                 impact_gain=0.5, heading_shift_oct=0.3, headings=(0.0, 90.0))),
        TerrainClass("Asphalt", (
            Look("asphalt", (0.25, 0.25, 0.26), grain=0.07, mottle=0.03, name="dark"),
            Look("asphalt", (0.35, 0.34, 0.33), grain=0.07, mottle=0.04, name="worn"),
        ), Sound(((1200, 1.6, 0), (5000, 1.0, -3)), -1.0, 0.14, crackle_per_m=60)),
        TerrainClass("Pavement", (
            Look("pavers", (0.58, 0.30, 0.22), grain=0.04, mottle=0.03, joint_rgb=(0.35, 0.30, 0.27), name="red brick"),
            Look("pavers", (0.56, 0.56, 0.54), grain=0.04, mottle=0.03, joint_rgb=(0.30, 0.30, 0.30), name="grey stone"),
            Look("pavers", _DIRT, grain=0.10, mottle=0.06, joint_rgb=(0.30, 0.23, 0.16), joint_contrast=0.35,
                 name="dirt-like"),
        ), Sound(((900, 1.2, 0), (2500, 1.0, -4)), -2.5, 0.11, joint_m=0.10, grain="grid", impact_hz=1100,
                 impact_gain=0.7, heading_shift_oct=0.25, headings=(0.0, 45.0, 90.0))),
        TerrainClass("Grass", (
            Look("grass", (0.25, 0.45, 0.15), grain=0.10, mottle=0.06, name="green"),
            Look("grass", (0.45, 0.48, 0.22), grain=0.10, mottle=0.06, name="dry"),
        ), Sound(((4500, 1.2, 0), (600, 1.0, -6)), -1.0, 0.04, crackle_per_m=15)),
        TerrainClass("Wood deck", (
            Look("planks", (0.55, 0.38, 0.22), grain=0.04, mottle=0.03, joint_rgb=(0.15, 0.10, 0.07), name="stained"),
            Look("planks", (0.55, 0.52, 0.47), grain=0.04, mottle=0.03, joint_rgb=(0.18, 0.17, 0.15), name="weathered"),
        ), Sound(((400, 1.0, 0), (1800, 1.0, -6)), -4.0, 0.09, joint_m=0.15, grain="lines", impact_hz=220,
                 impact_decay_ms=25, impact_gain=0.9, headings=(0.0, 90.0))),
        TerrainClass("Mulch", (
            Look("mulch", _DIRT, grain=0.10, mottle=0.06, name="brown"),
        ), Sound(((1500, 2.0, 0),), -2.0, 0.08, crackle_per_m=300)),
    ]
}

# The paper's seven scenes and their classes (Kurobe et al., Table I).
SCENE_CLASSES: dict[str, tuple[str, ...]] = {
    "SH": ("Carpet", "Concrete flooring"),
    "NSH": ("Tile", "Carpet", "Linoleum"),
    "WH": ("Tile", "Carpet", "Linoleum"),
    "GHC": ("Tile", "Carpet", "Concrete flooring", "Rough concrete"),
    "Garden": ("Asphalt", "Pavement", "Grass"),
    "Playground": ("Pavement", "Grass"),
    "Parking": ("Pavement", "Wood deck", "Mulch"),
}


@dataclass
class Segment:
    cls: int
    look: int
    heading_deg: float
    start_m: float
    end_m: float
    gain: float = 1.0  # per-place variation of loudness and brightness
    shift_oct: float = 0.0


@dataclass
class Route:
    segments: list[Segment]
    wheel_m: np.ndarray  # wheel position at each audio sample
    speed: np.ndarray  # m/s at each audio sample
    frame_wheel_m: np.ndarray
    frame_speed: np.ndarray

    def segment_at(self, position_m: np.ndarray) -> np.ndarray:
        starts = np.array([s.start_m for s in self.segments])
        return np.searchsorted(starts, position_m, side="right") - 1

    @property
    def frame_wheel_segment(self) -> np.ndarray:
        """Segment under the wheel at each frame (what the microphone hears; the camera sees further ahead)."""
        return self.segment_at(self.frame_wheel_m)


# ------------------------------------------------------------------------------------------------ helpers


def _cell_random(i: np.ndarray, j: np.ndarray, salt: int) -> np.ndarray:
    """A fixed pseudo-random value in [0, 1) per integer cell (i, j): per-tile and per-plank jitter."""
    h = (i.astype(np.int64) * 73856093) ^ (j.astype(np.int64) * 19349663) ^ (salt * 83492791)
    h = (h ^ (h >> 13)) * 1274126177
    return ((h ^ (h >> 16)) & 0xFFFF).astype(np.float32) / 65536.0


def _noise(rng: np.random.Generator, shape: tuple[int, int], sigma_x: float, sigma_y: float | None = None) -> np.ndarray:
    """Blurred Gaussian noise with unit standard deviation."""
    field_ = rng.standard_normal(shape).astype(np.float32)
    sigma_y = sigma_x if sigma_y is None else sigma_y
    if sigma_x > 0 or sigma_y > 0:
        field_ = cv2.GaussianBlur(field_, (0, 0), sigmaX=max(sigma_x, 0.3), sigmaY=max(sigma_y, 0.3))
    return field_ / (field_.std() + 1e-8)


def _joint_mask(coord: np.ndarray, spacing: float, width: float) -> np.ndarray:
    return np.mod(coord, spacing) < width


# ----------------------------------------------------------------------------------------------- textures


def render_texture(look: Look, heading_deg: float, shape: tuple[int, int], origin_m: float,
                   rng: np.random.Generator) -> np.ndarray:
    """RGB float32 texture (rows along travel, columns across) for one segment, starting at origin_m."""
    h, w = shape
    y = (origin_m + np.arange(h, dtype=np.float32) * M_PER_PX)[:, None]
    x = (np.arange(w, dtype=np.float32) * M_PER_PX)[None, :]
    th = math.radians(heading_deg)
    # (u, v): coordinates in the material's frame; v runs along the grain
    u = x * math.cos(th) - y * math.sin(th)
    v = x * math.sin(th) + y * math.cos(th)
    base = np.array(look.rgb, dtype=np.float32)
    shade = look.mottle * _noise(rng, shape, 25.0) + look.grain * _noise(rng, shape, 0.7)
    salt = int(rng.integers(1 << 30))
    joint_rgb = np.array(look.joint_rgb if look.joint_rgb else look.rgb, dtype=np.float32) * 0.8
    mask = None
    kind = look.kind
    if kind == "tiles":
        s, g = 0.30, 0.012
        shade = shade + 0.04 * (_cell_random(np.floor(u / s), np.floor(v / s), salt) - 0.5)
        mask = _joint_mask(u, s, g) | _joint_mask(v, s, g)
    elif kind == "carpet":
        # pile: fine streaks along the grain, plus fine isotropic grain
        streak = _noise(rng, shape, 0.5, 2.5) if abs(math.sin(th)) < 0.5 else _noise(rng, shape, 2.5, 0.5)
        shade = shade + 0.5 * look.grain * streak
    elif kind == "smooth":
        mask = _joint_mask(v, 3.0, 0.01)
    elif kind == "rough":
        pits = (_noise(rng, shape, 1.2) > 2.2).astype(np.float32)
        shade = shade - 0.12 * pits
    elif kind == "linoleum":
        flecks = (_noise(rng, shape, 0.6) > 2.0).astype(np.float32) - (_noise(rng, shape, 0.6) > 2.3)
        shade = shade + 0.08 * flecks
        mask = _joint_mask(u, 2.0, 0.006)
    elif kind == "asphalt":
        stones = (_noise(rng, shape, 0.8) > 1.8).astype(np.float32)
        shade = shade + 0.15 * stones
    elif kind == "pavers":
        bw, bl, g = 0.10, 0.20, 0.008  # running bond: rows of 0.1 m, bricks 0.2 m long, offset every other row
        row = np.floor(u / bw)
        v_shift = v + 0.5 * bl * np.mod(row, 2)
        shade = shade + 0.08 * (_cell_random(row, np.floor(v_shift / bl), salt) - 0.5)
        mask = _joint_mask(u, bw, g) | _joint_mask(v_shift, bl, g)
    elif kind == "grass":
        blades = _noise(rng, shape, 0.6, 3.0)
        shade = shade + 0.6 * look.grain * blades
        shade = shade + 0.04 * _noise(rng, shape, 40.0)  # dry and lush patches
    elif kind == "planks":
        pw, g = 0.14, 0.01
        plank = np.floor(u / pw)
        grain = np.sin(2 * np.pi * (u * 60.0 + 0.8 * _noise(rng, shape, 6.0)))
        shade = shade + 0.05 * grain + 0.08 * (_cell_random(plank, plank * 0, salt) - 0.5)
        mask = _joint_mask(u, pw, g)
    elif kind == "mulch":
        chunks = _noise(rng, shape, 2.0)
        shade = shade + 0.10 * np.tanh(2 * chunks)
    else:
        raise ValueError(f"unknown texture kind {kind!r}")
    tex = base[None, None, :] * (1.0 + shade[..., None])
    if mask is not None:
        c = look.joint_contrast
        joint = (1 - c) * tex + c * joint_rgb[None, None, :] * (1.0 + 0.3 * shade[..., None])
        tex = np.where(mask[..., None], joint, tex)
    return np.clip(tex, 0.0, 1.0).astype(np.float32)


# -------------------------------------------------------------------------------------------------- route


def _speed_profile(rng: np.random.Generator, duration_s: float, rate: float) -> np.ndarray:
    """Cruise at changing speeds with occasional stops, first-order smoothed (tau 0.4 s)."""
    n = int(math.ceil(duration_s * rate)) + 1
    target = np.empty(n, dtype=np.float64)
    t = 0
    while t < n:
        if t > 0 and rng.random() < 0.15:
            length, value = rng.uniform(1.5, 4.0), 0.0
        else:
            length, value = rng.uniform(3.0, 9.0), rng.uniform(0.5, 1.2)  # walking pace
        k = int(length * rate)
        target[t:t + k] = value
        t += k
    alpha = 1.0 - math.exp(-1.0 / (0.4 * rate))
    speed = lfilter([alpha], [1.0, alpha - 1.0], target, zi=[target[0] * (1 - alpha)])[0]
    return np.clip(speed, 0.0, None)


def make_route(rng: np.random.Generator, classes: list[TerrainClass], n_frames: int, segment_m: tuple[float, float],
               layout: list[dict] | None = None, speed: float | None = None) -> Route:
    """Speed profile and terrain segments. ``layout`` (cls, look, heading, length per segment) and a constant
    ``speed`` replace the random draws, for controlled experiments and tests."""
    duration = n_frames / FPS
    # speed at 100 Hz, integrated; then interpolated to audio samples and frames
    ctrl_rate = 100.0
    speed_ctrl = _speed_profile(rng, duration + 1.0, ctrl_rate)
    if speed is not None:
        speed_ctrl = np.full_like(speed_ctrl, speed)
    pos_ctrl = np.concatenate([[0.0], np.cumsum(speed_ctrl[:-1]) / ctrl_rate])
    t_ctrl = np.arange(len(speed_ctrl)) / ctrl_rate
    t_audio = np.arange(int(math.ceil(duration * AUDIO_RATE))) / AUDIO_RATE
    t_frame = np.arange(n_frames) / FPS
    wheel = np.interp(t_audio, t_ctrl, pos_ctrl)
    speed = np.interp(t_audio, t_ctrl, speed_ctrl)
    needed = pos_ctrl[-1] + CAMERA_NEAR_M + FRAME_H * M_PER_PX + 1.0
    # segments: every class once in random order first, then random classes, never the same twice in a row
    segments: list[Segment] = []
    pos = -1.0  # start behind the wheel so the first frames have ground too
    order = list(rng.permutation(len(classes)))
    for item in layout or []:
        segments.append(Segment(cls=item["cls"], look=item.get("look", 0), heading_deg=item.get("heading", 0.0),
                                start_m=pos, end_m=pos + item["length"]))
        pos += item["length"]
    if layout and pos < needed:
        raise ValueError(f"layout covers {pos:.1f} m, the route needs {needed:.1f} m")
    while pos < needed:
        if order:
            c = int(order.pop(0))
        else:
            choices = [i for i in range(len(classes)) if not segments or i != segments[-1].cls]
            c = int(rng.choice(choices))
        if segments and c == segments[-1].cls:
            c = (c + 1) % len(classes)
        cls = classes[c]
        length = rng.uniform(*segment_m)
        segments.append(Segment(
            cls=c, look=int(rng.integers(len(cls.looks))), heading_deg=float(rng.choice(cls.sound.headings)),
            start_m=pos, end_m=pos + length, gain=float(10 ** (rng.normal(0, 1.5) / 20)),
            shift_oct=float(rng.normal(0, 0.06)),
        ))
        pos += length
    return Route(segments, wheel, speed, np.interp(t_frame, t_ctrl, pos_ctrl), np.interp(t_frame, t_ctrl, speed_ctrl))


# ------------------------------------------------------------------------------------------------- images


def render_ground(rng: np.random.Generator, classes: list[TerrainClass], route: Route) -> tuple[np.ndarray, np.ndarray]:
    """The whole route's ground strip (rows along travel) and the segment index of every pixel."""
    origin = route.segments[0].start_m
    rows = int(math.ceil((route.segments[-1].end_m - origin) / M_PER_PX))
    width = FRAME_W + 2 * MARGIN_PX
    strip = np.zeros((rows, width, 3), dtype=np.float32)
    seg_map = np.zeros((rows, width), dtype=np.int16)
    cols = np.arange(width)
    for k, seg in enumerate(route.segments):
        r0 = int(round((seg.start_m - origin) / M_PER_PX))
        r1 = min(rows, int(round((seg.end_m - origin) / M_PER_PX)))
        pad = 24
        lo, hi = max(0, r0 - pad), min(rows, r1 + pad)
        tex = render_texture(classes[seg.cls].looks[seg.look], seg.heading_deg, (hi - lo, width),
                             origin + lo * M_PER_PX, rng)
        # a slanted, slightly ragged boundary at the start of each segment
        slope = rng.uniform(-0.15, 0.15)
        ragged = np.convolve(rng.normal(0, 2.0, width), np.ones(9) / 9, mode="same")
        start_row = r0 + slope * (cols - width / 2) + ragged if k > 0 else np.full(width, -1e9)
        row_idx = np.arange(lo, hi)[:, None]
        mine = row_idx >= start_row[None, :]
        strip[lo:hi][mine] = tex[mine]
        seg_map[lo:hi][mine] = k
    return strip, seg_map


@dataclass
class _Event:
    start: int
    end: int
    params: dict


def _events(rng: np.random.Generator, n_frames: int, every_s: float, dur_s: tuple[float, float]) -> list[_Event]:
    out, t = [], rng.exponential(every_s * FPS)
    while t < n_frames:
        d = rng.uniform(*dur_s) * FPS
        out.append(_Event(int(t), int(min(n_frames, t + d)), {"seed": int(rng.integers(1 << 30))}))
        t += d + rng.exponential(every_s * FPS)
    return out


def _draw_person(frame: np.ndarray, ev: _Event, i: int) -> None:
    """Feet and trouser legs entering the view from one side, stepping across it."""
    r = np.random.default_rng(ev.params["seed"])
    side = r.choice([-1, 1])
    shoe = r.choice([(0.08, 0.08, 0.08), (0.85, 0.85, 0.85), (0.35, 0.22, 0.12), (0.15, 0.15, 0.35)])
    leg = r.choice([(0.15, 0.22, 0.45), (0.10, 0.10, 0.10), (0.40, 0.38, 0.30)])
    y0 = r.uniform(0.25, 0.75) * FRAME_H
    progress = (i - ev.start) / max(1, ev.end - ev.start)
    for foot in (0, 1):
        phase = progress * 3 + 0.5 * foot  # alternating steps
        step = np.floor(phase) + np.clip((phase % 1) * 2 - 1, 0, 1)
        cx = FRAME_W / 2 + side * (FRAME_W * 0.75 - step * FRAME_W * 0.3) + (foot - 0.5) * 20
        cy = y0 + (foot - 0.5) * 45
        center = (int(cx), int(cy))
        cv2.line(frame, center, (int(cx + side * FRAME_W), int(cy - 10)), leg, thickness=34)
        cv2.ellipse(frame, center, (30, 14), 0, 0, 360, shoe, thickness=-1)


def _draw_wall(frame: np.ndarray, ev: _Event, i: int) -> None:
    r = np.random.default_rng(ev.params["seed"])
    side = r.choice([0, 1])
    colour = np.array(r.choice([(0.88, 0.86, 0.80), (0.70, 0.72, 0.74), (0.80, 0.70, 0.55)]), np.float32)
    width = int(FRAME_W * (0.15 + 0.25 * (0.5 + 0.5 * math.sin(i / 40.0 + r.uniform(0, 6)))))
    band = slice(0, width) if side == 0 else slice(FRAME_W - width, FRAME_W)
    frame[:, band] = colour * np.linspace(0.9, 1.05, FRAME_H, dtype=np.float32)[:, None, None]
    edge = width if side == 0 else FRAME_W - width
    frame[:, max(0, edge - 5):min(FRAME_W, edge + 5)] = (0.2, 0.18, 0.16)  # baseboard


def render_frames(rng: np.random.Generator, classes: list[TerrainClass], route: Route):
    """Yield (RGB uint8 frame, index of the segment at the image centre) for every frame."""
    strip, seg_map = render_ground(rng, classes, route)
    origin = route.segments[0].start_m
    n = len(route.frame_wheel_m)
    t = np.arange(n) / FPS
    gain = 1.0 + 0.15 * np.sin(2 * np.pi * t / rng.uniform(20, 40) + rng.uniform(0, 6)) \
        + 0.05 * np.sin(2 * np.pi * t / rng.uniform(5, 9))
    cast = 1.0 + 0.04 * np.sin(2 * np.pi * t[:, None] / rng.uniform(30, 60, size=3) + rng.uniform(0, 6, size=3))
    lateral = MARGIN_PX + (MARGIN_PX * 0.6) * np.sin(2 * np.pi * t / rng.uniform(8, 15))
    people = _events(rng, n, every_s=15.0, dur_s=(1.0, 3.0))
    walls = _events(rng, n, every_s=25.0, dur_s=(3.0, 10.0))
    yy, xx = np.mgrid[0:FRAME_H, 0:FRAME_W]
    vignette = (1.0 - 0.25 * (((xx - FRAME_W / 2) / FRAME_W) ** 2 + ((yy - FRAME_H / 2) / FRAME_H) ** 2))[..., None]
    for i in range(n):
        r0 = int(round((route.frame_wheel_m[i] + CAMERA_NEAR_M - origin) / M_PER_PX))
        c0 = int(round(lateral[i]))
        frame = strip[r0:r0 + FRAME_H][::-1, c0:c0 + FRAME_W].copy()
        centre_segment = int(seg_map[r0 + FRAME_H // 2, c0 + FRAME_W // 2])
        for ev in walls:
            if ev.start <= i < ev.end:
                _draw_wall(frame, ev, i)
        for ev in people:
            if ev.start <= i < ev.end:
                _draw_person(frame, ev, i)
        blur = int(round(route.frame_speed[i] * EXPOSURE_S / M_PER_PX))
        if blur > 1:
            frame = cv2.blur(frame, (1, blur))
        frame = frame * (gain[i] * cast[i])[None, None, :] * vignette
        frame = frame + rng.normal(0, 0.012, frame.shape).astype(np.float32)
        yield (np.clip(frame, 0, 1) * 255).astype(np.uint8), centre_segment


# -------------------------------------------------------------------------------------------------- audio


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


def synthesize_audio(rng: np.random.Generator, classes: list[TerrainClass], route: Route) -> np.ndarray:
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
    t_of = lambda pos: np.interp(pos, route.wheel_m, np.arange(n))  # noqa: E731  (wheel_m is non-decreasing)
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
    out += _chatter(rng, n)
    return np.clip(0.6 * out, -1.0, 1.0).astype(np.float32)  # fixed gain: headroom for impacts, levels comparable


_VOWELS = ((730, 1090, 2440), (270, 2290, 3010), (300, 870, 2240), (530, 1840, 2480), (570, 840, 2410),
           (660, 1720, 2410), (440, 1020, 2240))


def _resonator(f: float, bw: float, sr: int):
    r = math.exp(-math.pi * bw / sr)
    return [1 - r], [1, -2 * r * math.cos(2 * math.pi * f / sr), r * r]


def _chatter(rng: np.random.Generator, n: int) -> np.ndarray:
    """Speech-like bursts: a jittered glottal pulse train through changing formants, syllable by syllable."""
    sr = AUDIO_RATE
    out = np.zeros(n)
    t = int(rng.exponential(12.0 * sr))
    while t < n:
        dur = int(rng.uniform(1.5, 5.0) * sr)
        level = rng.uniform(0.03, 0.09)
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
        t += dur + int(rng.exponential(15.0 * sr))
    return out


# -------------------------------------------------------------------------------------------- the scene


def synthetic_scene_dir(data_dir: str | Path, name: str, size: str = "default", seed: int = 0) -> Path:
    return Path(data_dir) / "synthetic" / f"{name}_{size}_seed{seed}"


def simulate_split(class_names: tuple[str, ...], n_frames: int, segment_m: tuple[float, float], seed: int,
                   scene_name: str, split: str, layout: list[dict] | None = None, speed: float | None = None):
    """(route, audio, iterator of (frame, segment at the image centre)) for one split, all from one seed."""
    ss = np.random.SeedSequence([seed, zlib.crc32(scene_name.encode()), SPLITS.index(split), GENERATOR_VERSION])
    rng = np.random.default_rng(ss)
    classes = [CLASS_LIBRARY[c] for c in class_names]
    route = make_route(rng, classes, n_frames, segment_m, layout, speed)
    audio = synthesize_audio(np.random.default_rng(ss.spawn(1)[0]), classes, route)
    return route, audio, render_frames(rng, classes, route)


def generate_split(split_dir: Path, class_names: tuple[str, ...], n_frames: int, segment_m: tuple[float, float],
                   seed: int, scene_name: str, split: str, as_frames_folder: bool = False) -> None:
    route, audio, rendered = simulate_split(class_names, n_frames, segment_m, seed, scene_name, split)
    labels: list[str] = []

    def frames():
        for frame, segment in tqdm(rendered, total=n_frames, desc=f"render {scene_name}/{split}", unit="fr",
                                   leave=False):
            labels.append(class_names[route.segments[segment].cls])
            yield frame

    # labels fill while the frames are written; write_split reads them afterwards
    write_split(split_dir, frames(), audio, AUDIO_RATE, FPS, labels=labels, as_frames_folder=as_frames_folder)


def generate_scene(scene_dir: str | Path, name: str, size: str = "default", seed: int = 0,
                   classes: tuple[str, ...] | None = None, frames: dict[str, int] | None = None,
                   as_frames_folder: bool = False) -> Path:
    """Write a synthetic scene (both splits) to ``scene_dir`` atomically; returns ``scene_dir``.

    ``name`` selects the class list of one of the paper's scenes unless ``classes`` is given.
    """
    scene_dir = Path(scene_dir)
    if (scene_dir / "scene.yaml").is_file():
        return scene_dir
    if size not in SIZES:
        raise ValueError(f"unknown synthetic size {size!r}; choose one of {sorted(SIZES)}")
    if classes is None:
        if name not in SCENE_CLASSES:
            raise ValueError(f"no class list for synthetic scene {name!r}; known: {sorted(SCENE_CLASSES)}")
        classes = SCENE_CLASSES[name]
    unknown = [c for c in classes if c not in CLASS_LIBRARY]
    if unknown:
        raise ValueError(f"no synthetic model for classes {unknown}; known: {sorted(CLASS_LIBRARY)}")
    counts = {s: (frames or {}).get(s, SIZES[size][s]) for s in SPLITS}
    log.info("generating synthetic scene %s (%s, seed %d) in %s", name, size, seed, scene_dir)
    with atomic_directory(scene_dir) as tmp:
        for split in SPLITS:
            generate_split(tmp / split, tuple(classes), counts[split], SIZES[size]["segment_m"], seed, name, split,
                           as_frames_folder)
        write_scene_info(tmp, name, FPS, classes, extra={
            "synthetic": {"generator_version": GENERATOR_VERSION, "size": size, "seed": seed, "frames": counts,
                          "audio_rate": AUDIO_RATE, "camera_lead_m": CAMERA_NEAR_M + FRAME_H * M_PER_PX / 2,
                          "labels": "terrain at the image centre"},
        })
    return scene_dir
