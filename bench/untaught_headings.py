"""Synthetic scenes whose test split shows a look at a heading that the train split never shows it at.

    .venv/bin/python bench/untaught_headings.py [--seeds 0 1 2 3 4 5 6] [--scenes SH WH ...] [--nuisance paper]

The floor is crossed at any heading; the classifier's `rotation: quarter` teaches the eight exact orientations of
what it is shown, so a look taught at 0 deg is also taught at 90, and one shown at 45 deg is not. For every scene
seed and scene this lists, from the routes alone (terrain.synthetic.planned_route: no scene is written or
rendered), each (terrain, look) that the test split shows at an angle modulo 90 deg that the train split shows it
at only otherwise, with its number of test frames at the image centre. Looks the train split never shows are
left out (classifier_seeds' split by look counts those). Used to pick development pairs for a question about
headings before any fit.
"""

from __future__ import annotations

import argparse

import numpy as np

from terrain.synthetic import SCENE_CLASSES, planned_route


def headings_shown(route, classes) -> dict[tuple[str, int], dict[int, int]]:
    """(terrain, look) -> {heading modulo 90 deg: frames at the image centre} over a route's frames."""
    shown: dict[tuple[str, int], dict[int, int]] = {}
    segment = route.frame_camera_segment
    for k, frames in zip(*np.unique(segment, return_counts=True)):
        s = route.segments[k]
        angles = shown.setdefault((classes[s.cls], s.look), {})
        angle = round(s.heading_deg) % 90
        angles[angle] = angles.get(angle, 0) + int(frames)
    return shown


def untaught_headings(name: str, seed: int, size: str = "default", nuisance: str = "paper") -> list[str]:
    classes = SCENE_CLASSES[name]
    train, test = (headings_shown(planned_route(name, split, size, seed, nuisance), classes)
                   for split in ("train", "test"))
    return [f"{terrain} look {look} at {angle} deg: {frames} test frames (taught at {sorted(train[terrain, look])} deg)"
            for (terrain, look), angles in test.items() if (terrain, look) in train
            for angle, frames in angles.items() if angle not in train[terrain, look]]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=list(range(7)), help="scene seeds")
    ap.add_argument("--scenes", nargs="+", default=list(SCENE_CLASSES))
    ap.add_argument("--size", default="default")
    ap.add_argument("--nuisance", default="paper")
    args = ap.parse_args()
    print("| scene seed | scene | (terrain, look) shown in the test at an untaught angle (modulo 90 deg) |\n|---|---|---|")
    for seed in args.seeds:
        for name in args.scenes:
            found = untaught_headings(name, seed, args.size, args.nuisance)
            if found:
                print(f"| {seed} | {name} | " + "; ".join(found) + " |")


if __name__ == "__main__":
    main()
