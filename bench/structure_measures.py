"""Which measure of cluster structure says how much terrain a modality holds: the silhouette or restart agreement.

    .venv/bin/python bench/structure_measures.py <run or multirun dir> [...]

`ours_plus` keeps a modality from deciding eq. 3 when its frames have much less cluster structure than the other's
(terrain.clustering.FeatureSwitchingClustering, ``deciders="auto"``), measured without labels by the K-means
silhouette. A silhouette measures how separable some K groups are, not whether they are terrain (docs/RESULTS.md,
"The gate's measure"). This compares it with the agreement of K-means fits from different starts
(terrain.clustering.structure, ``measure="agreement"``) on finished runs: for every run and modality, on the frames
the gate measures (the run's audio side, z_audio unless its ``audio_keys`` say otherwise or its fit fell back to
``audio_fallback_keys`` (``cluster/audio_fallback``), shifted by the run's camera-wheel lag; the run's visual
descriptors; several keys each standardised and joined), both measures, and the NMI of K-means (the
``*_kmeans`` baselines' method, on these frames) against the terrain the modality senses (the audio side
unshifted against the floor under the wheel on a synthetic scene, else the camera's labels; the visual frames against the camera's labels). Then, over all runs, each measure's rank
correlation with that NMI, and on how many runs each measure orders the two modalities as their NMI does. Labels
score only.
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy.stats import spearmanr

from terrain.clustering import FeatureSwitchingClustering, FrameClustering, nmi, shift_earlier
from terrain.clustering.estimators import eq3_side
from terrain.clustering.structure import cluster_structure, deciders_by_structure
from terrain.synthetic import split_route

from finished_runs import finished_runs  # bench/

MEASURES = ("silhouette", "agreement")
MODALITIES = ("audio", "visual")


def gate_frames(features: dict[str, np.ndarray], visual_keys=("visual",), lag_frames: int = 0,
                audio_keys=("audio",), scale: str = "none") -> dict[str, np.ndarray]:
    """What the gate measures: the ``audio_keys`` side shifted ``lag_frames`` earlier, and the ``visual_keys``
    side, each built as FeatureSwitchingClustering with this ``scale`` builds it (:func:`eq3_side`)."""
    return {"audio": shift_earlier(eq3_side([features[k] for k in audio_keys], scale), lag_frames),
            "visual": eq3_side([features[k] for k in visual_keys], scale)}


def run_scores(measured: dict[str, np.ndarray], scored: dict[str, np.ndarray], terrain: dict[str, np.ndarray],
               n_classes: int, seed: int) -> dict[str, float]:
    """Per modality (keys '<modality>_<name>'): each measure on the ``measured`` frames, and K-means' NMI on the
    ``scored`` frames against the terrain they sense."""
    out = {}
    for key in MODALITIES:
        for measure in MEASURES:
            out[f"{key}_{measure}"] = cluster_structure(measured[key], n_classes, seed, measure=measure)
        labels = FrameClustering("kmeans", [key], n_classes, random_state=seed).fit_predict(
            {key: np.asarray(scored[key], dtype=np.float32)})
        out[f"{key}_kmeans_nmi"] = nmi(terrain[key], labels)
    return out


def gate_of(audio: float | None, visual: float | None, clustering) -> str:
    """Which modalities decided eq. 3 in the run: the estimator's rule on the structure the run logged."""
    estimator = clustering.get("estimator", clustering)
    if estimator.get("deciders", "both") != "auto":
        return str(estimator.get("deciders", "both"))
    if audio is None or visual is None:
        return "auto (no structure logged)"
    defaults = FeatureSwitchingClustering()
    return deciders_by_structure({"audio": audio, "visual": visual},
                                 estimator.get("min_structure_ratio", defaults.min_structure_ratio),
                                 estimator.get("structure_floor", defaults.structure_floor))


def summary(rows: list[dict[str, float]]) -> list[str]:
    """Each measure's rank correlation with K-means' NMI over every (run, modality), and the runs on which it
    orders the two modalities as their NMI does (a tie counts as audio first)."""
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
        cluster = run.metrics["cluster"]
        estimator = run.cfg.clustering.get("estimator", run.cfg.clustering)
        lag = cluster.get("lag_frames")
        features = run.train_features()
        audio_keys = estimator.get("audio_keys", ["audio"])
        if cluster.get("audio_fallback"):  # the run's fit replaced its audio side (audio_fallback_keys)
            audio_keys = estimator.get("audio_fallback_keys")
        scale = estimator.get("scale", FeatureSwitchingClustering().scale)
        measured = gate_frames(features, estimator.get("visual_keys", ["visual"]),
                               int(lag) if lag is not None and np.isfinite(lag) else 0, audio_keys, scale)
        # the audio against the floor it was recorded on (unshifted)
        scored = {**measured, "audio": eq3_side([features[k] for k in audio_keys], scale)}
        row = run_scores(measured, scored, {"audio": heard, "visual": labels}, dm.num_classes, seed)
        rows.append(row)
        gate = gate_of(cluster.get("structure_audio"), cluster.get("structure_visual"), run.cfg.clustering)
        print(f"| {run.label} | "
              + " | ".join(f"{row[c]:.2f}" if "kmeans" not in c else f"{row[c]:.1f}" for c in columns)
              + f" | {cluster['nmi']:.1f} | {gate} |", flush=True)
    print()
    print("\n".join(summary(rows)))


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("roots", nargs="+")
    main(ap.parse_args().roots)
