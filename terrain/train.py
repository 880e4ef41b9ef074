"""`python -m terrain.train experiment=ours scene=GHC`: the method end to end.

1. features    generate the scene if synthetic, extract (or reuse cached) MFCCs and crops;
2. representation   fit the VAEs; PseudoLabelCallback clusters every train frame and installs pseudo labels;
3. classifier  fit a ResNet on images + pseudo labels;
4. test        camera-only predictions on the test split, mapped to class names by the Hungarian map fitted on the
               train split's ground truth, scored as the paper's Table III.
Everything lands in the Hydra run directory: metrics.json, pseudo_labels.csv, checkpoints/, tensorboard/.
"""

from __future__ import annotations

import json
import logging
import os
import time
from pathlib import Path
from typing import Any

import hydra
import lightning as L
import numpy as np
import torch
from hydra.utils import instantiate
from lightning.pytorch.utilities import rank_zero_only
from omegaconf import DictConfig, OmegaConf

from terrain.callbacks.figures import confusion_figure
from terrain.clustering import HungarianMap, classification_scores, nmi
from terrain.inference import predict_probs
from terrain.io import atomic_write_json

log = logging.getLogger(__name__)


def make_trainer(cfg: DictConfig, stage: str, callbacks: list[L.Callback]) -> L.Trainer:
    loggers = [instantiate(c, version=stage) for c in (cfg.get("logger") or {}).values()]
    return instantiate(cfg.trainer, max_epochs=cfg.stages[stage].max_epochs, callbacks=callbacks,
                       logger=loggers or False, default_root_dir=cfg.paths.output_dir,
                       enable_checkpointing=False)  # checkpoints are saved explicitly at the end of each stage


def resolve_n_clusters(value: Any, datamodule) -> int | str:
    return datamodule.num_classes if value is None else value


