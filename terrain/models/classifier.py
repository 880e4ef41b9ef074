"""TerrainClassifier: a ResNet trained on images and pseudo labels; at run time the robot needs only its camera."""

from __future__ import annotations

import warnings
from functools import partial
from typing import Callable, Sequence

import lightning as L
import numpy as np
import torch
import torch.nn.functional as F

from torchmetrics import MetricCollection
from torchmetrics.classification import (MulticlassAccuracy, MulticlassConfusionMatrix, MulticlassF1Score,
                                         MulticlassPrecision, MulticlassRecall)
from torchmetrics.clustering import NormalizedMutualInfoScore

from terrain.models.components import augment_ground, build_resnet
from terrain.models.components.augment import ROTATIONS, check_light

# torchmetrics' NMI builds a sparse contingency table and torch warns on every call that it skips invariant checks
warnings.filterwarnings("ignore", message="Sparse invariant checks are implicitly disabled")
# the model summary counts parameter bytes; it cannot for bf16-mixed and says so on every fit
warnings.filterwarnings("ignore", message="Precision bf16-mixed is not supported by the model summary")


class TerrainClassifier(L.LightningModule):
    """Cross-entropy on ``batch[label_key]`` (pseudo labels by default); outputs are cluster ids.

    ``class_names`` (the scene's classes) and ``cluster_to_class`` (the Hungarian map fitted on the train split's
    ground truth) name each output for reports and predict, and map predictions to classes in ``test_step``;
    without them outputs are ``cluster k``. ``cluster_to_majority_class`` (each cluster's majority class on the
    train split, many-to-one) only adds the diagnostic ``test/accuracy_majority_map``: the test accuracy had
    joined or split pseudo-label clusters not cost any names. ``preprocessing`` (:class:`ImagePreprocessing` as a
    dict) travels in the checkpoint, so that predict prepares camera frames exactly as training did. ``augment`` applies
    :func:`augment_ground` to training batches (flips, contrast jitter and, by ``rotation``, quarter turns
    or any angle: the platform crosses a floor at any heading; by ``exposure`` and ``white_balance``, the
    camera's brightness and colour balance, on the pixel values ``preprocessing`` normalised).

    ``optimizer`` and ``scheduler`` are partials (Hydra ``_partial_``): ``optimizer(params)`` and
    ``scheduler(optimizer, total_steps=N)`` with N the fit's optimiser steps (``OneCycleLR`` takes exactly that),
    stepped every optimiser step; no scheduler = the optimiser's constant learning rate. A scheduler sets the rate
    itself (OneCycleLR: from max_lr / 25 up to max_lr and down; by default it also cycles Adam's beta1 between
    0.85 and 0.95).

    The test (the paper's Table III) is ``trainer.test``: torchmetrics accumulate over the test split (synced
    across DDP ranks), ``test/accuracy``, ``test/macro_f1``, ``test/nmi`` (and ``test/accuracy_majority_map``
    where that map was given) are logged, and ``test_scores`` holds those plus per-class precision / recall / F1 /
    support and the confusion matrix, all in percent. ``test_predictions`` holds the class named for each test
    frame (``index``, ``class``, in frame order; under DDP gathered from every rank), for scores on subsets of
    frames; the run writes it as test_predictions.csv.
    """

    stage = "classifier"  # which data.frame_stride entry the DataModule uses while this module is fitted

    def __init__(self, num_classes: int, backbone: str = "resnet50", weights_path: str | None = None,
                 optimizer: Callable[..., torch.optim.Optimizer] | None = None,
                 scheduler: Callable[..., torch.optim.lr_scheduler.LRScheduler] | None = None,
                 label_key: str = "pseudo_label",
                 augment: bool = True, rotation: str = "none", exposure: float = 0.0, white_balance: float = 0.0,
                 class_names: Sequence[str] | None = None,
                 cluster_to_class: Sequence[int] | None = None, preprocessing: dict | None = None,
                 cluster_to_majority_class: Sequence[int] | None = None):
        super().__init__()
        for name, mapping in (("cluster_to_class", cluster_to_class),
                              ("cluster_to_majority_class", cluster_to_majority_class)):
            if mapping is not None and (class_names is None or len(mapping) != num_classes or
                                        not all(0 <= c < len(class_names) for c in mapping)):
                raise ValueError(f"{name} must give each of the {num_classes} outputs a class index into "
                                 f"class_names, got {mapping!r} for {class_names!r}")
        if cluster_to_majority_class is not None and cluster_to_class is None:
            raise ValueError("cluster_to_majority_class is a diagnostic beside cluster_to_class: give both")
        if rotation not in ROTATIONS:
            raise ValueError(f"rotation must be one of {', '.join(ROTATIONS)}, got {rotation!r}")
        check_light(exposure, white_balance)
        if augment and (exposure or white_balance) and not {"image_mean", "image_std"} <= set(preprocessing or {}):
            raise ValueError("exposure and white_balance change the camera's pixel values: they need preprocessing "
                             "with the image normalisation's image_mean and image_std (ImagePreprocessing.to_dict())")
        self.save_hyperparameters(ignore=["optimizer", "scheduler"])
        # channels_last: the convolutions' fast layout on CPUs (oneDNN) and tensor cores (measured in BENCHMARKS.md)
        self.net = build_resnet(backbone, num_classes, weights_path).to(memory_format=torch.channels_last)
        self.optimizer_factory = optimizer or partial(torch.optim.AdamW, lr=1e-3, weight_decay=1e-4)
        self.scheduler_factory = scheduler
        self.test_scores: dict | None = None
        self.test_predictions: dict[str, np.ndarray] | None = None
        self._test_predicted: list[torch.Tensor] = []  # (index, class) per test batch, until the epoch ends
        if cluster_to_class is not None:
            self.register_buffer("class_of_cluster", torch.tensor(list(cluster_to_class), dtype=torch.long),
                                 persistent=False)
            n = len(class_names)
            self.test_metrics = MetricCollection({
                "accuracy": MulticlassAccuracy(n, average="micro"),
                "precision": MulticlassPrecision(n, average=None),
                "recall": MulticlassRecall(n, average=None),
                "f1": MulticlassF1Score(n, average=None),
                "confusion": MulticlassConfusionMatrix(n),
            })
            self.test_nmi = NormalizedMutualInfoScore("arithmetic")
            if cluster_to_majority_class is not None:
                self.register_buffer("majority_class_of_cluster",
                                     torch.tensor(list(cluster_to_majority_class), dtype=torch.long), persistent=False)
                self.test_accuracy_majority_map = MulticlassAccuracy(n, average="micro")

    @property
    def cluster_names(self) -> list[str]:
        """The class each output stands for (``cluster k`` where no map was fitted)."""
        names, mapping = self.hparams.class_names, self.hparams.cluster_to_class
        if mapping is None:
            return [f"cluster {k}" for k in range(self.hparams.num_classes)]
        return [names[c] for c in mapping]

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.net(images.contiguous(memory_format=torch.channels_last))

    def training_step(self, batch: dict, batch_idx: int) -> torch.Tensor:
        x, y = batch["image"], batch[self.hparams.label_key]
        if self.hparams.augment:
            p = self.hparams.preprocessing or {}
            x = augment_ground(x, self.hparams.rotation, exposure=self.hparams.exposure,
                               white_balance=self.hparams.white_balance, channel_mean=p.get("image_mean"),
                               channel_std=p.get("image_std"))
        logits = self(x)
        loss = F.cross_entropy(logits, y)
        self.log("train/loss", loss, prog_bar=True, on_step=True, on_epoch=True, batch_size=len(y))
        self.log("train/acc", (logits.argmax(1) == y).float().mean(), on_step=False, on_epoch=True, batch_size=len(y))
        return loss

    def validation_step(self, batch: dict, batch_idx: int) -> None:
        x, y = batch["image"], batch[self.hparams.label_key]
        logits = self(x)
        self.log("val/loss", F.cross_entropy(logits, y), prog_bar=True, batch_size=len(y), sync_dist=True)
        self.log("val/acc", (logits.argmax(1) == y).float().mean(), prog_bar=True, batch_size=len(y), sync_dist=True)

    def test_step(self, batch: dict, batch_idx: int) -> None:
        if not hasattr(self, "test_metrics"):
            raise RuntimeError("the test maps outputs to classes: build TerrainClassifier with class_names and "
                               "cluster_to_class (the train split's Hungarian map)")
        clusters = self(batch["image"]).argmax(1)
        self._test_predicted.append(torch.stack([batch["index"], self.class_of_cluster[clusters]]).cpu())
        self.test_metrics.update(self.class_of_cluster[clusters], batch["label"])
        self.test_nmi.update(clusters, batch["label"])
        if hasattr(self, "test_accuracy_majority_map"):
            self.test_accuracy_majority_map.update(self.majority_class_of_cluster[clusters], batch["label"])

    def _gather_test_predicted(self) -> torch.Tensor:
        """(2, n) int64 on the CPU: every test frame's index and the class named for it, from every DDP rank (the
        sampler gives each frame to one rank; ranks' shares differ by up to one frame, so they are padded for the
        gather and cut back)."""
        local = torch.cat(self._test_predicted, dim=1) if self._test_predicted else torch.zeros(2, 0, dtype=torch.long)
        # _trainer, not trainer: the property raises where the hook runs without one (unit tests call it directly)
        if self._trainer is None or self._trainer.world_size <= 1:
            return local
        counts = self.all_gather(torch.tensor(local.shape[1], device=self.device)).reshape(-1).cpu()
        padded = torch.full((2, int(counts.max())), -1, dtype=torch.long, device=self.device)
        padded[:, :local.shape[1]] = local.to(self.device)
        shares = self.all_gather(padded).reshape(len(counts), 2, -1).cpu()
        return torch.cat([share[:, :int(n)] for share, n in zip(shares, counts)], dim=1)

    def on_test_epoch_end(self) -> None:
        predicted = self._gather_test_predicted()
        order = torch.argsort(predicted[0], stable=True)
        self.test_predictions = {"index": predicted[0, order].numpy(), "class": predicted[1, order].numpy()}
        self._test_predicted = []
        m = {k: v.cpu() for k, v in self.test_metrics.compute().items()}
        confusion = m["confusion"].long()
        self.test_scores = {
            "accuracy": 100.0 * float(m["accuracy"]),
            # mean over every class, 0 where a class is neither present nor predicted (torchmetrics' "macro" would
            # leave such a class out and report a higher score)
            "macro_f1": 100.0 * float(m["f1"].mean()),
            "nmi": 100.0 * float(self.test_nmi.compute()),
            "per_class": {name: {"precision": 100.0 * float(m["precision"][i]), "recall": 100.0 * float(m["recall"][i]),
                                 "f1": 100.0 * float(m["f1"][i]), "support": int(confusion[i].sum())}
                          for i, name in enumerate(self.hparams.class_names)},
            "confusion": confusion.tolist(),
        }
        if hasattr(self, "test_accuracy_majority_map"):
            self.test_scores["accuracy_majority_map"] = 100.0 * float(self.test_accuracy_majority_map.compute())
            self.test_accuracy_majority_map.reset()
        for key in ("accuracy", "macro_f1", "nmi", "accuracy_majority_map"):
            if key in self.test_scores:
                self.log(f"test/{key}", self.test_scores[key])
        self.test_metrics.reset()
        self.test_nmi.reset()

    def predict_step(self, batch: dict, batch_idx: int) -> dict[str, torch.Tensor]:
        return {"index": batch["index"], "probs": F.softmax(self(batch["image"]), dim=1)}

    def configure_optimizers(self):
        optimizer = self.optimizer_factory(self.parameters())
        if self.scheduler_factory is None:
            return optimizer
        # stepped every optimiser step over the whole fit (e.g. OneCycleLR): the factory is given their count
        steps = self.trainer.estimated_stepping_batches
        if not np.isfinite(steps) or steps < 1:
            raise ValueError(f"model.classifier.scheduler needs a fit of known, positive length; Lightning estimates "
                             f"{steps} optimiser steps (set stages.classifier.max_epochs or trainer.max_steps, or "
                             "model.classifier.scheduler=null)")
        scheduler = self.scheduler_factory(optimizer, total_steps=int(steps))
        return {"optimizer": optimizer, "lr_scheduler": {"scheduler": scheduler, "interval": "step"}}
