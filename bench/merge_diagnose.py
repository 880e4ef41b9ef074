"""Where the merge (eq. 3 + agglomerative) goes wrong, and which modality decides it, on finished runs' latents.

    .venv/bin/python bench/merge_diagnose.py <run or multirun dir> [...] [--clusterer ours] [--visual-keys ...]

For every run below the given directories (checkpoints/representation.ckpt of an AudioVisualVAE run and its
metrics.json), encodes the train split, fits ``--clusterer`` (a FeatureSwitchingClustering baseline of
conf/train.yaml such as ``ours``, today's experiment=ours, or the consensus ``ours_plus``, whose row is the mean
over its members, each one eq. 3 fit, beside the consensus's own NMI ``consensus_nmi``; or ``run``, the default:
the run's own clustering, as its metrics.json records it) and, on its sequences (each labelled by its majority
ground-truth class; pairs weighted by frames x frames), prints:

* how well each distance separates same-class from different-class sequence pairs (weighted ROC AUC): audio,
  visual, eq. 3's min, the Euclidean combination sqrt(da^2 + dv^2) and the max, each on the fit's scaled
  distances;
* of the different-class pairs that end in one cluster (wrong merges) and the same-class pairs that end in two
  (wrong splits), the share whose eq. 3 minimum is the visual distance (the rest: audio decides);
* the NMI of the same agglomeration on those sequences with each distance in eq. 3's place, next to the
  sequence ceiling (the best any merge of them can reach);
* how much terrain each representation keeps on those sequences (``nn_<key>``): the frame-weighted share of
  sequences whose nearest sequence from another stretch of ground truth (Euclidean, on sequence means of
  z_audio, z_visual, the frames' colour and texture statistics ``image_stats``, each standardised) has the same
  majority class. A merge has to join stretches that a representation whose neighbours are of other terrains
  cannot tell apart.

Ground truth is used only to score; it is the development tool for issue 8 (use development scene seeds).
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

import numpy as np
from hydra.utils import instantiate
from omegaconf import OmegaConf
from sklearn.base import clone
from scipy.spatial.distance import cdist
from sklearn.metrics import roc_auc_score

from terrain.clustering import (ConsensusClustering, FeatureSwitchingClustering, agglomerate, combine_distances,
                                merge_errors, nmi,
                                sequence_ceiling_nmi, sequence_ids, sequence_means)
from terrain.clustering.affinity import standardise
from terrain.clustering.diagnostics import sequence_class_table

from finished_runs import finished_runs  # bench/

RULES = ("audio", "visual", "min", "euclid", "max")
NN_KEYS = ("audio", "visual", "image_stats")


def combine(da: np.ndarray, dv: np.ndarray, rule: str) -> np.ndarray:
    return {"audio": da, "visual": dv, "min": combine_distances(da, dv, switching=True),
            "euclid": combine_distances(da, dv, switching=False),
            "max": np.maximum(da, dv)}[rule]


def nearest_neighbour_agreement(features: np.ndarray, ids: np.ndarray, majority: np.ndarray,
                                stretch: np.ndarray) -> float:
    """Frame-weighted share of sequences whose nearest sequence mean from another stretch of ground truth has the
    same majority class (%). Sequences of one stretch are left out as neighbours: they share its lighting and
    surface, so they would be found alike even by a representation that cannot recognise the terrain elsewhere,
    which is what the merge must do."""
    means = sequence_means(standardise(features), ids)
    d = cdist(means, means)
    d[stretch[:, None] == stretch[None, :]] = np.inf
    frames = np.bincount(ids)
    found = np.isfinite(d).any(1)
    if not found.any():  # one stretch of ground truth: no neighbour from another
        return float("nan")
    hit = majority[d.argmin(1)] == majority
    return 100 * float((frames * hit)[found].sum() / frames[found].sum())


def diagnose(fitted: FeatureSwitchingClustering, labels_true: np.ndarray, k: int,
             features: dict[str, np.ndarray], drives: np.ndarray | None = None) -> dict:
    ids = fitted.sequence_ids_
    rows, da, dv = fitted.reference_distances()  # eq. 3's two scaled distances, as the fit combined them
    counts = np.bincount(ids)
    every = sequence_class_table(labels_true, ids).argmax(1)  # each sequence's majority class
    majority, frames = every[rows], counts[rows]
    iu = np.triu_indices(len(rows), k=1)
    same = (majority[:, None] == majority[None, :])[iu]
    weight = (frames[:, None] * frames[None, :]).astype(float)[iu]
    out: dict = {"sequences": len(counts), "ceiling": sequence_ceiling_nmi(labels_true, ids)}
    for rule in RULES:
        d = combine(da, dv, rule)
        if not np.isfinite(d).all():  # a modality kept out of eq. 3 (deciders) has no distances to compare
            out[f"auc_{rule}"] = out[f"nmi_{rule}"] = float("nan")
            continue
        out[f"auc_{rule}"] = 100 * roc_auc_score(same, -d[iu], sample_weight=weight) if 0 < same.sum() < len(same) \
            else float("nan")
        if len(rows) == len(counts):  # every sequence in the matrix: the same agglomeration with this distance
            seq = agglomerate(d, k, fitted.linkage, frames, fitted.max_clusters, fitted.min_cluster_share)
            out[f"nmi_{rule}"] = nmi(labels_true, seq[ids])
        else:
            out[f"nmi_{rule}"] = float("nan")
    # the ground-truth stretch (run of one class, within a drive) holding most of each sequence's frames
    stretches = sequence_ids(labels_true, drives)
    held = np.zeros((len(counts), int(stretches.max()) + 1))
    np.add.at(held, (ids, stretches), 1)
    for key in NN_KEYS:
        out[f"nn_{key}"] = nearest_neighbour_agreement(features[key], ids, every, held.argmax(1))
    out.update(merge_errors(labels_true, ids, fitted.sequence_labels_, da, dv, rows))
    out["visual_share_w"] = float((weight * (dv < da)[iu]).sum() / weight.sum())  # weighted, unlike the logged one
    return out


def member_mean(each: list[dict]) -> dict:
    """A consensus's row: its members' mean, each member one eq. 3 fit. A share of wrong pairs decided by vision
    is pooled over the members' wrong pairs (weighted by each member's ``wrong_*_pairs``; a member without such
    pairs has none to share)."""
    out = {}
    for c in each[0]:
        if c.endswith("_visual_share") and c != "visual_share_w":
            pairs = np.array([x[c.replace("_visual_share", "_pairs")] for x in each])
            share = np.array([x[c] for x in each])
            kept = pairs > 0
            out[c] = float((pairs[kept] * share[kept]).sum() / pairs[kept].sum()) if kept.any() else float("nan")
        else:
            out[c] = statistics.fmean(x[c] for x in each)
    return out


def main(roots: list[str], clusterer: str, visual_keys: list[str] | None = None) -> None:
    baselines = OmegaConf.load(Path(__file__).resolve().parents[1] / "conf" / "train.yaml").baselines
    rows = []
    for finished in finished_runs(roots):
        run, cfg, dm = finished.path, finished.cfg, finished.datamodule
        features = finished.train_features()
        k, y = dm.num_classes, dm.labels("train")
        if clusterer == "run":
            est = instantiate(cfg.clustering, _convert_="all", n_clusters=k)
        else:
            est = instantiate(baselines[clusterer], _convert_="all", n_clusters=k, random_state=int(cfg.seed))
        consensus = isinstance(est, ConsensusClustering)
        if not isinstance(est, FeatureSwitchingClustering) and not consensus:
            raise SystemExit(f"merge_diagnose explains eq. 3 fits; --clusterer {clusterer} on run {run} is a "
                             f"{type(est).__name__}: pass a FeatureSwitchingClustering baseline of conf/train.yaml "
                             "or a consensus of them")
        if visual_keys:
            if consensus:
                est.set_params(estimator=est.estimator.set_params(visual_keys=visual_keys))
            else:
                est.set_params(visual_keys=visual_keys)
        drives = dm.splits["train"].recording_ids  # as the run's own clustering: sequences stay in a drive
        several = drives is not None and len(np.unique(drives)) > 1
        fitted = clone(est).fit(features, recording_ids=drives if several else None)
        if consensus:
            each = [{"nmi": nmi(y, m.labels_), **diagnose(m, y, k, features, drives if several else None)}
                    for m in fitted.members_]
            r = {"run": f"{dm.scene.name} s{cfg.seed} ({len(each)} members)",
                 "consensus_nmi": nmi(y, fitted.labels_), **member_mean(each)}
        else:
            r = {"run": f"{dm.scene.name} s{cfg.seed}", "nmi": nmi(y, fitted.labels_),
                 **diagnose(fitted, y, k, features, drives if several else None)}
        rows.append(r)
        print(json.dumps({k2: (round(v, 3) if isinstance(v, float) else v) for k2, v in r.items()}), flush=True)
    cols = (["nmi"] + (["consensus_nmi"] if any("consensus_nmi" in x for x in rows) else []) + ["ceiling"]
            + [f"nmi_{r}" for r in RULES] + [f"auc_{r}" for r in RULES] + [f"nn_{key}" for key in NN_KEYS]
            + ["visual_share_w", "wrong_merge_pairs", "wrong_merge_visual_share", "wrong_split_pairs",
               "wrong_split_visual_share"])
    print(f"\nclusterer {clusterer}; nmi_<rule>: the same sequences agglomerated on that distance; auc_<rule>: "
          "same- vs different-class sequence pairs; nn_<key>: sequences whose nearest sequence from another stretch "
          "(on that key) is of their class, frame-weighted; shares weighted by frames x frames (visual_share_w: all pairs)\n")
    print("| run | " + " | ".join(cols) + " |\n|---|" + "---|" * len(cols))
    if not rows:
        raise SystemExit(f"no runs with checkpoints/representation.ckpt below {roots}")
    # a mean over the runs where the value exists (NaN: no such pair, or more sequences than eq. 3's matrix holds)
    rows = [{c: float("nan") for c in cols} | x for x in rows]  # consensus_nmi: only a consensus's rows have it
    mean = {c: statistics.fmean(v) if (v := [x[c] for x in rows if not np.isnan(x[c])]) else float("nan")
            for c in cols}
    missing = {c: len(rows) - sum(not np.isnan(x[c]) for x in rows) for c in cols}
    if any(missing.values()):
        print(f"(the mean leaves out NaN entries: {', '.join(f'{c} {n}' for c, n in missing.items() if n)})")
    for r in rows + [{"run": "**mean**", **mean}]:
        print(f"| {r['run']} | " + " | ".join(f"{r[c]:.2f}" if c.endswith(("_pairs", "visual_share", "_w"))
                                              else f"{r[c]:.1f}" for c in cols) + " |")


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("roots", nargs="+")
    ap.add_argument("--clusterer", default="run", help="'run' (the run's own clustering), a "
                    "FeatureSwitchingClustering baseline of conf/train.yaml (e.g. ours: today's experiment=ours) or "
                    "the consensus ours_plus (each member diagnosed; the row is their mean)")
    ap.add_argument("--visual-keys", nargs="+", default=None,
                    help="replace the clusterer's visual_keys (e.g. visual image_stats)")
    args = ap.parse_args()
    main(args.roots, args.clusterer, args.visual_keys)
