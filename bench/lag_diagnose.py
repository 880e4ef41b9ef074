"""How far the camera-wheel lag estimate is from the true lag, and what the lag is worth, on finished runs' latents.

    .venv/bin/python bench/lag_diagnose.py <run or multirun dir> [...] [--clusterer conf/clustering/ours_plus.yaml]

For every run below the given directories (checkpoints/representation.ckpt of an AudioVisualVAE run and its
metrics.json), encodes the train split and fits the clusterer (default: the shipped ``ours_plus``, whose members
estimate the lag, ``lag_frames: auto``) three times: as configured, with the lag fixed at 0 and, on synthetic
scenes, fixed at the route's true lag (terrain.synthetic.true_camera_lag_frames). It prints the estimate, its
gain (the agreement NMI at the estimate minus at lag 0), the true lag, and the NMI of each fit. The difference between the estimate's
NMI and the true lag's says whether the estimator or the rest of the method is what loses. For a consensus it also
prints its members' NMI at the estimate (min, mean, max) and their mean at lag 0 and at the true lag: a low maximum
means every fit is wrong; a consensus below the members' mean, that the vote lost. An estimate at the search bound
is refused (lag 0 applied) and marked so.

Ground truth (the labels, the route) is used only to score; it is a development tool for issue 8 (use
development scene seeds).
"""

from __future__ import annotations

import argparse
import statistics
import warnings
from pathlib import Path

import numpy as np
from hydra.utils import instantiate
from omegaconf import OmegaConf

import terrain  # noqa: F401  (registers the configs' resolvers)
from terrain.callbacks.pseudo_labels import drive_kwargs, for_scene
from terrain.clustering import nmi
from terrain.synthetic import true_camera_lag_frames

from finished_runs import finished_runs  # bench/

ROOT = Path(__file__).resolve().parent.parent


def clusterer_from(path: Path, seed: int):
    """The clusterer of a conf/clustering file, with the run's seed and one thread."""
    cfg = OmegaConf.create({"seed": seed, "threads": 1, "clustering": OmegaConf.load(path)})
    return instantiate(cfg.clustering)


def with_lag(clusterer, lag: int):
    """The same clusterer with the lag fixed (a consensus: in its member estimator)."""
    params = clusterer.get_params(deep=False)
    if "estimator" in params:
        return clusterer.set_params(estimator=params["estimator"].set_params(lag_frames=lag))
    return clusterer.set_params(lag_frames=lag)


def main(roots: list[str], clusterer_path: Path) -> None:
    errors, rows, member_rows = [], [], []
    print("| scene | data | run seed | true lag | estimate | error | gain | NMI at 0 | NMI at the estimate | NMI at the true lag "
          "| members at the estimate (min / mean / max) | members' mean at 0 / at the true lag |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for run in finished_runs(roots):
        cfg, dm = run.cfg, run.datamodule
        features = run.train_features()
        truth, k = dm.labels("train"), dm.num_classes
        drives = drive_kwargs(dm.splits["train"].recording_ids)
        true_lag = true_camera_lag_frames(dm.scene.root, "train")

        def fit(lag):
            clusterer = for_scene(clusterer_from(clusterer_path, int(cfg.seed)), k)
            if lag is not None:
                clusterer = with_lag(clusterer, lag)
            with warnings.catch_warnings():  # the refusal at the search bound is marked in the table instead
                warnings.filterwarnings("ignore", message="the camera-wheel lag estimate is at the search bound")
                fitted = clusterer.fit(features, **drives)
            return fitted, bool(fitted.lag_at_search_bound_)  # None: no lag estimated, nothing refused

        def member_nmi(fitted) -> list[float]:
            return [nmi(truth, m.labels_) for m in getattr(fitted, "members_", [])]

        (estimated, at_search_bound), (at_zero, _) = fit(None), fit(0)
        at_true = fit(true_lag)[0] if true_lag is not None else None
        estimate = int(estimated.lag_frames_)
        scores = [nmi(truth, at_zero.labels_), nmi(truth, estimated.labels_)]
        if at_true is not None:
            scores.append(nmi(truth, at_true.labels_))
            if not at_search_bound:  # a refused estimate (0 applied) is no estimate of the lag
                errors.append(estimate - true_lag)
        rows.append(scores)
        error = f"{estimate - true_lag:+d}" if true_lag is not None else "–"
        members = member_nmi(estimated)
        spread = f"{min(members):.1f} / {statistics.fmean(members):.1f} / {max(members):.1f}" if members else "–"
        means = [statistics.fmean(member_nmi(at_zero)), statistics.fmean(members),
                 statistics.fmean(member_nmi(at_true)) if at_true is not None else float("nan")] if members else []
        if means and at_true is not None:
            member_rows.append(means)
        print(f"| {dm.scene.name} | {dm.scene.root.name} | {cfg.seed} | {true_lag if true_lag is not None else '–'} "
              f"| {estimate}{' (search bound: not applied)' if at_search_bound else ''} | {error} "
              f"| {estimated.lag_gain_:.1f} | "
              + " | ".join(f"{s:.1f}" for s in scores) + (" | – |" if true_lag is None else " |")
              + f" {spread} | "
              + (" / ".join("–" if np.isnan(m) else f"{m:.1f}" for m in (means[0], means[2])) if means else "–")
              + " |", flush=True)
    if errors:
        refused = sum(len(r) == 3 for r in rows) - len(errors)
        print(f"\nlag error over {len(errors)} synthetic runs: mean absolute {statistics.fmean(map(abs, errors)):.1f} "
              f"frames, median {statistics.median(errors):+.1f}, worst {max(errors, key=abs):+d}"
              + (f" ({refused} refused at the search bound left out)" if refused else ""))
    synthetic = [r for r in rows if len(r) == 3]
    names = ("at 0", "at the estimate", "at the true lag")
    if synthetic:
        print(f"mean NMI over the {len(synthetic)} synthetic runs: "
              + ", ".join(f"{name} {statistics.fmean(r[i] for r in synthetic):.1f}" for i, name in enumerate(names)))
    if member_rows:
        print(f"members' mean NMI over the {len(member_rows)} synthetic runs: "
              + ", ".join(f"{name} {statistics.fmean(r[i] for r in member_rows):.1f}" for i, name in enumerate(names)))


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("roots", nargs="+")
    ap.add_argument("--clusterer", type=Path, default=ROOT / "conf" / "clustering" / "ours_plus.yaml",
                    help="a conf/clustering file whose clusterer has lag_frames (or a consensus of such)")
    args = ap.parse_args()
    main(args.roots, args.clusterer)
