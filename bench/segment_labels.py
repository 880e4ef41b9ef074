"""Where the pseudo labels go wrong on a synthetic route: whole terrain stretches named as another terrain, or
parts split off a stretch, and whether a split-off part differs from the rest of its stretch in speed.

    .venv/bin/python bench/segment_labels.py <run or multirun dir> [...] [--segments]

For every run below the given directories (metrics.json and pseudo_labels.csv of a synthetic scene), rebuilds
the train split's route (terrain.synthetic.split_route) and names each cluster by the run's Hungarian map (so
the misnamed share is 100 - its ``mapped_accuracy``). A *segment* is a stretch of the route with one terrain,
one look and one heading, as the camera sees it. Per run:

* ``misnamed``: the share of frames (x100) whose cluster is mapped to another class;
* ``in_whole``: the part of it in segments whose largest cluster is misnamed (a whole stretch put with another
  terrain: a look-alike, or a heading or look that the representation tells apart);
* ``in_part``: the part in segments whose largest cluster is named right (some of the stretch split off);
* ``whole_class``: the part of ``in_whole`` in classes none of whose segments is named right (a terrain joined
  with another wholesale: they look and sound alike to the method);
* ``whole_new_heading`` / ``whole_new_look``: the rest of ``in_whole``, in segments at a heading (in a look)
  that no segment of their class named right has: the class is found elsewhere, only not at that heading (in
  that look). A segment can count in both;
* ``part_speed_gap``: over the split-off parts, the frame-weighted mean of |their mean speed - the mean speed of
  the rest of their segment| (m/s); ``route_speed_sd``: the speed's standard deviation over the split, for
  scale. A gap near the route's spread says the parts were split off by how fast the platform went.

The last row is each column's mean over the runs (for ``part_speed_gap``, over the runs that have split-off
parts).

``--segments`` also prints every segment: class, look, heading, frames, the frames of each cluster (``*``: the
cluster is named as another class) and each cluster's mean speed there. Ground truth and the route only score:
a development tool for issue 8.
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
from pathlib import Path

import numpy as np
from terrain.clustering import HungarianMap
from terrain.datamodules.datamodule import resolve_scene_dir
from terrain.datamodules.scene import read_scene_info
from terrain.synthetic import Route, split_route
from terrain.synthetic.library import CLASS_LIBRARY

COLUMNS = ("nmi", "misnamed", "in_whole", "whole_class", "whole_new_heading", "whole_new_look", "in_part",
           "part_speed_gap", "route_speed_sd")


def segment_errors(route: Route, truth: np.ndarray, labels: np.ndarray,
                   n_classes: int) -> tuple[dict, np.ndarray, list]:
    """The COLUMNS but ``nmi`` for one split, the cluster -> class map, and per segment (index, frames,
    {cluster: frames}, {cluster: mean speed})."""
    n = len(labels)
    if len(route.frame_camera_segment) != n:
        raise ValueError(f"the route has {len(route.frame_camera_segment)} frames, the pseudo labels {n}: not "
                         "this split's route")
    segment, speed = route.frame_camera_segment, route.frame_speed
    named = HungarianMap().fit(truth, labels, n_classes).mapping_
    wrong = named[labels] != truth
    in_part = 0
    whole: list[tuple[int, int]] = []  # (segment, misnamed frames) of the segments whose largest cluster is misnamed
    gaps, gap_weights, rows = [], [], []
    for s in np.unique(segment):
        at = segment == s
        counts = {int(k): int((at & (labels == k)).sum()) for k in np.unique(labels[at])}
        rows.append((int(s), int(at.sum()), counts, {k: float(speed[at & (labels == k)].mean()) for k in counts}))
        bad = at & wrong
        if not bad.any():
            continue
        # the route's class, not the first frame's label: the written label is the segment drawn at the image
        # centre, whose boundary is slanted and ragged (terrain/synthetic/looks.py), so at a boundary it can be
        # the neighbour's by a frame (21 of 56,700 frames of the paper runs, none further than one frame away)
        if named[max(counts, key=counts.get)] != route.segments[s].cls:
            whole.append((int(s), int(bad.sum())))
        else:
            in_part += int(bad.sum())
            gaps.append(abs(speed[bad].mean() - speed[at & ~wrong].mean()))
            gap_weights.append(int(bad.sum()))
    whole_ids = {s for s, _ in whole}
    named_right = [route.segments[s] for s, *_ in rows if s not in whole_ids]  # largest cluster named right
    found = {r.cls for r in named_right}
    elsewhere = [(route.segments[s], k) for s, k in whole if route.segments[s].cls in found]
    new_heading = sum(k for seg, k in elsewhere
                      if not any(r.cls == seg.cls and r.heading_deg == seg.heading_deg for r in named_right))
    new_look = sum(k for seg, k in elsewhere if not any(r.cls == seg.cls and r.look == seg.look for r in named_right))
    scores = {"misnamed": 100 * wrong.mean(), "in_whole": 100 * sum(k for _, k in whole) / n,
              "whole_class": 100 * sum(k for s, k in whole if route.segments[s].cls not in found) / n,
              "whole_new_heading": 100 * new_heading / n, "whole_new_look": 100 * new_look / n,
              "in_part": 100 * in_part / n,
              "part_speed_gap": float(np.average(gaps, weights=gap_weights)) if gaps else float("nan"),
              "route_speed_sd": float(speed.std())}
    return scores, named, rows


def read_run(run: Path) -> tuple[dict, Route | None, np.ndarray | None, np.ndarray | None, tuple[str, ...]]:
    """metrics.json, the scene's train route, the camera's labels and the pseudo labels of a finished run (a
    recorded scene: no route and nothing read)."""
    metrics = json.loads((run / "metrics.json").read_text())
    data = metrics["config"]["data"]
    scene_dir = resolve_scene_dir(data["scene"]["name"], data["data_dir"], data["scene"].get("synthetic"),
                                  data["scene"].get("path"))
    classes = tuple(read_scene_info(scene_dir).classes)
    route = split_route(scene_dir, "train")
    if route is None:
        return metrics, None, None, None, classes
    with open(run / "pseudo_labels.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    labels = np.array([int(r["pseudo_label"]) for r in rows])
    truth = np.array([classes.index(r["label"]) for r in rows])
    return metrics, route, truth, labels, classes


def _cell(column: str, value: float) -> str:
    return f"{value:.2f}" if column.endswith(("gap", "sd")) else f"{value:.1f}"


def main(roots: list[str], show_segments: bool = False) -> None:
    print("| run | " + " | ".join(COLUMNS) + " |\n|---|" + "---|" * len(COLUMNS))
    results = []
    for root in roots:
        for csv_path in sorted(Path(root).rglob("pseudo_labels.csv")):
            run = csv_path.parent
            metrics, route, truth, labels, classes = read_run(run)
            if route is None:
                print(f"(skipped {run}: a recorded scene has no route)")
                continue
            scene_seed = (metrics["config"]["data"]["scene"].get("synthetic") or {}).get("seed")
            scores, named, segments = segment_errors(route, truth, labels, len(classes))
            scores["nmi"] = metrics["cluster"]["nmi"]
            results.append(scores)
            print(f"| {metrics['scene']} seed{scene_seed} s{metrics['seed']} | "
                  + " | ".join(_cell(c, scores[c]) for c in COLUMNS) + " |", flush=True)
            if show_segments:
                for s, frames, counts, speeds in segments:
                    seg = route.segments[s]
                    cls = CLASS_LIBRARY[classes[seg.cls]]
                    parts = " ".join(f"{k}{'*' if named[k] != seg.cls else ''}:{v} ({speeds[k]:.2f} m/s)"
                                     for k, v in counts.items())
                    print(f"    segment {s}: {cls.name}, {cls.looks[seg.look].name}, {seg.heading_deg:.0f} deg, "
                          f"{frames} frames: {parts}")
    if results:  # each column's mean over the runs that have it (a run without split-off parts has no gap)
        means = {c: np.nanmean([r[c] for r in results]) if any(np.isfinite(r[c]) for r in results) else float("nan")
                 for c in COLUMNS}
        print("| **mean** | " + " | ".join(_cell(c, means[c]) for c in COLUMNS) + " |")


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("roots", nargs="+")
    ap.add_argument("--segments", action="store_true", help="print every segment's labels")
    args = ap.parse_args()
    main(args.roots, args.segments)
