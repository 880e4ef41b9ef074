"""Where a clustering names frames wrong on a synthetic route, by what the frame's sound was: the camera-wheel
lag, the MFCC window across a change of terrain, or a terrain's own stretch; and, for one fit of eq. 3, which
modality put a misnamed stretch's sequence with another terrain.

    .venv/bin/python bench/error_kinds.py <run or multirun dir> [...] [--only NAME ...] [--set KEY=VALUE ...]
        [--segments]

For every run below the given directories (as bench/select_variant.py reads them), encodes the train split once
and fits each candidate (select_variant's CANDIDATES; default the shipped ``ours`` and ``ours_plus``) and audio
K-means on z_audio (the frame baseline ``ours`` loses to on the ``paper`` scenes). A frame is *misnamed* where its
cluster's Hungarian class (terrain.clustering.HungarianMap) is another than the camera's label. Misnamed frames,
as % of the split's frames, are of three kinds:

* ``lag``: the wheel is still on another class than the camera shows (the frame's sound is the other terrain's;
  what lag compensation is for);
* ``window``: else within half the MFCC window (``data.features.window_s``) of a change of the wheel's class
  (the window hears both terrains);
* ``stretch``: the rest, a terrain's own sound and sight named as another.

For a single fit of eq. 3 (not a consensus) the stretch errors are split by the modality whose distance was
eq. 3's minimum between the misnamed frame's sequence and its nearest sequence of another majority class in the
same cluster (``by_audio``, ``by_visual``; ``alone``: no such sequence, the cluster holds only its own class:
another cluster took the class's name). Sequences beyond ``max_sequences`` are in no matrix of eq. 3 and in
none of the three (none on the scenes of docs/RESULTS.md). ``one_seq_clusters``: the share of frames in clusters of one sequence.

``--segments`` names every segment of the route (class/look/heading: ``ok`` or the class its largest cluster is
named as). ``--class-distances`` prints, for a single fit of eq. 3, its two scaled distances and their minimum
averaged over the sequence pairs of each two majority classes (rows of the class-by-class matrix after ";"):
whether a modality puts two classes as near as a class's own sequences are to each other. Ground truth and the route only score: a development tool for issue 8.
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np

from terrain.callbacks.pseudo_labels import drive_kwargs
from terrain.clustering import FeatureSwitchingClustering, FrameClustering, HungarianMap, nmi
from terrain.synthetic import Route
from terrain.synthetic.library import CLASS_LIBRARY

from finished_runs import synthetic_runs  # bench/
from select_variant import CANDIDATES, candidate_features, make, overrides, with_settings

DEFAULT = ("median x4", "consensus x4,6,8 joint share0.05 stats lag deciders floor0.25 anchor30 fallback50")
AUDIO_KMEANS = "audio kmeans"
KINDS = ("lag", "window", "stretch")
SPLIT = ("by_audio", "by_visual", "alone", "one_seq_clusters")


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


def misnamed(truth: np.ndarray, labels: np.ndarray, n_classes: int) -> np.ndarray:
    return HungarianMap().fit(truth, labels, n_classes).transform(labels) != truth


def stretch_split(fitted: FeatureSwitchingClustering, truth: np.ndarray, wrong_stretch: np.ndarray,
                  n_classes: int) -> dict[str, float]:
    """SPLIT for one fit of eq. 3, as % of the frames."""
    sid, lab = fitted.sequence_ids_, fitted.sequence_labels_
    table = np.zeros((sid.max() + 1, n_classes))
    np.add.at(table, (sid, truth), 1)
    major = table.argmax(1)
    reference, da, dv = fitted.reference_distances()  # eq. 3's scaled distances between these sequences
    at = np.full(len(lab), -1)
    at[reference] = np.arange(len(reference))
    split = dict.fromkeys(SPLIT, 0.0)
    for s in np.unique(sid[wrong_stretch]):
        if at[s] < 0:  # beyond max_sequences: in no matrix of eq. 3 (joined to its nearest cluster afterwards)
            continue
        frames = int((sid[wrong_stretch] == s).sum())
        mates = reference[(lab[reference] == lab[s]) & (major[reference] != major[s])]
        if not len(mates):
            split["alone"] += frames
            continue
        i, j = at[s], at[mates]
        nearest = j[np.argmin(np.minimum(da[i, j], dv[i, j]))]
        split["by_audio" if da[i, nearest] <= dv[i, nearest] else "by_visual"] += frames
    single = [c for c in range(lab.max() + 1) if (lab == c).sum() == 1]
    split["one_seq_clusters"] = float(np.isin(fitted.labels_, single).sum())
    return {key: 100 * value / len(truth) for key, value in split.items()}


def class_distances(fitted: FeatureSwitchingClustering, truth: np.ndarray, n_classes: int
                    ) -> dict[str, np.ndarray]:
    """Eq. 3's two scaled distances (and their minimum) averaged over the pairs of reference sequences of each
    two majority classes (within a class over its distinct pairs): (n_classes, n_classes) per modality, NaN
    where a class has too few sequences."""
    sid = fitted.sequence_ids_
    table = np.zeros((sid.max() + 1, n_classes))
    np.add.at(table, (sid, truth), 1)
    reference, da, dv = fitted.reference_distances()
    major = table.argmax(1)[reference]
    out = {}
    for name, D in (("min", np.minimum(da, dv)), ("audio", da), ("visual", dv)):
        A = np.full((n_classes, n_classes), np.nan)
        for a in range(n_classes):
            for b in range(n_classes):
                block = D[np.ix_(major == a, major == b)]
                if a == b:
                    block = block[~np.eye(len(block), dtype=bool)]
                if block.size:
                    A[a, b] = block.mean()
        out[name] = A
    return out


def segment_names(route: Route, truth: np.ndarray, labels: np.ndarray, classes: tuple[str, ...]) -> str:
    """Every segment as class/look/heading:ok or :X=<the class its largest cluster is named as>."""
    named = HungarianMap().fit(truth, labels, len(classes)).mapping_
    segment = route.frame_camera_segment
    out = []
    for s in np.unique(segment):
        seg, cls = route.segments[s], CLASS_LIBRARY[classes[route.segments[s].cls]]
        top = np.bincount(labels[segment == s]).argmax()
        mark = "ok" if named[top] == seg.cls else "X=" + classes[named[top]]
        out.append(f"{cls.name}/{cls.looks[seg.look].name}/{seg.heading_deg:.0f}:{mark}")
    return " ".join(out)


def main(roots: list[str], only: list[str] | None = None, settings: dict | None = None,
         show_segments: bool = False, show_class_distances: bool = False) -> None:
    names = list(only or DEFAULT)
    unknown = sorted(set(names) - set(CANDIDATES))
    if unknown:
        raise SystemExit(f"unknown candidates {unknown}; known: {list(CANDIDATES)}")
    candidates = {n: with_settings(CANDIDATES[n], settings) for n in names}
    rows: dict[str, list[dict[str, float]]] = {}
    print("| run | kinds of frame (lag, window, stretch) | clustering | nmi | misnamed | lag | window | stretch | "
          + " | ".join(SPLIT) + " |\n|---|---|---|---|---|---|---|---|" + "---|" * len(SPLIT))
    for run, route in synthetic_runs(roots):
        dm = run.datamodule
        truth, k, seed = dm.labels("train"), dm.num_classes, int(run.cfg.seed)
        half = round(float(run.cfg.data.features.window_s) * dm.scene.fps / 2)
        kinds = frame_kinds(route.frame_wheel_class, route.frame_camera_class, half)
        features = run.train_features()
        drives = drive_kwargs(dm.splits["train"].recording_ids)
        shares = ", ".join(f"{100 * kinds[kind].mean():.1f}" for kind in KINDS)
        fits = {AUDIO_KMEANS: FrameClustering(method="kmeans", feature_keys=["audio"], n_clusters=k,
                                              random_state=seed).fit(features)}
        for name, params in candidates.items():
            fits[name] = make(params, k, seed).fit(candidate_features(params, features), **drives)
        for name, fitted in fits.items():
            wrong = misnamed(truth, fitted.labels_, k)
            row = {"nmi": nmi(truth, fitted.labels_), "misnamed": 100 * wrong.mean(),
                   **{kind: 100 * (wrong & kinds[kind]).mean() for kind in KINDS}}
            if isinstance(fitted, FeatureSwitchingClustering):
                row.update(stretch_split(fitted, truth, wrong & kinds["stretch"], k))
            rows.setdefault(name, []).append(row)
            print(f"| {run.label} | {shares} | {name} | "
                  + " | ".join(f"{row[c]:.1f}" if c in row else "-" for c in ("nmi", "misnamed", *KINDS, *SPLIT))
                  + " |", flush=True)
            if show_segments:
                print(f"    {segment_names(route, truth, fitted.labels_, dm.classes)}")
            if show_class_distances and isinstance(fitted, FeatureSwitchingClustering):
                for side, A in class_distances(fitted, truth, k).items():
                    print(f"    {side} distance, classes {', '.join(dm.classes)}: "
                          + "; ".join(" ".join(f"{v:.2f}" for v in row) for row in A))
    print("\n| clustering | runs | nmi | misnamed | lag | window | stretch | " + " | ".join(SPLIT)
          + " |\n|---|---|---|---|---|---|---|" + "---|" * len(SPLIT))
    for name, each in rows.items():
        cells = [f"{statistics.fmean(r[c] for r in each):.1f}" if c in each[0] else "-"
                 for c in ("nmi", "misnamed", *KINDS, *SPLIT)]
        print(f"| {name} | {len(each)} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("roots", nargs="+")
    ap.add_argument("--only", nargs="+", default=None, help=f"candidate names (default: {list(DEFAULT)})")
    ap.add_argument("--set", nargs="+", default=[], metavar="KEY=VALUE",
                    help="member parameters set in every candidate (values read as YAML); "
                         "consensus.<name>=VALUE sets a consensus's own")
    ap.add_argument("--segments", action="store_true", help="name every segment of the route")
    ap.add_argument("--class-distances", action="store_true",
                    help="for one fit of eq. 3, its scaled distances averaged over the sequence pairs of each two classes")
    args = ap.parse_args()
    main(args.roots, args.only, overrides(args.set), args.segments, args.class_distances)
