"""What eq. 3 can do with pure sequences: the ground truth's runs of a finished run's train split as the sequences.

    .venv/bin/python bench/true_runs.py <run or multirun dir> [...] [--pairs]

For every run below the given directories (as bench/select_variant.py reads them), encodes the train split,
takes each maximal run of one true class (within a drive) as a sequence, and averages over it the audio side
(z_audio, or the MFCCs where the run logged that its audio fallback replaced it; shifted by the run's logged
camera-wheel lag) and the visual side of `ours_plus`'s members (z_visual and the image
statistics, joined as the estimator joins them). Each side's distance matrix between the runs is divided by its
median (the members' `scale: median`). Per run it prints the NMI of average linkage into the scene's class count
under each combination of the two distances: the power mean ((da^p + dv^p) / 2)^(1/p) for p in POWERS, where
p = -inf is eq. 3's minimum, p = 1 the mean and p = 2 close to the paper's concatenation ("w/o feature
switching"), and under each side's distance alone; then each column's mean over the runs.

This merge is simpler than the estimator's (no share bound, anchors or gate): its min column is the logged `cluster/true_run_merge_nmi` of `ours_plus`
(terrain.clustering.true_run_merge_nmi) where those do not bind, and lets the rule be varied.
``--pairs`` also prints both sides' distance matrices between the runs, each run named by its class and, on a
synthetic scene, by the look and heading of the route segment that covers most of it: which modality calls two
runs of different terrains alike. Ground truth only scores and names: a development tool for issue 8.
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np
from scipy.cluster.hierarchy import cut_tree, linkage
from scipy.spatial.distance import squareform

from terrain.clustering import nmi, pairwise_distances, sequence_ids, sequence_means, shift_earlier
from terrain.clustering.estimators import joined
from terrain.clustering.sequences import recording_blocks
from terrain.synthetic import split_route
from terrain.synthetic.library import CLASS_LIBRARY

from finished_runs import finished_runs  # bench/

POWERS = (-np.inf, -8.0, -4.0, -2.0, -1.0, 1.0, 2.0)


def power_mean(da: np.ndarray, dv: np.ndarray, p: float) -> np.ndarray:
    """((da^p + dv^p) / 2)^(1/p) elementwise; p = -inf is the minimum (eq. 3), where a zero distance stays 0.

    >>> power_mean(np.array([1.0, 0.0]), np.array([3.0, 2.0]), -np.inf).tolist()
    [1.0, 0.0]
    >>> power_mean(np.array([1.0]), np.array([3.0]), 1.0).tolist()
    [2.0]
    """
    if p == -np.inf:
        return np.minimum(da, dv)
    if p < 0:  # a zero distance makes the mean 0, as the minimum does
        with np.errstate(divide="ignore"):
            return np.where((da == 0) | (dv == 0), 0.0, ((da ** p + dv ** p) / 2) ** (1 / p))
    return ((da ** p + dv ** p) / 2) ** (1 / p)


def true_run_sides(features: dict[str, np.ndarray], truth: np.ndarray, lag: int,
                   recording_ids: np.ndarray | None, audio_key: str = "audio"
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The runs' ids per frame and the two sides' median-scaled distance matrices between the runs (the audio side
    read from ``features[audio_key]``: "mfcc" where the audio fallback replaced z_audio)."""
    blocks = recording_blocks(recording_ids, len(truth))
    za = np.concatenate([shift_earlier(features[audio_key][b], lag) for b in blocks])
    zv = joined([features["visual"], features["image_stats"]])
    ids = sequence_ids(truth, recording_ids)
    return (ids, pairwise_distances(sequence_means(za, ids), "median"),
            pairwise_distances(sequence_means(zv, ids), "median"))


VISUAL_RULES = ("joined", "z_visual", "image_stats", "max", "mean", "three-way min")


def visual_rule_scores(features: dict[str, np.ndarray], truth: np.ndarray, ids: np.ndarray, da: np.ndarray,
                       dj: np.ndarray, k: int) -> dict[str, float]:
    """NMI (x100) of average linkage of the true runs into k clusters under min(audio, visual), for each way in
    VISUAL_RULES of making the visual distance from z_visual's and the image statistics' (each median-scaled
    alone; "joined" is the members' side ``dj``, both standardised and concatenated before one distance;
    "three-way min" lets either descriptor call a pair alike: min(audio, z_visual, statistics)). ``ids``, ``da``
    and ``dj`` are :func:`true_run_sides`'s."""
    dz, ds = (pairwise_distances(sequence_means(joined([features[key]]), ids), "median")
              for key in ("visual", "image_stats"))
    visual = {"joined": dj, "z_visual": dz, "image_stats": ds, "max": np.maximum(dz, ds), "mean": (dz + ds) / 2,
              "three-way min": np.minimum(dz, ds)}
    return {name: _average_linkage_nmi(np.minimum(da, visual[name]), k, ids, truth) for name in VISUAL_RULES}


def _average_linkage_nmi(d: np.ndarray, k: int, ids: np.ndarray, truth: np.ndarray) -> float:
    d = d.copy()
    np.fill_diagonal(d, 0.0)
    labels = cut_tree(linkage(squareform(d, checks=False), "average"), n_clusters=min(k, len(d))).ravel()
    return nmi(truth, labels[ids])


VETO_THRESHOLDS = (0.9, 1.0, 1.1, 1.25, 1.5)


