"""Which visual descriptors follow the terrain and which follow looks that terrains share, on finished runs.

    .venv/bin/python bench/visual_descriptors.py <run or multirun dir> [...] [--contingency]

For every run below the given directories (as bench/select_variant.py reads them), encodes the train split and,
for each candidate visual side that ``visual_selection: agreement`` compares with the run's own clusterer (z_visual
with and without the frames' image statistics: FeatureSwitchingClustering.visual_sides), prints what the
selection measures without labels (the NMI between K-means of the lag-shifted audio and of that side, at its own
lag estimate) beside what it cannot see: the NMI of K-means on that side against the
camera's terrain labels and, on synthetic scenes, against the look (terrain and appearance: each segment draws
one of its terrain's looks, terrain/synthetic/library.py). A side whose groups follow looks more than terrains
has groups that the audio does not share. ``--contingency`` also prints, per run and side, the share of each
look's frames in each K-means cluster: looks of two terrains in one cluster are colours those terrains share.

Development tool for issue 8 (use development scene seeds); labels are used only to score.
"""

from __future__ import annotations

import argparse

import numpy as np
from hydra.utils import instantiate
from sklearn.base import clone
from sklearn.cluster import KMeans

from terrain.callbacks.pseudo_labels import drive_kwargs, for_scene
from terrain.clustering import FeatureSwitchingClustering, nmi
from terrain.clustering.estimators import best_visual_side
from terrain.synthetic import CLASS_LIBRARY, split_route

from finished_runs import finished_runs  # bench/


def run_member(run) -> FeatureSwitchingClustering:
    """The run's own clusterer (its first consensus member) with ``visual_selection="agreement"`` whatever the run
    used."""
    clusterer = for_scene(instantiate(run.cfg.clustering), run.datamodule.num_classes)
    member = clusterer if isinstance(clusterer, FeatureSwitchingClustering) else \
        clone(clusterer.estimator).set_params(n_clusters=clusterer.n_clusters, random_state=clusterer.random_state)
    return member.set_params(visual_selection="agreement")


def candidate_sides(run, features: dict[str, np.ndarray], member: FeatureSwitchingClustering | None = None):
    """The candidate visual sides of the run's member (:func:`run_member`), as FeatureSwitchingClustering.fit
    compares them."""
    rid = drive_kwargs(run.datamodule.splits["train"].recording_ids).get("recording_ids")
    return (member or run_member(run)).visual_sides(features, rid)


def main(roots: list[str], contingency: bool = False) -> None:
    print("| run | side | agreement with audio | lag | terrain NMI | look NMI | chosen |\n|---|---|---|---|---|---|---|")
    tables = []
    for run in finished_runs(roots):
        dm, seed = run.datamodule, int(run.cfg.seed)
        features = run.train_features()
        truth, k = dm.labels("train"), dm.num_classes
        route = split_route(dm.scene.root, "train")
        looks = None
        if route is not None:
            # the scene's labels and its route agree but for a boundary frame or so (rounding at a segment's end)
            if len(route.frame_camera_class) != len(truth) or (route.frame_camera_class != truth).mean() > 0.01:
                raise SystemExit(f"{run.path}: the route's classes are not the train split's labels")
            looks = np.unique(route.frame_camera_look, axis=0, return_inverse=True)[1].ravel()
        member = run_member(run)
        sides = candidate_sides(run, features, member)
        chosen = best_visual_side(sides)
        for side in sides:
            labels = KMeans(k, n_init=4, random_state=seed).fit_predict(side.frames)
            look_nmi = nmi(looks, labels) if looks is not None else float("nan")
            print(f"| {run.label} | {'+'.join(side.keys)} | {side.agreement:.1f} | "
                  f"{side.lag.frames if side.lag is not None else member.lag_frames} | "
                  f"{nmi(truth, labels):.1f} | {look_nmi:.1f} | {'yes' if side is chosen else ''} |", flush=True)
            if contingency and looks is not None:
                tables.append(_contingency(run.label, "+".join(side.keys), dm.classes, route.frame_camera_look,
                                           labels))
    for table in tables:
        print(table)


def _contingency(label: str, side: str, classes, looks: np.ndarray, labels: np.ndarray) -> str:
    clusters = np.unique(labels)
    lines = [f"\n{label}, {side}: share of each look's frames in each K-means cluster\n",
             "| terrain / look | frames | " + " | ".join(f"cluster {c}" for c in clusters) + " |",
             "|---|---|" + "---|" * len(clusters)]
    for cls, look in np.unique(looks, axis=0):
        rows = (looks[:, 0] == cls) & (looks[:, 1] == look)
        name = CLASS_LIBRARY[classes[cls]].looks[look].name
        shares = [(labels[rows] == c).mean() for c in clusters]
        lines.append(f"| {classes[cls]} / {name} | {rows.sum()} | " + " | ".join(f"{s:.2f}" for s in shares) + " |")
    return "\n".join(lines)


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("roots", nargs="+")
    ap.add_argument("--contingency", action="store_true", help="print each look's share in each K-means cluster")
    args = ap.parse_args()
    main(args.roots, args.contingency)
