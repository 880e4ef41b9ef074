"""Which measure of cluster structure says how much terrain a modality holds: the silhouette or restart agreement.

    .venv/bin/python bench/structure_measures.py <run or multirun dir> [...]

`ours_plus` keeps a modality from deciding eq. 3 when its frames have much less cluster structure than the other's
(terrain.clustering.FeatureSwitchingClustering, ``deciders="auto"``), measured without labels by the K-means
silhouette. A silhouette measures how separable some K groups are, not whether they are terrain (docs/RESULTS.md,
"The gate's measure"). This compares it with the agreement of K-means fits from different starts
(terrain.clustering.structure, ``measure="agreement"``) on finished runs: for every run and modality, on the frames
the gate measures (z_audio; z_visual beside the image statistics, each standardised), both measures and the NMI of
K-means (as the ``*_kmeans`` baselines run it) against the terrain the modality senses (under the wheel for the
microphone on a synthetic scene, else the camera's labels). Then, over all runs, each measure's rank correlation
with that NMI, and on how many runs each measure orders the two modalities as their NMI does. Labels score only.
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy.stats import spearmanr

from terrain.clustering import FrameClustering, nmi
from terrain.clustering.affinity import standardise
from terrain.clustering.structure import cluster_structure, deciders_by_structure
from terrain.synthetic import split_route

from finished_runs import finished_runs  # bench/

MEASURES = ("silhouette", "agreement")
MODALITIES = ("audio", "visual")


def gate_frames(features: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """What the gate measures: z_audio, and z_visual beside the image statistics (each standardised, as
    FeatureSwitchingClustering joins its visual descriptors) where the run has them."""
    visual = [features[k] for k in ("visual", "image_stats") if k in features]
    return {"audio": features["audio"],
            "visual": visual[0] if len(visual) == 1 else np.hstack([standardise(v) for v in visual])}


def run_scores(frames: dict[str, np.ndarray], terrain: dict[str, np.ndarray], n_classes: int,
               seed: int) -> dict[str, float]:
    """Per modality: each measure and K-means' NMI against the terrain it senses (keys '<modality>_<name>')."""
    out = {}
    for key in MODALITIES:
        for measure in MEASURES:
            out[f"{key}_{measure}"] = cluster_structure(frames[key], n_classes, seed, measure=measure)
        labels = FrameClustering("kmeans", [key], n_classes, random_state=seed).fit_predict(
            {key: np.asarray(frames[key], dtype=np.float32)})
        out[f"{key}_kmeans_nmi"] = nmi(terrain[key], labels)
    return out


def gate_of(audio: float | None, visual: float | None, clustering) -> str:
    """Which modalities decided eq. 3 in the run: the estimator's rule on the structure the run logged."""
    estimator = clustering.get("estimator", clustering)
    if estimator.get("deciders") != "auto" or audio is None or visual is None:
        return str(estimator.get("deciders", "both"))
    return deciders_by_structure({"audio": audio, "visual": visual}, estimator["min_structure_ratio"],
                                 estimator.get("structure_floor"))


def summary(rows: list[dict[str, float]]) -> list[str]:
    """Each measure's rank correlation with K-means' NMI over every (run, modality), and the runs on which it
    orders the two modalities as their NMI does."""
    nmis = [r[f"{k}_kmeans_nmi"] for r in rows for k in MODALITIES]
    lines = []
    for measure in MEASURES:
        values = [r[f"{k}_{measure}"] for r in rows for k in MODALITIES]
        same_order = sum((r[f"visual_{measure}"] > r[f"audio_{measure}"])
                         == (r["visual_kmeans_nmi"] > r["audio_kmeans_nmi"]) for r in rows)
        rho = spearmanr(values, nmis).statistic if len(rows) > 1 else float("nan")
        lines.append(f"- {measure}: rank correlation with K-means' terrain NMI {rho:+.2f} over {len(values)} "
                     f"(run, modality); orders the two modalities as their NMI does on {same_order} of {len(rows)} "
                     "runs")
    return lines


def main(roots: list[str]) -> None:
    columns = [f"{k}_{m}" for m in (*MEASURES, "kmeans_nmi") for k in MODALITIES]
    print("| run | " + " | ".join(columns) + " | ours_plus nmi | gate |\n|---|" + "---|" * (len(columns) + 2))
    rows = []
    for run in finished_runs(roots):
        dm, seed = run.datamodule, int(run.cfg.seed)
        labels = dm.labels("train")
        route = split_route(dm.scene.root, "train")
        heard = route.frame_wheel_class if route is not None else labels
        row = run_scores(gate_frames(run.train_features()), {"audio": heard, "visual": labels}, dm.num_classes,
                         seed)
        rows.append(row)
        cluster = run.metrics["cluster"]
        gate = gate_of(cluster.get("structure_audio"), cluster.get("structure_visual"), run.cfg.clustering)
        scene_seed = dm.scene.root.name.rsplit("_", 1)[-1]  # synthetic_scene_dir names end in seed<N>
        print(f"| {dm.scene.name} {scene_seed} s{seed} | "
              + " | ".join(f"{row[c]:.2f}" if "kmeans" not in c else f"{row[c]:.1f}" for c in columns)
              + f" | {cluster['nmi']:.1f} | {gate} |", flush=True)
    print()
    print("\n".join(summary(rows)))


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("roots", nargs="+")
    main(ap.parse_args().roots)
