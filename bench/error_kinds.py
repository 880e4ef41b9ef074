"""Where a clustering names frames wrong on a synthetic route, by what the frame's sound was: the camera-wheel
lag, the MFCC window across a change of terrain, or a terrain's own stretch; and, for one fit of eq. 3, whether a
misnamed stretch frame's sequence was impure or, if not, which modality was nearer between that sequence and the
nearest sequence of another class in its cluster.

    .venv/bin/python bench/error_kinds.py <run or multirun dir> [...] [--only NAME ...] [--set KEY=VALUE ...]
        [--segments] [--class-distances]

For every run below the given directories (as bench/select_variant.py reads them), encodes the train split once
and fits each candidate (select_variant's CANDIDATES; default the shipped ``ours`` and ``ours_plus``) and audio
K-means on z_audio (the frame baseline ``ours`` loses to on the ``paper`` scenes). A frame is *misnamed* where its
cluster's Hungarian class (terrain.clustering.HungarianMap) is another than the camera's label. Misnamed frames,
as % of the split's frames, are of three kinds (KINDS):

* ``lag``: the wheel is still on another class than the camera shows (the frame's sound is the other terrain's;
  what lag compensation is for);
* ``window``: else within half the MFCC window (``data.features.window_s``) of a change of the wheel's class
  (the window hears both terrains);
* ``stretch``: the rest, a terrain's own sound and sight named as another.

For a single fit of eq. 3 (not a consensus) the misnamed stretch frames are split further (STRETCH_BY, summing
to ``stretch``):

* ``impure``: the frame's class is not its sequence's majority class (the sequence EM joined it to another
  terrain's frames; the merge may have named the sequence right);
* ``by_audio`` / ``by_visual``: of the rest, by the modality whose distance was eq. 3's minimum between the
  frame's sequence and the nearest sequence of another majority class in its cluster. Average linkage joins
  clusters, not pairs: this says which modality called that pair alike, a proxy for which one made the merge
  (as terrain.clustering.merge_errors' visual share);
* ``alone``: no such sequence (the cluster holds only the frame's class, and another cluster took its name);
* ``beyond``: the frame's sequence is beyond ``max_sequences``, in no matrix of eq. 3 (joined afterwards).

``in_one_sequence_clusters``: the share of all frames in clusters of a single sequence (an outlier sequence that
took a cluster, leaving the others one fewer).

The last table gives each clustering's means over the runs, then per scene over its runs.

``--segments`` names every segment of the route (class/look/heading: ``ok`` or the class its largest cluster is
named as; bench/segment_labels.py's map and segments). ``--class-distances`` prints, for a single fit of eq. 3,
its two scaled distances and their minimum averaged over the sequence pairs of each two majority classes (rows of
the class-by-class matrix after ";"): whether a modality puts two classes as near as a class's own sequences are
to each other. Ground truth and the route only score: a development tool for issue 8.
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np

from terrain.callbacks.pseudo_labels import drive_kwargs
from terrain.clustering import FeatureSwitchingClustering, FrameClustering, nmi
from terrain.clustering.diagnostics import sequence_class_table
from terrain.synthetic import Route
from terrain.synthetic.library import CLASS_LIBRARY

from finished_runs import synthetic_runs  # bench/
from segment_labels import segment_errors
from select_variant import CANDIDATES, candidate_features, make, overrides, run_features, with_settings

SHIPPED = ("median x4", "consensus x4,6,8 joint share0.05 stats lag deciders floor0.25 anchor30 fallback50")
AUDIO_KMEANS = "audio kmeans"
KINDS = ("lag", "window", "stretch")
STRETCH_BY = ("impure", "by_audio", "by_visual", "alone", "beyond")
COLUMNS = ("nmi", "misnamed", *KINDS, *STRETCH_BY, "in_one_sequence_clusters")


def check_route_length(run_path, route: Route, n_frames: int) -> None:
    """Refuse, naming the run, a route of another length than its train split (before any encoding)."""
    if len(route.frame_camera_segment) != n_frames:
        raise SystemExit(f"{run_path}: the route has {len(route.frame_camera_segment)} frames, the train split "
                         f"{n_frames}: not this split's route")


def frame_kinds(wheel_class: np.ndarray, camera_class: np.ndarray, half_window: int) -> dict[str, np.ndarray]:
    """Each frame's kind (KINDS) as boolean masks that partition the frames."""
    wheel_class, camera_class = np.asarray(wheel_class), np.asarray(camera_class)
    if wheel_class.shape != camera_class.shape:
        raise ValueError(f"wheel and camera classes differ in length: {len(wheel_class)} vs {len(camera_class)}")
    lag = wheel_class != camera_class
    near = np.zeros(len(lag), dtype=bool)
    for change in np.flatnonzero(np.diff(wheel_class) != 0) + 1:
        near[max(0, change - half_window):change + half_window] = True
    window = near & ~lag
    return {"lag": lag, "window": window, "stretch": ~lag & ~window}


