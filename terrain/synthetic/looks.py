"""What the camera sees: per-class ground textures, the route's ground strip, and image nuisances (feet and legs,
wall edges, lighting drift, motion blur, sensor noise)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import cv2
import numpy as np

from terrain.synthetic.nuisance import NUISANCES, Nuisance
from terrain.synthetic.route import CAMERA_NEAR_M, FPS, FRAME_H, FRAME_W, M_PER_PX, Route

if TYPE_CHECKING:
    from terrain.synthetic.library import TerrainClass

MARGIN_PX = 32  # ground strip is wider than the frame for lateral wobble
EXPOSURE_S = 1 / 60  # motion blur length = speed * exposure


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


def render_frames(rng: np.random.Generator, classes: list[TerrainClass], route: Route,
                  nz: Nuisance = NUISANCES["hard"]):
    """Yield (RGB uint8 frame, index of the segment at the image centre) for every frame."""
    strip, seg_map = render_ground(rng, classes, route)
    origin = route.segments[0].start_m
    n = len(route.frame_wheel_m)
    t = np.arange(n) / FPS
    gain = 1.0 + 0.15 * np.sin(2 * np.pi * t / rng.uniform(20, 40) + rng.uniform(0, 6)) \
        + 0.05 * np.sin(2 * np.pi * t / rng.uniform(5, 9))
    cast = 1.0 + 0.04 * np.sin(2 * np.pi * t[:, None] / rng.uniform(30, 60, size=3) + rng.uniform(0, 6, size=3))
    lateral = MARGIN_PX + (MARGIN_PX * 0.6) * np.sin(2 * np.pi * t / rng.uniform(8, 15))
    people = _events(rng, n, every_s=nz.people_every_s, dur_s=(1.0, 3.0))
    walls = _events(rng, n, every_s=nz.walls_every_s, dur_s=(3.0, 10.0))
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
