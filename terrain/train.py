"""`python -m terrain.train experiment=ours scene=GHC`: the method end to end.

1. features    generate the scene if synthetic, extract (or reuse cached) MFCCs and crops;
2. representation   fit the VAEs; PseudoLabelCallback clusters every train frame and installs pseudo labels;
3. classifier  fit a ResNet on images + pseudo labels;
4. test        camera-only predictions on the test split, mapped to class names by the Hungarian map fitted on the
               train split's ground truth, scored as the paper's Table III.
Everything lands in the Hydra run directory: metrics.json, pseudo_labels.csv, checkpoints/, tensorboard/.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

import hydra
import lightning as L
import torch
from hydra.utils import instantiate
from lightning.pytorch.utilities import rank_zero_only
from omegaconf import DictConfig, OmegaConf

from terrain.callbacks import PseudoLabelCallback, PseudoLabels
from terrain.callbacks.figures import confusion_figure
from terrain.io import atomic_write_json
from terrain.log import RankedLogger

log = RankedLogger(__name__)


def make_trainer(cfg: DictConfig, stage: str, callbacks: list[L.Callback]) -> L.Trainer:
    loggers = [instantiate(c, version=stage) for c in (cfg.get("logger") or {}).values()]
    return instantiate(cfg.trainer, max_epochs=cfg.stages[stage].max_epochs, callbacks=callbacks,
                       logger=loggers or False, default_root_dir=cfg.paths.output_dir,
                       enable_checkpointing=False)  # checkpoints are saved explicitly at the end of each stage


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

    # -- stage 1: representation -> pseudo labels ----------------------------------------------------------
    t = time.perf_counter()
    callbacks = {name: instantiate(c, _convert_="all") for name, c in cfg.callbacks.items()}
    pseudo_cb = callbacks["pseudo_labels"]
    if not isinstance(pseudo_cb, PseudoLabelCallback):
        raise TypeError(f"callbacks.pseudo_labels must be a PseudoLabelCallback, got {type(pseudo_cb).__name__}")
    rep_cfg = cfg.model.representation
    # a representation that clusters by itself (VaDE) has a mixture size; null = the scene's class count
    sized = {"n_clusters": dm.num_classes} if "n_clusters" in rep_cfg and rep_cfg.n_clusters is None else {}
    representation = instantiate(rep_cfg, _convert_="all", **sized)
    trainer = make_trainer(cfg, "representation", list(callbacks.values()))
    trainer.fit(representation, datamodule=dm)
    result: PseudoLabels = pseudo_cb.result
    timings["representation_s"] = time.perf_counter() - t - result.seconds
    timings["clustering_s"] = result.seconds
    metrics: dict[str, Any] = {
        "experiment": cfg.experiment_name, "scene": dm.scene.name, "seed": int(cfg.seed),
        "classes": list(dm.classes), "n_train_frames": dm.n_frames("train"), "n_test_frames": dm.n_frames("test"),
        "cluster": dict(result.metrics), "skipped_baselines": list(result.skipped_baselines),
    }
    if result.class_map is not None:
        metrics["cluster_to_class"] = [dm.classes[c] for c in result.cluster_to_class()]
    if cfg.save_checkpoints:  # optimizer and loop states included; every file loads with torch.load(weights_only=True)
        trainer.save_checkpoint(out / "checkpoints" / "representation.ckpt")

    if cfg.stages.classifier.max_epochs <= 0:  # pseudo labels only (NMI sweeps)
        return finish(cfg, out, metrics, timings, wall)

    # -- stage 2: camera-only classifier on pseudo labels --------------------------------------------------
    t = time.perf_counter()
    dm.install_pseudo_labels(result.labels)
    classifier = instantiate(cfg.model.classifier, _convert_="all", num_classes=result.n_clusters,
                             class_names=list(dm.classes), cluster_to_class=result.cluster_to_class(),
                             preprocessing=dm.preprocessing.to_dict())
    trainer = make_trainer(cfg, "classifier", [])
    trainer.fit(classifier, datamodule=dm)
    timings["classifier_s"] = time.perf_counter() - t
    if cfg.save_checkpoints:
        trainer.save_checkpoint(out / "checkpoints" / "classifier.ckpt")

    # -- test: camera only, the paper's Table III -----------------------------------------------------------
    if dm.labels("test") is not None and result.class_map is not None:
        t = time.perf_counter()
        trainer.test(classifier, datamodule=dm, verbose=False)
        timings["test_s"] = time.perf_counter() - t
        metrics["test"] = {**classifier.test_scores, "frames_per_s": dm.n_frames("test") / timings["test_s"]}
        tb = next((lg for lg in trainer.loggers if isinstance(lg, L.pytorch.loggers.TensorBoardLogger)), None)
        if tb is not None and trainer.is_global_zero:
            tb.experiment.add_figure("test/confusion", confusion_figure(metrics["test"]["confusion"], dm.classes,
                                                                        f"test split of {dm.scene.name}"))
            tb.experiment.flush()  # logged after the loop: Lightning no longer flushes this writer
    elif dm.labels("test") is not None:
        log.warning("no test scores: the train split has no labels.csv, so no map from clusters to class names "
                    "could be fitted (add train/labels.csv, or use predict's cluster ids)")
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
        try:
            return lookup_metric(metrics, cfg.get("optimized_metric"))
        except KeyError:
            if "nmi" in metrics["cluster"]:  # a labelled run without that key: a typo in optimized_metric
                raise
            log.warning("optimized_metric %s is not in metrics.json: the train split has no labels, so nothing is "
                        "scored; returning NaN", cfg.get("optimized_metric"))
            return float("nan")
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
