"""The image statistics' neighbour differences measured at coarser scales: do they get past the exposure blur?

    .venv/bin/python bench/texture_scale.py <run or multirun dir> [...]

terrain.models.components.image_statistics measures texture as the mean absolute difference of vertically and of
horizontally adjacent pixels. The camera's exposure blur lies along the direction of travel (about 3 pixels at
1 m/s on the synthetic scenes), so a floor's statistics change with the speed and, for planks and lines, with the
heading (docs/RESULTS.md, "What the merge makes of pure sequences"). Here the differences are taken after
averaging s x s pixel blocks (s = 1 is the shipped statistic), as given and unoriented (the sum and the absolute
difference of the two directions, which a quarter turn swaps; bench/select_variant.unoriented); the mean and
the standard deviation stay those of the full image. For every synthetic run below the given directories and
every variant, on the train split, standardised per column:

* ``terrain_r2``, ``kmeans_nmi``: the variance the camera's terrain explains and the NMI of K-means (K = classes;
  as the ``*_kmeans`` baselines run it) against it (bench/latent_factors.modality_scores);
* ``speed_r2_within``: the share of the variance left after the terrain that the speed (v, v^2) explains;
* ``heading_gap``: over the route's pairs of segments of one class and one look at two headings, the mean
  absolute difference of the two segments' column means (in standard deviations; empty without such a pair).

A screen before any candidate is built (issue 8): ground truth and the route only score.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch
import torch.nn.functional as F

from terrain.inference import map_batches
from terrain.models import AudioVisualVAE

from finished_runs import synthetic_runs  # bench/
from heading_statistics import heading_pairs
from latent_factors import explained, modality_scores, speed_terms
from select_variant import unoriented

SCALES = (1, 2, 4, 8)
VARIANTS = tuple(f"{kind} s{s}" for kind in ("as given", "unoriented") for s in SCALES)
COLUMNS = ("terrain_r2", "kmeans_nmi", "speed_r2_within", "heading_gap")


def pooled_statistics(images: torch.Tensor, scale: int) -> torch.Tensor:
    """(B, 3, H, W) -> (B, 12): image_statistics' columns with the neighbour differences taken between s x s
    block means (s = 1: image_statistics itself).

    >>> stripes = torch.zeros(1, 3, 4, 4); stripes[..., ::2] = 1.0  # one-pixel stripes: gone at scale 2
    >>> pooled_statistics(stripes, 1)[0, [3, 6, 9]].tolist(), pooled_statistics(stripes, 2)[0, [3, 6, 9]].tolist()
    ([0.5, 0.0, 1.0], [0.5, 0.0, 0.0])
    """
    if scale < 1 or min(images.shape[2:]) < 2 * scale:
        raise ValueError(f"scale must be >= 1 and leave at least 2 blocks per side, got {scale} for "
                         f"{tuple(images.shape)}")
    x = images.float()
    blocks = F.avg_pool2d(x, scale) if scale > 1 else x
    return torch.cat([x.mean((2, 3)), x.std((2, 3), unbiased=False),
                      (blocks[:, :, 1:] - blocks[:, :, :-1]).abs().mean((2, 3)),
                      (blocks[..., 1:] - blocks[..., :-1]).abs().mean((2, 3))], dim=1)


def variant_statistics(images: torch.Tensor) -> dict[str, torch.Tensor]:
    """Every VARIANT's statistics of a batch."""
    out = {}
    for s in SCALES:
        stats = pooled_statistics(images, s)
        out[f"as given s{s}"] = stats
        out[f"unoriented s{s}"] = torch.from_numpy(unoriented(stats.numpy()))
    return out


def heading_gap(z: np.ndarray, segment: np.ndarray, pairs: list[tuple[int, int]]) -> float:
    """Mean over ``pairs`` of the mean absolute difference of the two segments' rows of ``z`` (nan without pairs).

    >>> heading_gap(np.array([[0.0, 0.0], [2.0, 4.0]]), np.array([0, 1]), [(0, 1)])
    3.0
    """
    if not pairs:
        return float("nan")
    return float(np.mean([np.abs(z[segment == i].mean(0) - z[segment == j].mean(0)).mean() for i, j in pairs]))


def scores(stats: np.ndarray, route, n_classes: int, seed: int) -> dict[str, float]:
    """The COLUMNS of one variant on one run."""
    z = (stats - stats.mean(0)) / np.maximum(stats.std(0), 1e-12)
    terrain = route.frame_camera_class
    onehot = np.eye(n_classes)[terrain]
    left = z - onehot @ np.linalg.lstsq(onehot, z, rcond=None)[0]  # what the terrain does not explain
    base = modality_scores("visual", z, terrain, route, n_classes, seed)
    return {"terrain_r2": base["terrain_r2"], "kmeans_nmi": base["kmeans_nmi"],
            "speed_r2_within": explained(left, speed_terms(route.frame_speed)),
            "heading_gap": heading_gap(z, route.frame_camera_segment, heading_pairs(route))}


def main(roots: list[str]) -> None:
    print("| run | variant | " + " | ".join(COLUMNS) + " |")
    print("|---" * (len(COLUMNS) + 2) + "|")
    table = {v: [] for v in VARIANTS}
    for run, route in synthetic_runs(roots):
        model = AudioVisualVAE.load_from_checkpoint(run.checkpoint, weights_only=True)
        stats = map_batches(model, run.datamodule.frames_dataloader("train"),
                            lambda batch: variant_statistics(batch["image"]))
        for variant in VARIANTS:
            row = scores(np.asarray(stats[variant], dtype=np.float64), route, len(run.datamodule.classes),
                         int(run.cfg.seed))
            table[variant].append(row)
            print(f"| {run.label} | {variant} | " + " | ".join(f"{row[c]:.2f}" for c in COLUMNS) + " |", flush=True)
    for variant, rows in table.items():
        # the heading gap over the runs that have a heading pair
        means = [np.nanmean([r[c] for r in rows]) if any(not np.isnan(r[c]) for r in rows) else float("nan")
                 for c in COLUMNS]
        print(f"| **mean** | {variant} | " + " | ".join(f"{m:.2f}" for m in means) + " |")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("roots", nargs="+")
    main(ap.parse_args().roots)
