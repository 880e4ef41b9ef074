"""What each latent follows on synthetic scenes: the terrain, or the platform's speed.

    .venv/bin/python bench/latent_factors.py <run or multirun dir> [...]

For every run below the given directories (checkpoints/representation.ckpt of an AudioVisualVAE run on a
synthetic scene, and its metrics.json), encodes the train split and rebuilds the split's route
(terrain.synthetic.split_route: speed and terrain segments per frame). For z_audio and z_visual it prints the share
of the latent's variance (R^2 of a least-squares fit, weighted by each dimension's variance, so that a VAE's
inactive dimensions count little) that is explained by

* the terrain: one-hot class of the floor the modality senses (under the wheel for the microphone, at the image
  centre for the camera);
* the speed: speed and speed^2 (the wheel's friction noise grows with speed and shifts up in frequency, its
  joint impacts come faster; motion blur grows with it);

and the NMI of K-means (K = classes; the audio_kmeans / visual_kmeans baselines' clustering of the latent) against
the terrain it senses; for z_audio also that K-means' NMI against the speed (above or below the drive's median
speed). A latent that follows the speed as much as the terrain can be clustered by how fast the platform was pushed
instead. Ground truth and the route are used only to score: a development tool for issue 8.
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np
from sklearn.linear_model import LinearRegression
from sklearn.metrics import r2_score

from terrain.clustering import FrameClustering, nmi
from terrain.synthetic import Route

from finished_runs import synthetic_runs  # bench/

COLUMNS = ("audio_terrain_r2", "audio_speed_r2", "visual_terrain_r2", "visual_speed_r2", "audio_kmeans_nmi",
           "audio_kmeans_speed_nmi", "visual_kmeans_nmi")


def explained(latent: np.ndarray, regressors: np.ndarray) -> float:
    """R^2 (x100) of the latent on the regressors (least squares), weighted by each dimension's variance: a VAE's
    inactive dimensions (collapsed onto the prior, nearly constant) count for what little they vary, not as much
    as the active ones."""
    fitted = LinearRegression().fit(regressors, latent).predict(regressors)
    return 100 * float(r2_score(latent, fitted, multioutput="variance_weighted"))


def speed_terms(speed: np.ndarray) -> np.ndarray:
    """The speed's regressors: v and v^2."""
    return np.c_[speed, speed ** 2]


def modality_scores(key: str, features: np.ndarray, terrain: np.ndarray, route: Route, n_classes: int,
                    seed: int) -> dict[str, float]:
    """One representation of modality ``key`` (audio, visual) of one split (frames x dimensions) against the
    terrain it senses (a class per frame) and the route's speed: the variance each explains (``terrain_r2``,
    ``speed_r2``), and the NMI of K-means as the ``*_kmeans`` baselines run it against that terrain
    (``kmeans_nmi``) and against faster or slower than the drive's median speed (``kmeans_speed_nmi``: does it
    split the drive by how fast it went?)."""
    if len(route.frame_speed) != len(features):
        raise ValueError(f"the route has {len(route.frame_speed)} frames, the features {len(features)}: not this "
                         "split's route")
    labels = FrameClustering("kmeans", [key], n_classes, random_state=seed).fit_predict(
        {key: np.asarray(features, dtype=np.float32)})
    faster = (route.frame_speed > np.median(route.frame_speed)).astype(np.int64)
    return {"terrain_r2": explained(features, np.eye(n_classes)[terrain]),
            "speed_r2": explained(features, speed_terms(route.frame_speed)),
            "kmeans_nmi": nmi(terrain, labels), "kmeans_speed_nmi": nmi(faster, labels)}


def factors(features: dict[str, np.ndarray], route: Route, n_classes: int, seed: int) -> dict[str, float]:
    """The COLUMNS of one run: each latent's scores against the terrain it senses (under the wheel for z_audio, at
    the image centre for z_visual) and the speed."""
    out = {}
    for key, terrain in (("audio", route.frame_wheel_class), ("visual", route.frame_camera_class)):
        out.update({f"{key}_{name}": value for name, value in
                    modality_scores(key, features[key], terrain, route, n_classes, seed).items()})
    return {c: out[c] for c in COLUMNS}


def main(roots: list[str]) -> None:
    print("| run | " + " | ".join(COLUMNS) + " |\n|---|" + "---|" * len(COLUMNS))
    rows = []
    for run, route in synthetic_runs(roots):
        dm, seed = run.datamodule, int(run.cfg.seed)
        row = factors(run.train_features(), route, dm.num_classes, seed)
        rows.append(row)
        print(f"| {run.label} | "
              + " | ".join(f"{row[c]:.1f}" for c in COLUMNS) + " |", flush=True)
    if rows:
        print("| **mean** | " + " | ".join(f"{statistics.fmean(r[c] for r in rows):.1f}" for c in COLUMNS) + " |")
        faster = sum(r["audio_speed_r2"] > r["audio_terrain_r2"] for r in rows)
        print(f"\nruns whose z_audio follows the speed more than the terrain: {faster} of {len(rows)}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("roots", nargs="+")
    main(ap.parse_args().roots)
