"""Where the camera-only classifier loses test accuracy: its pseudo labels, its fit, or the test route's looks.

    .venv/bin/python bench/classifier_diagnose.py <run dir> [...] [--no-train-fit]

For each finished `terrain.train` run with a classifier (checkpoints/classifier.ckpt, pseudo_labels.npz and
metrics.json), prints:

* the pseudo labels against the train split's ground truth (rows: true class, columns: cluster) and the
  cluster -> class map the test scores use (Hungarian, fitted on the train split);
* how closely the classifier fits its pseudo labels on the train split (agreement, in eval mode; not with
  --no-train-fit);
* its test predictions as clusters against the test split's ground truth, the test NMI and mapped accuracy: a
  test class predicted as one cluster that the map names wrongly is a naming error of the train split's map; a
  test class predicted as a cluster that holds other terrains on the train split is a generalisation error;
* per class and split, the frames' mean colour and their fine texture (the spread of a 3x3 high-pass), which
  show looks that the test route has and the train route lacks;
* on a synthetic scene, classifier_seeds' split by look (the test frames of looks absent from the frames the
  classifier fitted on, and its accuracy on them and on the others) and its per-segment report, from the saved
  classifier: a finished run's Table III explained without fitting it again.

Ground truth is used only to score (development tool; use development scene seeds to choose anything).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from hydra.utils import instantiate
from omegaconf import OmegaConf
from sklearn.metrics import confusion_matrix, normalized_mutual_info_score

from classifier_seeds import accuracy_by_look, segment_report, test_looks_unseen  # bench/, beside this script
from terrain.callbacks import PseudoLabels
from terrain.inference import map_batches
from terrain.predict import load_classifier


def table(matrix: np.ndarray, rows: list[str], columns: list[str]) -> str:
    lines = ["| true class \\ cluster | " + " | ".join(columns) + " |", "|---|" + "---|" * len(columns)]
    lines += [f"| {r} | " + " | ".join(str(int(v)) for v in row) + " |" for r, row in zip(rows, matrix)]
    return "\n".join(lines)


def texture(images: np.ndarray) -> tuple[np.ndarray, float]:
    """Mean RGB in [0, 1] and the spread of a 3x3 high-pass of the grey image (fine grain), over the frames."""
    x = torch.from_numpy(images).float().div(255).permute(0, 3, 1, 2)
    grey = x.mean(1, keepdim=True)
    high = grey - F.avg_pool2d(grey, 3, 1, 1, count_include_pad=False)
    return x.mean((0, 2, 3)).numpy(), float(high[..., 1:-1, 1:-1].std())


def diagnose(run: Path, train_fit: bool = True) -> None:
    metrics = json.loads((run / "metrics.json").read_text())
    cfg = OmegaConf.create(metrics["config"])
    dm = instantiate(cfg.data, progress=False)
    dm.prepare_data()
    dm.setup()
    result = PseudoLabels.load(run / "checkpoints" / "pseudo_labels.npz")
    model = load_classifier(run / "checkpoints" / "classifier.ckpt")
    classes = list(dm.classes)
    class_of = np.asarray(result.cluster_to_class())
    trained_map = model.hparams.get("cluster_to_class")
    if trained_map is not None and list(trained_map) != class_of.tolist():  # pseudo labels made again after the fit
        raise ValueError(f"{run}: checkpoints/classifier.ckpt names its clusters {list(trained_map)}, "
                         f"checkpoints/pseudo_labels.npz {class_of.tolist()}: not the naming it was trained with "
                         "(stage 1 made again after the fit?)")
    clusters = [f"c{k} ({classes[class_of[k]]})" for k in range(result.n_clusters)]
    print(f"\n## {run}: {dm.scene.name}, seed {metrics['seed']}, {metrics['experiment']}; "
          f"pseudo-label NMI {metrics['cluster'].get('nmi', float('nan')):.1f}, "
          f"test accuracy {metrics.get('test', {}).get('accuracy', float('nan')):.1f} %\n")

    def predicted(split: str) -> np.ndarray:
        out = map_batches(model, dm.frames_dataloader(split), lambda b: {"logits": model(b["image"])})
        return out["logits"].argmax(1)

    truth = dm.labels("train")
    k = range(result.n_clusters)
    print("pseudo labels on the train split (columns: cluster and the class the map names it):\n")
    print(table(confusion_matrix(truth, result.labels, labels=k)[:len(classes)], classes, clusters))
    if train_fit:
        fit = predicted("train")
        print(f"\nclassifier vs its pseudo labels on the train split: {100 * np.mean(fit == result.labels):.1f} % agree")
    test_truth, test_pred = dm.labels("test"), predicted("test")
    print("\nclassifier on the test split (columns: predicted cluster):\n")
    print(table(confusion_matrix(test_truth, test_pred, labels=k)[:len(classes)], classes, clusters))
    print(f"\ntest NMI {100 * normalized_mutual_info_score(test_truth, test_pred):.1f}, "
          f"mapped accuracy {100 * np.mean(class_of[test_pred] == test_truth):.1f} %")
    looks = test_looks_unseen(dm)
    if looks is not None:
        by_look = accuracy_by_look(class_of[test_pred], test_truth, *looks)
        print(f"\ntest frames of looks the classifier was not taught: {by_look['unseen_look_share']:.1f} %; "
              f"accuracy on the taught looks {by_look['accuracy_seen_looks']:.1f} %, on the others "
              f"{by_look['accuracy_unseen_looks']:.1f} % ({by_look['boundary_frames_left_out']} boundary frames "
              "left out)\n")
        print(segment_report(dm, result, class_of[test_pred]))
    print("\n| class | train frames | train mean RGB | train grain | test frames | test mean RGB | test grain |")
    print("|---|---|---|---|---|---|---|")
    for c, name in enumerate(classes):
        cells = []
        for split in ("train", "test"):
            images = dm.splits[split].images[dm.labels(split) == c]
            rgb, grain = texture(images) if len(images) else (np.full(3, np.nan), float("nan"))
            cells += [str(len(images)), " ".join(f"{v:.2f}" for v in rgb), f"{grain:.3f}"]
        print(f"| {name} | " + " | ".join(cells) + " |")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("runs", type=Path, nargs="+")
    ap.add_argument("--no-train-fit", action="store_true",
                    help="skip naming the train split again (the classifier's agreement with its pseudo labels): "
                         "every train frame, about twice the test split's time on a default synthetic scene")
    args = ap.parse_args()
    for run in args.runs:
        diagnose(run, train_fit=not args.no_train_fit)


if __name__ == "__main__":
    main()