def train(cfg: DictConfig) -> float:
    """Run all stages; returns ``cfg.optimized_metric`` from metrics.json (for sweepers)."""
    out = Path(cfg.paths.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    L.seed_everything(cfg.seed, workers=True)
    log.info("experiment %s, scene %s, seed %d: pid %d, %d torch threads -> %s", cfg.experiment_name,
             cfg.data.scene.name, cfg.seed, os.getpid(), torch.get_num_threads(), out)
    timings: dict[str, float] = {}
    wall = time.perf_counter()

    t = time.perf_counter()
    dm = instantiate(cfg.data)
    dm.prepare_data()
    dm.setup()
    timings["features_s"] = time.perf_counter() - t

    # -- stage 1: representation + pseudo labels ----------------------------------------------------------
    t = time.perf_counter()
    n_clusters = resolve_n_clusters(cfg.clustering.n_clusters, dm)
    clusterer = instantiate(cfg.clustering, n_clusters=n_clusters, random_state=cfg.seed, _convert_="all")
    baselines = {name: instantiate(c, n_clusters=resolve_n_clusters(c.get("n_clusters"), dm), random_state=cfg.seed,
                                   _convert_="all")
                 for name, c in (cfg.get("baselines") or {}).items()}
    pseudo_cb = instantiate(cfg.callbacks.pseudo_labels, clusterer=clusterer, baselines=baselines)
    extra = [instantiate(c) for k, c in cfg.callbacks.items() if k != "pseudo_labels"]
    # a representation that clusters by itself (VaDE) is told the cluster count the clustering uses
    sized = {"n_clusters": n_clusters} if "n_clusters" in cfg.model.representation else {}
    representation = instantiate(cfg.model.representation, **sized)
    dm.frame_stride = cfg.stages.representation.frame_stride
    trainer = make_trainer(cfg, "representation", [pseudo_cb, *extra])
    trainer.fit(representation, datamodule=dm)
    timings["representation_s"] = time.perf_counter() - t - pseudo_cb.result["seconds"]
    timings["clustering_s"] = pseudo_cb.result["seconds"]
    pseudo = pseudo_cb.result["labels"]
    truth = dm.labels("train")
    metrics: dict[str, Any] = {
        "experiment": cfg.experiment_name, "scene": dm.scene.name, "seed": int(cfg.seed),
        "classes": list(dm.classes), "n_train_frames": dm.n_frames("train"), "n_test_frames": dm.n_frames("test"),
        "cluster": {k.split("/", 1)[1]: v for k, v in pseudo_cb.result["metrics"].items()},
    }
    hmap = None
    cluster_names = None
    if truth is not None:
        hmap = HungarianMap().fit(truth, pseudo, dm.num_classes)
        cluster_names = [dm.classes[c] for c in hmap.mapping_]
        metrics["cluster"]["mapped_accuracy"] = 100.0 * float((hmap.transform(pseudo) == truth).mean())
        metrics["cluster_to_class"] = cluster_names
    if cfg.save_checkpoints:
        trainer.save_checkpoint(out / "checkpoints" / "representation.ckpt")

    if cfg.stages.classifier.max_epochs <= 0:  # pseudo labels only (NMI sweeps)
        return finish(cfg, out, metrics, timings, wall)

    # -- stage 2: camera-only classifier on pseudo labels --------------------------------------------------
    t = time.perf_counter()
    classifier = instantiate(cfg.model.classifier, num_classes=dm.num_pseudo_classes, cluster_names=cluster_names,
                             preprocessing=dm.image_preprocessing)
    dm.frame_stride = cfg.stages.classifier.frame_stride
    trainer = make_trainer(cfg, "classifier", [])
    trainer.fit(classifier, datamodule=dm)
    timings["classifier_s"] = time.perf_counter() - t
    if cfg.save_checkpoints:
        trainer.save_checkpoint(out / "checkpoints" / "classifier.ckpt")

    # -- test: camera only ---------------------------------------------------------------------------------
    if trainer.is_global_zero:
        t = time.perf_counter()
        probs = predict_probs(classifier, dm.frames_dataloader("test"), classifier.device)
        timings["test_s"] = time.perf_counter() - t
        test_truth = dm.labels("test")
        pred_clusters = probs.argmax(1)
        metrics["test"] = {"frames_per_s": len(probs) / timings["test_s"]}
        if test_truth is not None and hmap is not None:
            scores = classification_scores(test_truth, hmap.transform(pred_clusters), dm.classes)
            scores["nmi"] = nmi(test_truth, pred_clusters)
            metrics["test"].update(scores)
            tb = next((lg for lg in trainer.loggers if isinstance(lg, L.pytorch.loggers.TensorBoardLogger)), None)
            if tb is not None:
                tb.log_metrics({"test/accuracy": scores["accuracy"], "test/macro_f1": scores["macro_f1"],
                                "test/nmi": scores["nmi"]}, step=trainer.global_step)
                tb.experiment.add_figure("test/confusion", confusion_figure(scores["confusion"], dm.classes,
                                                                            f"test split of {dm.scene.name}"))
                tb.experiment.flush()  # logged after fit: Lightning no longer flushes this writer
    return finish(cfg, out, metrics, timings, wall)


def finish(cfg: DictConfig, out: Path, metrics: dict, timings: dict, wall: float) -> float:
    """Write metrics.json (rank 0) and return the metric a sweeper optimises."""
    timings["total_s"] = time.perf_counter() - wall
    metrics["timings"] = timings
    if rank_zero_only.rank == 0:
        metrics["config"] = OmegaConf.to_container(cfg, resolve=True)
        atomic_write_json(out / "metrics.json", metrics)
        log.info("NMI %.1f, test %s; wrote %s", metrics["cluster"].get("nmi", float("nan")),
                 {k: round(v, 1) for k, v in metrics.get("test", {}).items() if isinstance(v, float)},
                 out / "metrics.json")
        return lookup_metric(metrics, cfg.get("optimized_metric"))
    return float("nan")  # other DDP ranks: the sweeper reads rank 0's value


def lookup_metric(metrics: dict, name: str | None) -> float:
    """``"cluster/nmi"`` -> metrics["cluster"]["nmi"]."""
    if not name:
        return float("nan")
    node: Any = metrics
    for part in name.split("/"):
        if not isinstance(node, dict) or part not in node:
            raise KeyError(f"optimized_metric {name!r} is not in metrics.json (top-level keys: {sorted(metrics)})")
        node = node[part]
    return float(node)


# An absolute path, so that Hydra finds conf/ also when main is imported from terrain.train (see below).
CONF_DIR = str(Path(__file__).resolve().parents[1] / "conf")


@hydra.main(version_base="1.3", config_path=CONF_DIR, config_name="train")
def main(cfg: DictConfig) -> float:
    torch.set_float32_matmul_precision("high")
    if cfg.get("threads"):
        torch.set_num_threads(int(cfg.threads))
    return train(cfg)


if __name__ == "__main__":
    # Run the importable terrain.train.main, not this __main__ copy: process launchers (joblib, submitit) then
    # pickle the task by reference, not by value with every global it touches (some torch objects do not pickle).
    from terrain.train import main as task

    task()
