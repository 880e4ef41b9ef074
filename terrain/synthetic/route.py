"""The platform and its drive: camera geometry, speed profile with stops, and the route's terrain segments."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy.signal import lfilter

from terrain.synthetic.nuisance import NUISANCES, Nuisance

if TYPE_CHECKING:
    from terrain.synthetic.library import TerrainClass

FPS = 30.0
AUDIO_RATE = 44100
FRAME_W, FRAME_H = 192, 144
M_PER_PX = 0.005  # ground sampling: the view is 0.96 m wide and 0.72 m deep
CAMERA_NEAR_M = 0.35  # the bottom image row lies this far ahead of the wheel
CAMERA_LEAD_M = CAMERA_NEAR_M + FRAME_H * M_PER_PX / 2  # the image centre (what the labels name) ahead of the wheel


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

    @property
    def frame_camera_segment(self) -> np.ndarray:
        """Segment at the image centre at each frame (what the camera's labels name)."""
        return self.segment_at(self.frame_wheel_m + CAMERA_LEAD_M)

    @property
    def frame_wheel_class(self) -> np.ndarray:
        """Terrain class under the wheel at each frame (what the microphone hears)."""
        return np.array([s.cls for s in self.segments], dtype=np.int64)[self.frame_wheel_segment]

    @property
    def frame_camera_class(self) -> np.ndarray:
        """Terrain class at the image centre at each frame (the camera's label)."""
        return self.frame_camera_look[:, 0]

    @property
    def frame_camera_look(self) -> np.ndarray:
        """(class, look) at the image centre at each frame, shape (n_frames, 2): which appearance the camera saw."""
        return np.array([(self.segments[i].cls, self.segments[i].look) for i in self.frame_camera_segment],
                        dtype=np.int64).reshape(-1, 2)

    def camera_lag_frames(self) -> int | None:
        """The true camera -> wheel lag: the median over frames of how many frames later the wheel reaches the
        floor seen at the image centre (frames whose floor the wheel reaches only after the route ends are left
        out; a stop lengthens the lag of the frames before it, hence the median). None if the route is shorter
        than the camera lead."""
        reached = np.searchsorted(self.frame_wheel_m, self.frame_wheel_m + CAMERA_LEAD_M)
        lags = (reached - np.arange(len(reached)))[reached < len(reached)]
        return int(np.median(lags)) if len(lags) else None


def _speed_profile(rng: np.random.Generator, duration_s: float, rate: float, nz: Nuisance) -> np.ndarray:
    """Cruise at changing speeds with occasional stops, first-order smoothed (tau 0.4 s)."""
    n = int(math.ceil(duration_s * rate)) + 1
    target = np.empty(n, dtype=np.float64)
    t = 0
    while t < n:
        if t > 0 and rng.random() < nz.stop_prob:
            length, value = rng.uniform(*nz.stop_s), 0.0
        else:
            length, value = rng.uniform(*nz.cruise_s), rng.uniform(*nz.cruise_m_s)
        k = int(length * rate)
        target[t:t + k] = value
        t += k
    alpha = 1.0 - math.exp(-1.0 / (0.4 * rate))
    speed = lfilter([alpha], [1.0, alpha - 1.0], target, zi=[target[0] * (1 - alpha)])[0]
    return np.clip(speed, 0.0, None)


def make_route(rng: np.random.Generator, classes: list[TerrainClass], n_frames: int, segment_m: tuple[float, float],
               layout: list[dict] | None = None, speed: float | None = None, nz: Nuisance = NUISANCES["hard"]) -> Route:
    """Speed profile and terrain segments. ``layout`` (cls, look, heading, length per segment) and a constant
    ``speed`` replace the random draws, for controlled experiments and tests; ``nz`` sets speeds and stops."""
    duration = n_frames / FPS
    # speed at 100 Hz, integrated; then interpolated to audio samples and frames
    ctrl_rate = 100.0
    speed_ctrl = _speed_profile(rng, duration + 1.0, ctrl_rate, nz)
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
