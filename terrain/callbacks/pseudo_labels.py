"""PseudoLabelCallback: encode every train frame, cluster, install pseudo labels into the DataModule.

Thin by design: the clustering itself is terrain.clustering. Under DDP, rank 0 encodes and clusters and the labels
are broadcast, so every process installs the same labels.
"""

from __future__ import annotations

import csv
import io
import logging
import time
from pathlib import Path
from typing import Any

import lightning as L
import numpy as np
import torch
from lightning.pytorch.loggers import TensorBoardLogger

from terrain.callbacks.figures import timeline_figure
from terrain.clustering import HungarianMap, nmi
from terrain.io import atomic_path

log = logging.getLogger(__name__)


@torch.no_grad()
def encode_split(module: L.LightningModule, datamodule, split: str = "train") -> dict[str, np.ndarray]:
    """Posterior means of every frame of a split, in time order, per modality."""
    was_training = module.training
    module.eval()
    chunks: dict[str, list[np.ndarray]] = {}
    for batch in datamodule.frames_dataloader(split):
        batch = {k: v.to(module.device) for k, v in batch.items()}
        for modality, z in module.encode(batch).items():
            chunks.setdefault(modality, []).append(z.float().cpu().numpy())
    module.train(was_training)
    return {m: np.concatenate(c) for m, c in chunks.items()}


class PseudoLabelCallback(L.Callback):
    """At the end of representation training: pseudo labels for every train frame.

    ``every_n_epochs`` > 0 also clusters during training, only to log ``cluster/nmi`` as the encoders learn.
    ``baselines`` (name -> clusterer) are fitted on the same latents at the end and logged as
    ``cluster/nmi_<name>``: a like-for-like comparison on one representation. Baselines that need a modality the
    representation lacks are skipped.
    Writes ``pseudo_labels.csv`` (frame, pseudo_label, audio_label, label) atomically into ``output_dir``.
    """

    def __init__(self, clusterer: Any, output_dir: str | Path | None = None, every_n_epochs: int = 0,
                 log_embeddings: bool = True, max_embedding_points: int = 1500,
                 baselines: dict[str, Any] | None = None):
        self.clusterer = clusterer
        # other clusterers scored on the same latents at the end (cluster/nmi_<name>); they never set labels
        self.baselines = dict(baselines or {})
        self.output_dir = Path(output_dir) if output_dir else None
        self.every_n_epochs, self.log_embeddings = every_n_epochs, log_embeddings
        self.max_embedding_points = max_embedding_points
        self.result: dict[str, Any] | None = None

    def on_validation_epoch_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        epoch = trainer.current_epoch + 1
        if (self.every_n_epochs and not trainer.sanity_checking and epoch % self.every_n_epochs == 0
                and epoch < trainer.max_epochs):
            self.regenerate(trainer, pl_module, final=False)

    def on_train_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        self.regenerate(trainer, pl_module, final=True)

    def regenerate(self, trainer: L.Trainer, pl_module: L.LightningModule, final: bool) -> dict[str, Any]:
        dm = trainer.datamodule
        result = None
        if trainer.is_global_zero:
            start = time.perf_counter()
            features = encode_split(pl_module, dm, "train")
            self.clusterer.fit(features)
            baseline_labels = {}
            if final:
                for name, clusterer in self.baselines.items():
                    if set(clusterer.modalities) <= set(features):
                        baseline_labels[name] = np.asarray(clusterer.fit_predict(features), dtype=np.int64)
            result = {
                "baseline_labels": baseline_labels,
                "labels": np.asarray(self.clusterer.labels_, dtype=np.int64),
                "audio_labels": getattr(self.clusterer, "audio_labels_", None),
                "n_sequences": getattr(self.clusterer, "n_sequences_", None),
                "features": features,
                "seconds": time.perf_counter() - start,
            }
        result = trainer.strategy.broadcast(result, src=0)
        labels = result["labels"]
        truth = dm.labels("train")
        metrics = {"cluster/n_clusters": float(labels.max() + 1)}
        if result["n_sequences"] is not None:
            metrics["cluster/n_sequences"] = float(result["n_sequences"])
        if truth is not None:
            metrics["cluster/nmi"] = nmi(truth, labels)
            if result["audio_labels"] is not None:
                metrics["cluster/audio_sequence_nmi"] = nmi(truth, result["audio_labels"])
            for name, baseline in result["baseline_labels"].items():
                metrics[f"cluster/nmi_{name}"] = nmi(truth, baseline)
        result["metrics"] = metrics
        if trainer.logger is not None:
            trainer.logger.log_metrics(metrics, step=trainer.global_step)
        if final:
            dm.install_pseudo_labels(labels)
            self.result = result
            if trainer.is_global_zero:
                self._write_csv(labels, result["audio_labels"], truth, dm.classes)
                self._log_tensorboard(trainer, dm, result)
            log.info("pseudo labels: %s", {k: round(v, 2) for k, v in metrics.items()})
        return result

    def _write_csv(self, labels, audio_labels, truth, classes) -> None:
        if self.output_dir is None:
            return
        buf = io.StringIO()
        w = csv.writer(buf)
        w.writerow(["frame", "pseudo_label", "audio_label", "label"])
        for i, k in enumerate(labels):
            w.writerow([i, int(k), "" if audio_labels is None else int(audio_labels[i]),
                        "" if truth is None else classes[truth[i]]])
        with atomic_path(self.output_dir / "pseudo_labels.csv") as tmp:
            tmp.write_text(buf.getvalue())

    def _log_tensorboard(self, trainer: L.Trainer, dm, result: dict) -> None:
        logger = trainer.logger
        if not isinstance(logger, TensorBoardLogger):
            return
        writer = logger.experiment
        truth = dm.labels("train")
        rows = {"ground truth": truth} if truth is not None else {}
        for name, labels in (("pseudo labels", result["labels"]), ("audio EM sequences", result["audio_labels"])):
            if labels is not None:
                # colours by the class each cluster maps to on this split, so rows can be compared by eye
                rows[name] = HungarianMap().fit(truth, labels, dm.num_classes).transform(labels) if truth is not None \
                    else labels
        writer.add_figure("cluster/timeline", timeline_figure(rows, dm.scene.fps, f"train split of {dm.scene.name}"),
                          global_step=trainer.global_step)
        if not self.log_embeddings:
            return
        n = len(result["labels"])
        pick = np.linspace(0, n - 1, min(n, self.max_embedding_points)).astype(int)
        thumbs = torch.from_numpy(np.asarray(dm.splits["train"].images[pick])).permute(0, 3, 1, 2).float() / 255
        thumbs = torch.nn.functional.interpolate(thumbs, size=32, mode="area")
        header = ["frame", "pseudo label"] + (["ground truth"] if truth is not None else [])
        meta = [[str(i), str(result["labels"][i])] + ([dm.classes[truth[i]]] if truth is not None else []) for i in pick]
        for modality, z in result["features"].items():
            writer.add_embedding(torch.from_numpy(z[pick]), metadata=meta, metadata_header=header, label_img=thumbs,
                                 tag=f"latent_{modality}", global_step=trainer.global_step)