def stretch_by(fitted: FeatureSwitchingClustering, truth: np.ndarray, wrong_stretch: np.ndarray) -> dict[str, float]:
    """STRETCH_BY and ``in_one_sequence_clusters`` for one fit of eq. 3, as % of the frames."""
    sid, cluster_of = fitted.sequence_ids_, fitted.sequence_labels_
    majority = sequence_class_table(truth, sid).argmax(1)
    reference, da, dv = fitted.reference_distances()  # eq. 3's scaled distances between these sequences
    position = np.full(len(cluster_of), -1)
    position[reference] = np.arange(len(reference))
    out = dict.fromkeys(STRETCH_BY, 0.0)
    impure = wrong_stretch & (truth != majority[sid])
    out["impure"] = float(impure.sum())
    for s in np.unique(sid[wrong_stretch & ~impure]):
        frames = int((sid[wrong_stretch & ~impure] == s).sum())
        if position[s] < 0:
            out["beyond"] += frames
            continue
        mates = reference[(cluster_of[reference] == cluster_of[s]) & (majority[reference] != majority[s])]
        if not len(mates):
            out["alone"] += frames
            continue
        i, j = position[s], position[mates]
        nearest = j[np.argmin(np.minimum(da[i, j], dv[i, j]))]
        out["by_audio" if da[i, nearest] <= dv[i, nearest] else "by_visual"] += frames
    single = np.flatnonzero(np.bincount(cluster_of) == 1)
    out["in_one_sequence_clusters"] = float(np.isin(fitted.labels_, single).sum())
    return {key: 100 * value / len(truth) for key, value in out.items()}


def class_distances(fitted: FeatureSwitchingClustering, truth: np.ndarray, n_classes: int
                    ) -> dict[str, np.ndarray]:
    """Eq. 3's two scaled distances, and their minimum taken pair by pair, averaged over the pairs of reference
    sequences of each two majority classes (within a class over its distinct pairs): (n_classes, n_classes) per
    modality, NaN where a class has too few sequences."""
    reference, da, dv = fitted.reference_distances()
    majority = sequence_class_table(truth, fitted.sequence_ids_).argmax(1)[reference]
    out = {}
    for name, D in (("min", np.minimum(da, dv)), ("audio", da), ("visual", dv)):
        A = np.full((n_classes, n_classes), np.nan)
        for a in range(n_classes):
            for b in range(n_classes):
                block = D[np.ix_(majority == a, majority == b)]
                if a == b:
                    block = block[~np.eye(len(block), dtype=bool)]
                if block.size:
                    A[a, b] = block.mean()
        out[name] = A
    return out


def segment_names(route: Route, named: np.ndarray, segments: list, classes: tuple[str, ...]) -> str:
    """Every segment as class/look/heading:ok or :X=<the class its largest cluster is named as>, from
    segment_labels.segment_errors' map and segments."""
    out = []
    for s, _, counts, _ in segments:
        seg, cls = route.segments[s], CLASS_LIBRARY[classes[route.segments[s].cls]]
        top = max(counts, key=counts.get)
        mark = "ok" if named[top] == seg.cls else "X=" + classes[named[top]]
        out.append(f"{cls.name}/{cls.looks[seg.look].name}/{seg.heading_deg:.0f}:{mark}")
    return " ".join(out)


def _mean_row(rows: list[dict[str, float]]) -> str:
    return " | ".join(f"{statistics.fmean(r[c] for r in rows):.1f}" if c in rows[0] else "-" for c in COLUMNS)