def veto_distance(da: np.ndarray, dv: np.ndarray, tau: float) -> np.ndarray:
    """min(da, dv), except where max(da, dv) >= tau: there the maximum (a modality that calls a pair as far apart
    as a typical pair vetoes the other's "alike").

    >>> veto_distance(np.array([0.1, 0.1, 0.5]), np.array([1.2, 0.8, 0.3]), 1.0).tolist()
    [1.2, 0.1, 0.3]
    """
    return np.where(np.maximum(da, dv) >= tau, np.maximum(da, dv), np.minimum(da, dv))


def veto_scores(truth: np.ndarray, ids: np.ndarray, da: np.ndarray, dv: np.ndarray, k: int) -> dict[str, float]:
    """NMI (x100) of average linkage of the runs into k clusters under eq. 3's minimum ("min") and under
    :func:`veto_distance` for each tau in VETO_THRESHOLDS ("veto <tau>")."""
    rules = {"min": np.minimum(da, dv), **{f"veto {t:g}": veto_distance(da, dv, t) for t in VETO_THRESHOLDS}}
    return {name: _average_linkage_nmi(d, k, ids, truth) for name, d in rules.items()}


def run_audio_key(logged: dict) -> str:
    """The audio side a run's eq. 3 read, from its logged ``cluster`` metrics: the MFCCs where its audio fallback
    replaced z_audio (``audio_fallback`` logged as 1), else z_audio (also where the key is absent).

    >>> run_audio_key({"audio_fallback": 1.0}), run_audio_key({"audio_fallback": 0.0}), run_audio_key({})
    ('mfcc', 'audio', 'audio')
    """
    return "mfcc" if logged.get("audio_fallback") else "audio"


def rule_name(p: float) -> str:
    return "min" if p == -np.inf else f"p={p:g}"


def merge_scores(truth: np.ndarray, ids: np.ndarray, da: np.ndarray, dv: np.ndarray, k: int) -> dict[str, float]:
    """NMI (x100) of average linkage of the runs into k clusters under each rule in POWERS (by rule_name), and
    under each side's distance alone ("audio", "visual")."""
    scores = {}
    rules = {**{rule_name(p): lambda p=p: power_mean(da, dv, p) for p in POWERS},
             "audio": lambda: da.copy(), "visual": lambda: dv.copy()}
    for name, rule in rules.items():
        scores[name] = _average_linkage_nmi(rule(), k, ids, truth)
    return scores


def run_names(run, truth: np.ndarray, ids: np.ndarray) -> list[str]:
    """Each run's class, and on a synthetic scene the look and heading of the route segment covering most of it."""
    dm = run.datamodule
    route = split_route(dm.scene.root, "train")
    names = []
    for s in range(int(ids.max()) + 1):
        at = ids == s
        cls = dm.classes[int(truth[at][0])]
        if route is None:
            names.append(f"{s}:{cls}")
            continue
        seg = route.segments[int(np.bincount(route.frame_camera_segment[at]).argmax())]
        names.append(f"{s}:{cls}/{CLASS_LIBRARY[cls].looks[seg.look].name}/{seg.heading_deg:.0f}")
    return names


def main(roots: list[str], pairs: bool = False, visual_rules: bool = False, veto: bool = False) -> None:
    totals: dict[str, list[float]] = {}
    for run in finished_runs(roots):
        dm = run.datamodule
        truth = dm.labels("train")
        recordings = dm.splits["train"].recording_ids
        logged = run.metrics["cluster"]
        lag, audio_key = int(logged.get("lag_frames", 0)), run_audio_key(logged)
        features = run.train_features()
        ids, da, dv = true_run_sides(features, truth, lag, recordings, audio_key)
        if visual_rules:
            scores = visual_rule_scores(features, truth, ids, da, dv, dm.num_classes)
        elif veto:
            scores = veto_scores(truth, ids, da, dv, dm.num_classes)
        else:
            scores = merge_scores(truth, ids, da, dv, dm.num_classes)
        if not totals:
            print("| run | runs | " + " | ".join(scores) + " |\n|---|---|" + "---|" * len(scores))
        for name, v in scores.items():
            totals.setdefault(name, []).append(v)
        print(f"| {run.label} | {len(da)} | " + " | ".join(f"{v:.1f}" for v in scores.values()) + " |", flush=True)
        if pairs:
            names = run_names(run, truth, ids)
            for side, d in (("audio", da), ("visual", dv)):
                print(f"    {side} (median-scaled distance between the true runs)")
                for name, row in zip(names, d):
                    print(f"      {name[:34]:34s} " + " ".join(f"{v:5.2f}" for v in row))
    print("| **mean** | | " + " | ".join(f"{statistics.fmean(v):.1f}" for v in totals.values()) + " |")


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("roots", nargs="+")
    ap.add_argument("--pairs", action="store_true", help="print both sides' distances between the true runs")
    ap.add_argument("--visual-rules", action="store_true",
                    help="score eq. 3's minimum with the visual side made in each way of VISUAL_RULES instead")
    ap.add_argument("--veto", action="store_true",
                    help="score eq. 3's minimum with a veto at each tau of VETO_THRESHOLDS instead")
    args = ap.parse_args()
    if args.visual_rules and args.veto:
        ap.error("--visual-rules and --veto print different tables: give one")
    main(args.roots, args.pairs, args.visual_rules, args.veto)
