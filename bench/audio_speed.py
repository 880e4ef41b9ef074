"""Does the speed reach the audio through its loudness? The MFCCs themselves (before any VAE) on synthetic scenes.

    .venv/bin/python bench/audio_speed.py [--seeds 1 2 3] [--scenes SH WH ...] [--size default] [--nuisance paper]
        [--data-dir data]

bench/latent_factors.py found z_audio following the platform's speed as well as the terrain on Playground, and one
run's audio K-means splitting the drive by speed. Two ways to take the speed out of the audio features, tried here
on the standardised MFCCs of each scene's train split (as the audio VAE is fed) before anything is trained on them:

* ``without c0``: drop the first cepstral coefficient (the mean log mel energy: the loudness, which grows with
  the speed); the other 25 keep the spectrum's shape;
* ``speed regressed out (true speed)``: each coefficient minus its least-squares fit on the route's true speed
  (v, v^2), standardised again. No recording has the true speed: this is what a correction linear in (v, v^2)
  could do with a perfect speed estimate (odometry, visual flow).

For each variant it prints latent_factors' scores (the variance explained by the terrain under the wheel and by
the speed; K-means' NMI against that terrain and against faster/slower than the median), and per pair of scene
and variant the change of K-means' terrain NMI from all 26. Per scene it prints c0's own shares (what dropping it
removes) and the terrain's share of the speed's variance (where the platform is pushed at another speed on each
terrain, a speed correction can remove terrain too). The route scores every variant, and the third variant is
also built from it: a development tool.
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np
from scipy.stats import spearmanr
from sklearn.linear_model import LinearRegression

from terrain.datamodules import TerrainDataModule
from terrain.synthetic import SCENE_CLASSES, Route, split_route

from latent_factors import explained, modality_scores, speed_terms  # bench/

VARIANTS = ("all 26", "without c0", "speed regressed out (true speed)")
COLUMNS = ("terrain_r2", "speed_r2", "kmeans_nmi", "kmeans_speed_nmi")
SCENE_COLUMNS = ("c0_terrain_r2", "c0_speed_r2", "terrain_share_of_speed")


def standardised(x: np.ndarray) -> np.ndarray:
    # the DataModule's epsilon, not affinity.standardise's 1e-12: a column the speed explains fully (float noise
    # left) stays ~0 instead of becoming unit-variance noise
    return (x - x.mean(axis=0)) / (x.std(axis=0) + 1e-6)


def variants(mfcc: np.ndarray, speed: np.ndarray) -> dict[str, np.ndarray]:
    """The standardised MFCCs (frames x coefficients, c0 first) as they are, without c0, and with their linear fit
    on the speed removed (standardised again, so that K-means weighs the coefficients as in the other two)."""
    terms = speed_terms(speed)
    residual = mfcc - LinearRegression().fit(terms, mfcc).predict(terms)
    return dict(zip(VARIANTS, (mfcc, mfcc[:, 1:], standardised(residual))))


def scene_scores(mfcc: np.ndarray, route: Route, n_classes: int) -> dict[str, float]:
    """SCENE_COLUMNS: c0's variance explained by the terrain under the wheel and by the speed, and the speed's
    variance explained by that terrain (R^2 x100)."""
    terrain = np.eye(n_classes)[route.frame_wheel_class]
    return {"c0_terrain_r2": explained(mfcc[:, :1], terrain),
            "c0_speed_r2": explained(mfcc[:, :1], speed_terms(route.frame_speed)),
            "terrain_share_of_speed": explained(route.frame_speed[:, None], terrain)}


def paired_summary(base: list[float], other: list[float]) -> str:
    d = np.subtract(other, base)
    spread = (f", sd {d.std(ddof=1):.1f}, t {d.mean() / (d.std(ddof=1) / np.sqrt(len(d))):+.1f}" if len(d) > 1
              else "")
    return (f"mean {d.mean():+.1f}{spread}, higher {int((d > 0.05).sum())} / lower {int((d < -0.05).sum())} of "
            f"{len(d)}, {d.min():+.1f} to {d.max():+.1f}")


def row(label: str, values: dict[str, float], columns) -> str:
    return f"| {label} | " + " | ".join(f"{round(values[c], 1) + 0.0:.1f}" for c in columns) + " |"  # no "-0.0"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3], help="scene seeds (development: 1-5)")
    ap.add_argument("--scenes", nargs="+", default=list(SCENE_CLASSES))
    ap.add_argument("--size", default="default")
    ap.add_argument("--nuisance", default="paper")
    ap.add_argument("--data-dir", default="data", help="where the synthetic scenes are (generated if missing)")
    args = ap.parse_args()
    print("| scene seed | variant | " + " | ".join(COLUMNS) + " |\n|---|---|" + "---|" * len(COLUMNS))
    scores = {v: [] for v in VARIANTS}
    per_scene = []
    for seed in args.seeds:
        for name in args.scenes:
            dm = TerrainDataModule({"name": name, "synthetic": {"size": args.size, "seed": seed,
                                                                "nuisance": args.nuisance}},
                                   data_dir=args.data_dir, cache_dir=f"{args.data_dir}/cache", progress=False)
            dm.setup()
            mfcc = (dm.splits["train"].mfcc - dm.mfcc_mean) / dm.mfcc_std  # the DataModule's standardisation
            route = split_route(dm.scene.root, "train")
            per_scene.append((f"{name} {seed}", scene_scores(mfcc, route, dm.num_classes)))
            for variant, features in variants(mfcc, route.frame_speed).items():
                scores[variant].append(modality_scores("audio", features, route.frame_wheel_class, route,
                                                         dm.num_classes, 0))
                print(row(f"{name} {seed} | {variant}", scores[variant][-1], COLUMNS), flush=True)
    for variant, rs in scores.items():
        print(row(f"**mean** | {variant}", {c: statistics.fmean(r[c] for r in rs) for c in COLUMNS}, COLUMNS))
    print("\n| scene seed | " + " | ".join(SCENE_COLUMNS) + " |\n|---|" + "---|" * len(SCENE_COLUMNS))
    for label, values in per_scene:
        print(row(label, values, SCENE_COLUMNS))
    print(row("**mean**", {c: statistics.fmean(v[c] for _, v in per_scene) for c in SCENE_COLUMNS}, SCENE_COLUMNS))
    base = [r["kmeans_nmi"] for r in scores[VARIANTS[0]]]
    share = [v["terrain_share_of_speed"] for _, v in per_scene]
    print("\nK-means' terrain NMI, each variant minus all 26, per pair:")
    for variant in VARIANTS[1:]:
        other = [r["kmeans_nmi"] for r in scores[variant]]
        rho = (f"; rank correlation of the change with the terrain's share of the speed "
               f"{spearmanr(share, np.subtract(other, base)).statistic:+.2f}" if len(base) > 2 else "")
        print(f"- {variant}: {paired_summary(base, other)}{rho}")


if __name__ == "__main__":
    main()
