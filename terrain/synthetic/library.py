"""The terrain classes: each class's looks (several per class where the real ones vary) and its sound, and the
class lists of the paper's seven scenes."""

from __future__ import annotations

from dataclasses import dataclass

from terrain.synthetic.looks import Look
from terrain.synthetic.sounds import Sound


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
