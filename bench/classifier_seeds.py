"""Test accuracy of the camera-only classifier over its own training noise, on fixed pseudo labels.

    .venv/bin/python bench/classifier_seeds.py RUN_DIR --seeds 0 1 2 \
        --variant "onecycle=" --variant "constant=model.classifier.scheduler=null" ...

RUN_DIR is a finished `terrain.train` run (its metrics.json and checkpoints/pseudo_labels.npz; run it with
`stages.classifier.max_epochs=0` to get pseudo labels only; `--epochs` sets the classifier's). Each variant is
`name=override,override,...` on the run's own configuration (dotlist; `+key=` adds a key). For every classifier
seed, every variant is fitted and tested with the same seed (same initial weights where the architecture is the
same, same batches), so variants are compared pair by pair: the table gives each fit and, per variant, the mean,
the spread and the paired difference from the first variant. The score is on the run's test split: choose with it
on development runs. On a synthetic scene it also gives the accuracy on the test frames whose terrain's look
(each segment draws one of its class's looks) appears in none of the frames the classifier fits on, and on the
others, and per segment of the route what the pseudo labels taught on the frames the classifier fits on and
what it named on the test frames, with the segment's mean pixel value (where it errs: a look taught under
another name, a look barely taught, a lighting difference). Runs one fit at a time in this process; nothing
else should run.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

import lightning as L
import numpy as np
import torch
from hydra.utils import instantiate
from omegaconf import OmegaConf

from terrain.callbacks import PseudoLabels
from terrain.synthetic import looks_unseen_in_train, split_route
from terrain.train import make_trainer, stage_seed


def parse_variant(text: str) -> tuple[str, list[str]]:
    name, _, overrides = text.partition("=")
    return name, [o for o in overrides.split(",") if o] if overrides else []


def fit_and_test(cfg, result: PseudoLabels, seed: int, label: str, shown: dict[str, str]) -> dict:
    """One fit (``label``, e.g. "seed 0 quarter") and its test on ``result``; on a synthetic scene it prints the
    per-segment report, what the pseudo labels taught only where no earlier fit printed the same block
    (``shown``: block -> the fit that printed it)."""
    dm = instantiate(cfg.data, progress=False)
    dm.prepare_data()
    dm.setup()
    looks = test_looks_unseen(dm)  # before the fit: a scene whose looks cannot be paired fails at once
    L.seed_everything(stage_seed(seed, "classifier"), workers=True, verbose=False)
    dm.install_pseudo_labels(result.labels)
    classifier = instantiate(cfg.model.classifier, _convert_="all", num_classes=result.n_clusters,
                             class_names=list(dm.classes), cluster_to_class=result.cluster_to_class(),
                             cluster_to_majority_class=result.cluster_to_majority_class(),
                             preprocessing=dm.preprocessing.to_dict())
    t = time.perf_counter()
    make_trainer(cfg, "classifier", []).fit(classifier, datamodule=dm)
    fit_s = time.perf_counter() - t
    make_trainer(cfg, "classifier", [], fitting=False).test(classifier, datamodule=dm, verbose=False)
    scores = classifier.test_scores
    by_look = {}
    if looks is not None:  # where the classifier errs, segment by segment, beside what its pseudo labels taught
        named = test_named(classifier.test_predictions, len(dm.labels("test")))
        blocks = segment_blocks(dm, result, named)
        first = shown.setdefault(blocks["train"], label)  # the same fit frames and pseudo labels as an earlier fit
        print((blocks["train"] if first == label else f"  taught: as for {first} above") + "\n" + blocks["test"],
              flush=True)
        by_look = accuracy_by_look(named, dm.labels("test"), *looks)
    return {"accuracy": scores["accuracy"], "macro_f1": scores["macro_f1"],
            # the diagnostic many-to-one naming (NaN for pseudo labels saved before it existed)
            "accuracy_majority_map": scores.get("accuracy_majority_map", float("nan")), "fit_s": fit_s,
            "recall": {name: round(c["recall"], 1) for name, c in scores["per_class"].items()},  # where the test errs
            **by_look}


# The labels name the segment under the image centre of the rendered strip, whose segment boundaries are slanted
# and ragged; the route's straight boundary differs from it on 0-3 frames of a paper scene's split, each within a
# frame or two of a boundary.
BOUNDARY_FRAMES = 3


def test_looks_unseen(dm) -> tuple[np.ndarray, np.ndarray] | None:
    """On a synthetic scene, per test frame whether its terrain's look is absent from the frames the classifier
    fits on (terrain.synthetic.looks_unseen_in_train), and whether the frame is scored by look (its label is the
    route's terrain there: not one of the few frames on a ragged segment boundary); None on a recorded scene."""
    unseen = looks_unseen_in_train(dm.scene.root, dm.fit_indices("classifier"))
    if unseen is None:
        return None
    labels_file = dm.scene.root / "test" / "labels.csv"
    truth = dm.labels("test")
    if truth is None:
        raise ValueError(f"{labels_file}: missing; the test split has no labels to score")
    route = split_route(dm.scene.root, "test")
    if len(truth) != len(route.frame_camera_class):
        raise ValueError(f"{labels_file}: {len(truth)} labels for a route of {len(route.frame_camera_class)} frames; "
                         "the looks cannot be paired with its frames")
    paired = route.frame_camera_class == truth
    changes = np.flatnonzero(np.diff(route.frame_camera_segment)) + 1  # first frame of each new segment
    near = np.zeros(len(truth), dtype=bool)
    for start in changes:
        near[max(0, start - BOUNDARY_FRAMES):start + BOUNDARY_FRAMES] = True
    if (~paired & ~near).any():
        raise ValueError(f"{labels_file}: {int((~paired & ~near).sum())} labels away from any segment boundary are "
                         "not the route's terrain at the image centre (changed after the scene was written?); the "
                         "looks cannot be paired with its frames")
    return unseen, paired


def by_segment(route, named: np.ndarray, frames: np.ndarray, class_names, brightness: np.ndarray | None = None
               ) -> list[str]:
    """Per segment of a synthetic route, in route order: its terrain, look and heading, how many of ``frames``
    show it at the image centre (and, given ``brightness``, a value per frame of ``frames``, their mean), and the
    share of those that ``named`` (a class index per frame of ``frames``) gives each class."""
    segment = route.frame_camera_segment[frames]
    lines = []
    for k in np.unique(segment):
        s, picked = route.segments[k], named[segment == k]
        shares = np.bincount(picked, minlength=len(class_names)) / len(picked)
        light = "" if brightness is None else f", mean pixel {brightness[segment == k].mean():.3f}"
        lines.append(f"{class_names[s.cls]} look {s.look}, {s.heading_deg:.0f} deg ({len(picked)} frames{light}): "
                     + ", ".join(f"{class_names[c]} {100 * shares[c]:.0f} %" for c in np.argsort(-shares, kind="stable")
                                 if shares[c] > 0))
    return lines


def segment_report(dm, result: PseudoLabels, test_class: np.ndarray) -> str:
    """Per segment of a synthetic scene's routes (by_segment): what the pseudo labels taught on the frames the
    classifier fits on (under the Hungarian map) and what it named on the test frames (``test_class``, a class
    index per test frame, in frame order), each segment with its crops' mean pixel value (0-1)."""
    blocks = segment_blocks(dm, result, test_class)
    return blocks["train"] + "\n" + blocks["test"]


def segment_blocks(dm, result: PseudoLabels, test_class: np.ndarray) -> dict[str, str]:
    """segment_report's two blocks: ``train`` (what was taught) and ``test`` (what was named)."""
    fit, test = dm.fit_indices("classifier"), np.arange(len(test_class))
    named = {"train": np.asarray(result.cluster_to_class())[result.labels[fit]], "test": test_class}
    blocks = {}
    for split, frames, what in (("train", fit, "taught (fit frames, pseudo labels' named class"),
                                ("test", test, "tested (test frames, the classifier's named class")):
        brightness = dm.splits[split].images[frames].mean(axis=(1, 2, 3)) / 255.0  # the crops, 0-1
        lines = by_segment(split_route(dm.scene.root, split), named[split], frames, dm.classes, brightness)
        blocks[split] = f"  {what}; mean pixel value 0-1):\n    " + "\n    ".join(lines)
    return blocks


def test_named(predictions: dict[str, np.ndarray], n_frames: int) -> np.ndarray:
    """The class the test loop named for each test frame, in frame order (TerrainClassifier.test_predictions)."""
    predicted = np.full(n_frames, -1, dtype=np.int64)
    predicted[predictions["index"]] = predictions["class"]
    if (predicted < 0).any():
        raise ValueError(f"the test named {int((predicted >= 0).sum())} of {n_frames} test frames (a test loop "
                         "cut short?): the accuracy by look needs every frame")
    return predicted


def accuracy_by_look(named: np.ndarray, truth: np.ndarray, unseen: np.ndarray,
                     paired: np.ndarray | None = None) -> dict:
    """The test accuracy on the frames of looks the classifier was not taught and on the others (NaN where a
    side has no frames), and the share of the former, over the ``paired`` frames (default: all; see
    test_looks_unseen); ``named``: the class named for each test frame, in frame order (:func:`test_named`)."""
    if len(named) != len(truth):
        raise ValueError(f"{len(named)} named frames for {len(truth)} test frames")
    right = np.asarray(named) == truth
    paired = np.ones(len(truth), dtype=bool) if paired is None else paired

    def accuracy(frames: np.ndarray) -> float:
        return 100.0 * float(right[frames].mean()) if frames.any() else float("nan")

    return {"unseen_look_share": 100.0 * float(unseen[paired].mean()),
            "accuracy_seen_looks": accuracy(~unseen & paired), "accuracy_unseen_looks": accuracy(unseen & paired),
            "boundary_frames_left_out": int((~paired).sum())}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("run", type=Path)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--epochs", type=int, default=4, help="stages.classifier.max_epochs of every variant that does not set its own (the run may have had 0)")
    ap.add_argument("--variant", action="append", default=[], help="name=override,override (first = reference)")
    args = ap.parse_args()
    variants = dict(parse_variant(v) for v in args.variant) or {"config": []}
    base = OmegaConf.create(json.loads((args.run / "metrics.json").read_text())["config"])  # resolved at run time
    base.stages.classifier.max_epochs = args.epochs  # before the variants, so that a variant may set its own
    result = PseudoLabels.load(args.run / "checkpoints" / "pseudo_labels.npz")
    print(f"run {args.run}: {base.data.scene.name}, run seed {base.seed}, {len(result.labels)} train frames, "
          f"pseudo labels' mapped accuracy {result.metrics.get('mapped_accuracy', float('nan')):.1f} %, "
          f"torch threads {torch.get_num_threads()}", flush=True)
    rows: dict[str, dict[int, dict]] = {name: {} for name in variants}
    shown: dict[str, str] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for seed in args.seeds:
            for name, overrides in variants.items():
                cfg = OmegaConf.merge(base, OmegaConf.from_dotlist([o.lstrip("+") for o in overrides]))
                cfg.paths.output_dir = tmp
                cfg.save_checkpoints = False
                cfg.logger = None
                cfg.trainer.enable_progress_bar = False
                rows[name][seed] = fit_and_test(cfg, result, seed, f"seed {seed} {name}", shown)
                print(f"seed {seed} {name}: {rows[name][seed]}", flush=True)
    print("\n| variant | overrides | " + " | ".join(f"seed {s}" for s in args.seeds)
          + " | mean ± sd | paired diff. mean ± sd | majority-map mean (diagnostic) | fit s (median) "
          + "| test frames of looks the classifier was not taught: share, accuracy on the others / on them (mean) |")
    print("|---|---|" + "---|" * (len(args.seeds) + 5))
    reference = next(iter(variants))
    for name, overrides in variants.items():
        acc = [rows[name][s]["accuracy"] for s in args.seeds]
        diff = [a - rows[reference][s]["accuracy"] for a, s in zip(acc, args.seeds)]
        spread = statistics.stdev(acc) if len(acc) > 1 else float("nan")
        dspread = statistics.stdev(diff) if len(diff) > 1 else float("nan")
        print(f"| {name} | `{' '.join(overrides) or '(run config)'}` | " + " | ".join(f"{a:.1f}" for a in acc)
              + f" | {np.mean(acc):.1f} ± {spread:.1f} | "
              + ("—" if name == reference else f"{np.mean(diff):+.1f} ± {dspread:.1f}")
              + f" | {np.mean([rows[name][s]['accuracy_majority_map'] for s in args.seeds]):.1f}"
              + f" | {statistics.median(rows[name][s]['fit_s'] for s in args.seeds):.0f} | "
              + (f"{rows[name][args.seeds[0]]['unseen_look_share']:.1f} %, "
                 + " / ".join("–" if np.isnan(m := np.mean([rows[name][s][key] for s in args.seeds])) else f"{m:.1f}"
                              for key in ("accuracy_seen_looks", "accuracy_unseen_looks"))
                 if "unseen_look_share" in rows[name][args.seeds[0]] else "–") + " |")


if __name__ == "__main__":
    main()
