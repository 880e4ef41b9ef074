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
(each segment draws one of its class's looks) never appears in the train split, and on the others. Runs one fit
at a time in this process; nothing else should run.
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


def fit_and_test(cfg, result: PseudoLabels, seed: int) -> dict:
    dm = instantiate(cfg.data, progress=False)
    dm.prepare_data()
    dm.setup()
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
    return {"accuracy": scores["accuracy"], "macro_f1": scores["macro_f1"],
            # the diagnostic many-to-one naming (NaN for pseudo labels saved before it existed)
            "accuracy_majority_map": scores.get("accuracy_majority_map", float("nan")), "fit_s": fit_s,
            **by_look(cfg, dm, classifier, result, scores["accuracy"])}


def by_look(cfg, dm, classifier, result: PseudoLabels, accuracy: float) -> dict:
    """On a synthetic scene, the test accuracy on the frames whose terrain's look the train split shows and on
    those whose look it never shows (terrain.synthetic.looks_unseen_in_train), and the share of the latter;
    nothing on a recorded scene."""
    unseen = looks_unseen_in_train(dm.scene.root)
    if unseen is None:
        return {}
    route = split_route(dm.scene.root, "test")
    route_classes = np.array([route.segments[i].cls for i in route.frame_camera_segment])
    truth = dm.labels("test")
    if truth is None or not np.array_equal(route_classes, truth):
        raise ValueError(f"{dm.scene.root}: the test split's labels are not its route's terrain at the image centre; "
                         "the looks cannot be paired with its frames")
    batches = make_trainer(cfg, "classifier", [], fitting=False).predict(classifier, datamodule=dm)
    index = torch.cat([b["index"] for b in batches]).numpy()
    clusters = torch.cat([b["probs"] for b in batches]).argmax(1).numpy()
    predicted = np.empty(len(truth), dtype=np.int64)
    predicted[index] = np.asarray(result.cluster_to_class())[clusters]
    right = predicted == truth
    if abs(100.0 * right.mean() - accuracy) > 0.01:  # the test loop and these predictions must be the same frames
        raise RuntimeError(f"{dm.scene.root}: predictions give {100 * right.mean():.2f} % where the test gave "
                           f"{accuracy:.2f} %")
    return {"unseen_look_share": 100.0 * float(unseen.mean()),
            "accuracy_seen_looks": 100.0 * float(right[~unseen].mean()) if (~unseen).any() else float("nan"),
            "accuracy_unseen_looks": 100.0 * float(right[unseen].mean()) if unseen.any() else float("nan")}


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
    with tempfile.TemporaryDirectory() as tmp:
        for seed in args.seeds:
            for name, overrides in variants.items():
                cfg = OmegaConf.merge(base, OmegaConf.from_dotlist([o.lstrip("+") for o in overrides]))
                cfg.paths.output_dir = tmp
                cfg.save_checkpoints = False
                cfg.logger = None
                cfg.trainer.enable_progress_bar = False
                rows[name][seed] = fit_and_test(cfg, result, seed)
                print(f"seed {seed} {name}: {rows[name][seed]}", flush=True)
    print("\n| variant | overrides | " + " | ".join(f"seed {s}" for s in args.seeds)
          + " | mean ± sd | paired diff. mean ± sd | majority-map mean (diagnostic) | fit s (median) "
          + "| test frames of looks the train split lacks: share, accuracy on the others / on them (mean) |")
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
                 + " / ".join(f"{np.mean([rows[name][s][key] for s in args.seeds]):.1f}"
                              for key in ("accuracy_seen_looks", "accuracy_unseen_looks"))
                 if "unseen_look_share" in rows[name][args.seeds[0]] else "–") + " |")


if __name__ == "__main__":
    main()