def main(roots: list[str], only: list[str] | None = None, settings: dict | None = None,
         show_segments: bool = False, show_class_distances: bool = False) -> None:
    names = list(only or SHIPPED)
    unknown = sorted(set(names) - set(CANDIDATES))
    if unknown:
        raise SystemExit(f"unknown candidates {unknown}; known: {list(CANDIDATES)}")
    candidates = {n: with_settings(CANDIDATES[n], settings, n) for n in names}
    if show_class_distances and all("consensus" in p for p in candidates.values()):
        print("(--class-distances: no single fit of eq. 3 among the candidates, nothing to print)")
    rows: dict[str, dict[str, list[dict[str, float]]]] = {}  # clustering -> scene -> runs
    header = " | ".join(COLUMNS)
    print(f"| run | kinds of frame (lag, window, stretch) | clustering | {header} |\n|---|---|---|"
          + "---|" * len(COLUMNS))
    for run, route in synthetic_runs(roots):
        dm = run.datamodule
        truth, k, seed = dm.labels("train"), dm.num_classes, int(run.cfg.seed)
        check_route_length(run.path, route, len(truth))
        half = round(float(run.cfg.data.features.window_s) * dm.scene.fps / 2)
        kinds = frame_kinds(route.frame_wheel_class, route.frame_camera_class, half)
        features = run_features(run, candidates.values())
        drives = drive_kwargs(dm.splits["train"].recording_ids)
        shares = ", ".join(f"{100 * kinds[kind].mean():.1f}" for kind in KINDS)
        fits = {AUDIO_KMEANS: FrameClustering(method="kmeans", feature_keys=["audio"], n_clusters=k,
                                              random_state=seed).fit(features)}
        for name, params in candidates.items():
            fits[name] = make(params, k, seed).fit(candidate_features(params, features), **drives)
        for name, fitted in fits.items():
            _, named, segments = segment_errors(route, truth, fitted.labels_, k)
            wrong = named[fitted.labels_] != truth
            row = {"nmi": nmi(truth, fitted.labels_), "misnamed": 100 * wrong.mean(),
                   **{kind: 100 * (wrong & kinds[kind]).mean() for kind in KINDS}}
            if isinstance(fitted, FeatureSwitchingClustering):
                row.update(stretch_by(fitted, truth, wrong & kinds["stretch"]))
            rows.setdefault(name, {}).setdefault(dm.scene.name, []).append(row)
            print(f"| {run.label} | {shares} | {name} | "
                  + " | ".join(f"{row[c]:.1f}" if c in row else "-" for c in COLUMNS) + " |", flush=True)
            if show_segments:
                print(f"    {segment_names(route, named, segments, dm.classes)}")
            if show_class_distances and isinstance(fitted, FeatureSwitchingClustering):
                for side, A in class_distances(fitted, truth, k).items():
                    print(f"    {side} distance, classes {', '.join(dm.classes)}: "
                          + "; ".join(" ".join(f"{v:.2f}" for v in line) for line in A))
    print(f"\n| clustering | scene | runs | {header} |\n|---|---|---|" + "---|" * len(COLUMNS))
    for name, scenes in rows.items():
        every = [r for runs in scenes.values() for r in runs]
        print(f"| {name} | all | {len(every)} | {_mean_row(every)} |")
        if len(scenes) > 1:
            for scene, runs in scenes.items():
                print(f"| {name} | {scene} | {len(runs)} | {_mean_row(runs)} |")


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("roots", nargs="+")
    ap.add_argument("--only", nargs="+", default=None, help=f"candidate names (default: {list(SHIPPED)})")
    ap.add_argument("--set", nargs="+", default=[], metavar="KEY=VALUE",
                    help="member parameters set in every candidate (values read as YAML); "
                         "consensus.<name>=VALUE sets a consensus's own")
    ap.add_argument("--segments", action="store_true", help="name every segment of the route")
    ap.add_argument("--class-distances", action="store_true",
                    help="for one fit of eq. 3, its scaled distances averaged over each two classes' sequence pairs")
    args = ap.parse_args()
    main(args.roots, args.only, overrides(args.set), args.segments, args.class_distances)
