"""Does the speed reach the audio through its loudness? The MFCCs themselves (before any VAE) on synthetic scenes.

    .venv/bin/python bench/audio_speed.py [--seeds 1 2 3] [--scenes SH WH ...] [--nuisance paper] [--data-dir data]

bench/latent_factors.py found z_audio following the platform's speed as well as the terrain on Playground, and one
run's audio K-means splitting the drive by speed. Two ways to take the speed out of the audio features, tried here
on the standardised MFCCs of each scene's train split before anything is trained on them:

* ``without c0``: drop the first cepstral coefficient (the mean log mel energy: the loudness, which grows with
  the speed); the other 25 keep the spectrum's shape;
* ``speed regressed out (oracle)``: each coefficient minus its least-squares fit on the route's true speed
  (v, v^2). No recording has the true speed: this is the best a linear speed correction could do, an upper bound
  on what an estimate (odometry, visual flow) would give.

For each it prints the share of the features' variance explained by the terrain under the wheel and by the speed
(bench/latent_factors.py's measure) and the NMI of K-means (K = classes) against the terrain and against
faster/slower than the drive's median; per scene also the share of the speed's own variance that the terrain
explains (where the platform is pushed at another speed on each terrain, removing the speed removes terrain). Ground truth and the route are used only to score: a development tool.
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np
from sklearn.linear_model import LinearRegression

from terrain.clustering import FrameClustering, nmi
from terrain.datamodules import TerrainDataModule
from terrain.synthetic import SCENE_CLASSES, Route, split_route

from latent_factors import explained  # bench/

VARIANTS = ("all 26", "without c0", "speed regressed out (oracle)")
COLUMNS = ("terrain_r2", "speed_r2", "kmeans_terrain_nmi", "kmeans_speed_nmi")


def speed_terms(speed: np.ndarray) -> np.ndarray:
    return np.c_[speed, speed ** 2]


def variants(mfcc: np.ndarray, speed: np.ndarray) -> dict[str, np.ndarray]:
    """The standardised MFCCs (frames x coefficients, c0 first) as they are, without c0, and with their linear fit on
    the speed removed."""
    terms = speed_terms(speed)
    residual = mfcc - LinearRegression().fit(terms, mfcc).predict(terms)
    return dict(zip(VARIANTS, (mfcc, mfcc[:, 1:], residual)))


def scores(features: np.ndarray, route: Route, n_classes: int, seed: int = 0) -> dict[str, float]:
    """The COLUMNS of one variant of one split's audio features."""
    if len(route.frame_speed) != len(features):
        raise ValueError(f"the route has {len(route.frame_speed)} frames, the features {len(features)}: not this "
                         "split's route")
    heard = np.array([s.cls for s in route.segments])[route.frame_wheel_segment]
    faster = (route.frame_speed > np.median(route.frame_speed)).astype(np.int64)
    labels = FrameClustering("kmeans", ["audio"], n_classes, random_state=seed).fit_predict(
        {"audio": features.astype(np.float32)})
    return {"terrain_r2": explained(features, np.eye(n_classes)[heard]),
            "speed_r2": explained(features, speed_terms(route.frame_speed)),
            "kmeans_terrain_nmi": nmi(heard, labels), "kmeans_speed_nmi": nmi(faster, labels)}


def terrain_share_of_speed(route: Route, n_classes: int) -> float:
    """R^2 (x100) of the frames' speed on the one-hot terrain under the wheel."""
    heard = np.array([s.cls for s in route.segments])[route.frame_wheel_segment]
    return explained(route.frame_speed[:, None], np.eye(n_classes)[heard])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3], help="scene seeds (development: 1-5)")
    ap.add_argument("--scenes", nargs="+", default=list(SCENE_CLASSES))
    ap.add_argument("--size", default="default")
    ap.add_argument("--nuisance", default="paper")
    ap.add_argument("--data-dir", default="data", help="where the synthetic scenes are (generated if missing)")
    args = ap.parse_args()
    print("| scene seed | variant | " + " | ".join(COLUMNS) + " |\n|---|---|" + "---|" * len(COLUMNS))
    rows = {v: [] for v in VARIANTS}
    for seed in args.seeds:
        for name in args.scenes:
            dm = TerrainDataModule({"name": name, "synthetic": {"size": args.size, "seed": seed,
                                                                "nuisance": args.nuisance}},
                                   data_dir=args.data_dir, cache_dir=f"{args.data_dir}/cache", progress=False)
            dm.setup()
            mfcc = (dm.splits["train"].mfcc - dm.mfcc_mean) / dm.mfcc_std  # as the audio VAE is fed
            route = split_route(dm.scene.root, "train")
            print(f"| {name} {seed} | (the terrain's share of the speed: "
                  f"{terrain_share_of_speed(route, dm.num_classes):.1f} %) | | | | |")
            for variant, features in variants(mfcc, route.frame_speed).items():
                row = scores(features, route, dm.num_classes)
                rows[variant].append(row)
                print(f"| {name} {seed} | {variant} | " + " | ".join(f"{row[c]:.1f}" for c in COLUMNS) + " |",
                      flush=True)
    for variant, rs in rows.items():
        print(f"| **mean** | {variant} | " + " | ".join(f"{statistics.fmean(r[c] for r in rs):.1f}" for c in COLUMNS)
              + " |")


if __name__ == "__main__":
    main()
