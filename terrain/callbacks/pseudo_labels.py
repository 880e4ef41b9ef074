"""PseudoLabelCallback: at the end of representation training, encode every train frame and cluster it.

Thin by design: the clustering itself is terrain.clustering. The outcome is one :class:`PseudoLabels` object,
computed once (on rank 0, then broadcast under DDP) and handed forward by the pipeline, which installs its labels
into the DataModule for the classifier stage. The callback never changes the DataModule.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from collections.abc import Sequence
from typing import Any, Mapping

import lightning as L
import numpy as np
import torch
from joblib import Parallel, delayed
from lightning.pytorch.loggers import TensorBoardLogger
from sklearn.base import clone
from threadpoolctl import threadpool_limits

from terrain.callbacks.figures import timeline_figure
from terrain.clustering import HungarianMap, merge_errors, nmi, sequence_ceiling_nmi, true_run_merge_nmi
from terrain.inference import map_batches
from terrain.io import atomic_path, atomic_write_csv
from terrain.log import RankedLogger
from terrain.models.components import IMAGE_STATS_KEY, image_statistics

log = RankedLogger(__name__)
MFCC_KEY = "mfcc"  # the frames' standardised MFCCs (the datamodule's batch key), beside the latents


def encode_split(module: L.LightningModule, datamodule, split: str = "train") -> dict[str, np.ndarray]:
    """The representation's features of every frame of a split, in time order, by feature key, and two that are
    not learned: the frames' colour and texture statistics (``image_stats``: what ``visual_keys: [visual,
    image_stats]`` adds to eq. 3's visual side, as ours_plus's members do) and the standardised MFCCs the audio
    VAE is fed (``mfcc``: what ``audio_keys`` can put on eq. 3's audio side)."""
    def encode(batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        return {**module.encode(batch), IMAGE_STATS_KEY: image_statistics(batch["image"]), MFCC_KEY: batch["mfcc"]}

    return map_batches(module, datamodule.frames_dataloader(split), encode)


def for_scene(clusterer: Any, n_classes: int) -> Any:
    """A clusterer whose ``n_clusters`` is None (the configs' "the scene's class count") gets ``n_classes``;
    others are returned as they are."""
    params = clusterer.get_params(deep=False)
    if "n_clusters" in params and params["n_clusters"] is None:
        return clone(clusterer).set_params(n_clusters=n_classes)
    return clusterer


@dataclass
class PseudoLabels:
    """What stage 1 hands forward: one cluster id per train frame, and why it is what it is.

    ``metrics`` are the logged ``cluster/<name>`` values without the prefix (metrics.json's ``cluster`` block).
    ``class_map`` maps cluster ids to class indices; fitted on the train split's ground truth, for reporting only
    (None when the split has no labels).
    """

    labels: np.ndarray  # (N,) int64 cluster id per train frame
    audio_labels: np.ndarray | None  # (N,) the sequence EM's component per frame, where the clusterer has one
    sequence_ids: np.ndarray | None  # (N,) sequence index per frame, where the clusterer has sequences
    features: dict[str, np.ndarray]  # the train frames as the clusterers saw them (latents, image_stats, mfcc), by key
    baseline_labels: dict[str, np.ndarray] = field(default_factory=dict)
    skipped_baselines: list[str] = field(default_factory=list)  # need feature keys the representation lacks
    metrics: dict[str, float] = field(default_factory=dict)
    class_map: HungarianMap | None = None
    seconds: float = 0.0  # encoding + clustering wall time (set by the callback)

    @property
    def n_clusters(self) -> int:
        return int(self.labels.max()) + 1

    def cluster_to_class(self) -> list[int] | None:
        return None if self.class_map is None else [int(c) for c in self.class_map.mapping_]

    def cluster_to_majority_class(self) -> list[int] | None:
        """Each cluster's majority class on the train split (many-to-one; for the diagnostic test accuracy)."""
        majority = getattr(self.class_map, "majority_", None)
        return None if majority is None else [int(c) for c in majority]

    def save(self, path: str | Path) -> None:
        """What later stages need (labels, sequences, map, metrics), as plain arrays: a resumed run reads it back
        with ``allow_pickle=False``. The features and baseline labels stay out (metrics.json has their scores)."""
        empty = np.zeros(0, dtype=np.int64)
        meta = {"metrics": self.metrics, "skipped_baselines": self.skipped_baselines, "seconds": self.seconds}
        with atomic_path(path) as tmp:
            with tmp.open("wb") as f:
                np.savez(f, labels=self.labels,
                         audio_labels=empty if self.audio_labels is None else self.audio_labels,
                         sequence_ids=empty if self.sequence_ids is None else self.sequence_ids,
                         class_map=empty if self.class_map is None else self.class_map.mapping_,
                         majority_map=getattr(self.class_map, "majority_", empty),
                         meta=np.array(json.dumps(meta)))

    @classmethod
    def load(cls, path: str | Path) -> "PseudoLabels":
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        meta = json.loads(str(arrays["meta"]))
        class_map = None
        if len(arrays["class_map"]):
            class_map = HungarianMap()
            class_map.mapping_ = arrays["class_map"].astype(np.int64)
            if len(arrays.get("majority_map", ())):  # absent from files written before 2026-12-17
                class_map.majority_ = arrays["majority_map"].astype(np.int64)
        return cls(labels=arrays["labels"].astype(np.int64),
                   audio_labels=arrays["audio_labels"] if len(arrays["audio_labels"]) else None,
                   sequence_ids=arrays["sequence_ids"] if len(arrays["sequence_ids"]) else None, features={},
                   skipped_baselines=list(meta["skipped_baselines"]), metrics=dict(meta["metrics"]),
                   class_map=class_map, seconds=float(meta["seconds"]))


def drive_kwargs(recording_ids: np.ndarray | None) -> dict:
    """The fit keyword for a split of several drives (sequences never run across a drive boundary); none for one
    drive, so that a clusterer written for one recording keeps its fit(X, y=None)."""
    several = recording_ids is not None and len(np.unique(recording_ids)) > 1
    return {"recording_ids": recording_ids} if several else {}


def _comparable_params(estimator: Any) -> dict:
    """An estimator's parameters (nested ones as ``estimator__<name>``) with tuples and configs' lists alike."""
    return {k: list(v) if isinstance(v, Sequence) and not isinstance(v, str) else v
            for k, v in estimator.get_params().items() if not hasattr(v, "get_params")}


def cluster(features: Mapping[str, np.ndarray], clusterer: Any, baselines: Mapping[str, Any], truth: np.ndarray | None,
            n_classes: int, lag_ceiling_nmi: float | None = None, recording_ids: np.ndarray | None = None,
            n_jobs: int | None = None, true_lag_frames: int | None = None) -> PseudoLabels:
    """Fit the clusterer (and the baselines that have their feature keys) and score everything against ``truth``.

    ``n_jobs``: the baselines are fitted that many at a time, in threads under one BLAS thread each (joblib's
    convention: -1 = one per core, None = one at a time). They come after the clusterer, so that the variants
    that share its sequence EM find it in the EM memo; every fit is seeded, so the labels do not depend on it.

    A baseline with the clusterer's own type and parameters is not fitted again: it gets the clusterer's labels.

    Besides the NMIs, ``metrics`` holds the diagnostics that say why the labels are what they are: the share of
    the frames in the largest cluster (``largest_cluster_share``; needs no labels), the share of
    sequence pairs that vision decides in eq. 3 (``switch_visual_share``), the best NMI any merge of the sequences
    could reach (``sequence_ceiling_nmi``), what the merge makes of the ground truth's runs as its sequences
    (``true_run_merge_nmi``: terrain.clustering.true_run_merge_nmi), the merge's wrong pairs and which modality
    decided them
    (``wrong_merge_pairs``, ``wrong_merge_visual_share``, ``wrong_split_*``: terrain.clustering.merge_errors), the
    applied camera-wheel lag, each modality's label-free cluster structure where it chose which modalities decide
    eq. 3 (``structure_audio``, ``structure_visual``), each candidate visual side's agreement with the audio
    where the visual descriptors were chosen (``visual_agreement_<keys>``, ``visual_descriptors``), the audio side's
    agreement with its fallback and whether the fallback replaced it (``audio_agreement``, ``audio_fallback``),
    how much a consensus's members agree (``consensus_agreement``) and how good they are (``member_nmi_min`` /
    ``_mean`` / ``_max``: a low maximum
    means every fit is wrong; a consensus below the members' mean, that the vote lost), and for synthetic scenes
    the cap of a lag-blind audio-led labelling (``lag_ceiling_nmi``) and the true camera-wheel lag
    (``true_lag_frames``, both from scene.yaml) with the applied lag's error (``lag_error_frames``: applied - true).
    """
    n_frames = len(next(iter(features.values())))
    log.info("clustering %d frames (%s) with %s", n_frames, ", ".join(f"{k} {v.shape[1]}-d" for k, v in features.items()),
             type(clusterer).__name__)
    start = time.perf_counter()
    drives = drive_kwargs(recording_ids)
    model = for_scene(clusterer, n_classes).fit(features, **drives)
    log.info("pseudo labels in %.1f s: %d clusters%s", time.perf_counter() - start, int(model.labels_.max()) + 1,
             f" from {model.n_sequences_} sequences" if hasattr(model, "n_sequences_") else "")

    own_params = _comparable_params(model)

    def fit_baseline(name: str, baseline: Any) -> np.ndarray:
        if type(baseline) is type(model) and _comparable_params(for_scene(baseline, n_classes)) == own_params:
            # the run's own clustering (the `ours` baseline of an `ours` run): seeded alike, it would repeat the
            # labels at the cost of a second fit
            log.info("baseline %s is the clustering itself", name)
            return np.asarray(model.labels_, dtype=np.int64)
        start = time.perf_counter()
        labels = np.asarray(for_scene(baseline, n_classes).fit_predict(features, **drives), dtype=np.int64)
        log.info("baseline %s in %.1f s", name, time.perf_counter() - start)
        return labels

    runnable = {name: b for name, b in baselines.items() if set(b.feature_keys) <= set(features)}
    skipped = [name for name in baselines if name not in runnable]
    with threadpool_limits(limits=1, user_api="blas"):
        fitted = Parallel(n_jobs=n_jobs, prefer="threads")(delayed(fit_baseline)(name, b)
                                                           for name, b in runnable.items())
    baseline_labels = dict(zip(runnable, fitted))
    result = PseudoLabels(labels=np.asarray(model.labels_, dtype=np.int64),
                          audio_labels=getattr(model, "audio_labels_", None),
                          sequence_ids=getattr(model, "sequence_ids_", None), features=dict(features),
                          baseline_labels=baseline_labels, skipped_baselines=skipped)
    # needs no labels: a collapse into one giant cluster (chaining; an outlier stretch keeping a cluster of its
    # own) shows in a run on the user's own recordings too
    metrics = {"n_clusters": float(result.n_clusters),
               "largest_cluster_share": float(np.bincount(result.labels).max() / len(result.labels))}
    for key, attr in (("n_sequences", "n_sequences_"), ("switch_visual_share", "visual_share_"),
                      ("lag_frames", "lag_frames_"), ("lag_gain", "lag_gain_"),
                      ("lag_at_search_bound", "lag_at_search_bound_"),
                      ("consensus_agreement", "member_agreement_")):
        value = getattr(model, attr, None)  # None or NaN: not measured by this clusterer (e.g. a fixed lag)
        if value is not None and np.isfinite(float(value)):
            metrics[key] = float(value)
    for modality, value in getattr(model, "structure_", {}).items():  # deciders="auto": why eq. 3 read what it read
        if np.isfinite(value):
            metrics[f"structure_{modality}"] = float(value)
    # visual_selection="agreement": each candidate visual side's agreement with the audio, and how many
    # descriptors the chosen one has (why eq. 3's visual side is what it is)
    for keys, value in getattr(model, "visual_agreement_", {}).items():
        metrics[f"visual_agreement_{keys.replace('+', '_')}"] = float(value)
    if getattr(model, "visual_agreement_", None):
        metrics["visual_descriptors"] = float(len(model.visual_keys_))
    # audio_fallback_keys: how far the audio side's clusters agree with its input's, and whether it was replaced
    if np.isfinite(getattr(model, "audio_agreement_", float("nan"))):
        metrics["audio_agreement"] = float(model.audio_agreement_)
        metrics["audio_fallback"] = float(model.audio_fallback_)
    if lag_ceiling_nmi is not None:
        metrics["lag_ceiling_nmi"] = float(lag_ceiling_nmi)
    if true_lag_frames is not None:
        metrics["true_lag_frames"] = float(true_lag_frames)
        if "lag_frames" in metrics:
            metrics["lag_error_frames"] = metrics["lag_frames"] - true_lag_frames
    if truth is not None:
        metrics["nmi"] = nmi(truth, result.labels)
        if result.audio_labels is not None:
            metrics["audio_sequence_nmi"] = nmi(truth, result.audio_labels)
        if hasattr(model, "members_"):
            member_nmi = [nmi(truth, member.labels_) for member in model.members_]
            metrics.update(member_nmi_min=float(np.min(member_nmi)), member_nmi_mean=float(np.mean(member_nmi)),
                           member_nmi_max=float(np.max(member_nmi)))
        if result.sequence_ids is not None:
            metrics["sequence_ceiling_nmi"] = sequence_ceiling_nmi(truth, result.sequence_ids)
        merged = true_run_merge_nmi(model, features, truth, recording_ids)
        if merged is not None:
            metrics["true_run_merge_nmi"] = merged
        if hasattr(model, "reference_distances"):  # which modality decided the merge's wrong pairs
            sequences, audio, visual = model.reference_distances()
            errors = merge_errors(truth, model.sequence_ids_, model.sequence_labels_, audio, visual, sequences)
            if not getattr(model, "switching", True):  # no minimum was taken: no modality "decided"
                errors = {k: v for k, v in errors.items() if not k.endswith("visual_share")}
            metrics.update({k: v for k, v in errors.items() if np.isfinite(v)})
        for name, labels in baseline_labels.items():
            metrics[f"nmi_{name}"] = nmi(truth, labels)
        result.class_map = HungarianMap().fit(truth, result.labels, n_classes)
        metrics["mapped_accuracy"] = 100.0 * float((result.class_map.transform(result.labels) == truth).mean())
        # each cluster named by its own majority (many-to-one): what joined and split clusters cost the naming
        metrics["purity"] = 100.0 * float((result.class_map.majority_[result.labels] == truth).mean())
    result.metrics = metrics
    return result


class PseudoLabelCallback(L.Callback):
    """At the end of representation training: :class:`PseudoLabels` for every train frame, in ``self.result``.

    ``clusterer`` makes the pseudo labels; ``baselines`` (name -> clusterer) are fitted on the same latents at the
    end and logged as ``cluster/nmi_<name>`` (a like-for-like comparison on one representation); those needing
    feature keys the representation lacks are listed in ``skipped_baselines``. A clusterer configured with
    ``n_clusters=None`` gets the scene's class count. ``every_n_epochs`` > 0 also clusters during training, only
    to log ``cluster/nmi`` as the encoders learn. ``n_jobs``: baselines fitted at once (:func:`cluster`). Writes
    ``pseudo_labels.csv`` (frame, pseudo_label, audio_label, label, recording) atomically into ``output_dir``.
    """

    def __init__(self, clusterer: Any, baselines: Mapping[str, Any] | None = None,
                 output_dir: str | Path | None = None, every_n_epochs: int = 0, log_embeddings: bool = True,
                 max_embedding_points: int = 1500, n_jobs: int | None = None):
        self.clusterer = clusterer
        self.n_jobs = n_jobs
        self.baselines = dict(baselines or {})
        self.output_dir = Path(output_dir) if output_dir else None
        self.every_n_epochs, self.log_embeddings = every_n_epochs, log_embeddings
        self.max_embedding_points = max_embedding_points
        self.result: PseudoLabels | None = None

    def on_validation_epoch_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        epoch = trainer.current_epoch + 1
        if (self.every_n_epochs and not trainer.sanity_checking and epoch % self.every_n_epochs == 0
                and epoch < trainer.max_epochs):
            self._cluster(trainer, pl_module, final=False)

    def on_train_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        self.result = self._cluster(trainer, pl_module, final=True)
        if trainer.is_global_zero:
            self._write_csv(self.result, trainer.datamodule)
            self._log_tensorboard(trainer, trainer.datamodule, self.result)
        log.info("pseudo labels: %s", {k: round(v, 2) for k, v in self.result.metrics.items()})

    def _cluster(self, trainer: L.Trainer, pl_module: L.LightningModule, final: bool) -> PseudoLabels:
        dm = trainer.datamodule
        result = None
        if trainer.is_global_zero:
            start = time.perf_counter()
            ceiling = (dm.scene.lag_ceiling_nmi or {}).get("train")
            result = cluster(encode_split(pl_module, dm, "train"), self.clusterer, self.baselines if final else {},
                             dm.labels("train"), dm.num_classes, ceiling, dm.splits["train"].recording_ids,
                             self.n_jobs, (dm.scene.camera_lag_frames or {}).get("train"))
            result.seconds = time.perf_counter() - start
        result = trainer.strategy.broadcast(result, src=0)
        if trainer.logger is not None:
            trainer.logger.log_metrics({f"cluster/{k}": v for k, v in result.metrics.items()},
                                       step=trainer.global_step)
        return result

    def _write_csv(self, result: PseudoLabels, dm) -> None:
        if self.output_dir is None:
            return
        truth = dm.labels("train")
        train = dm.splits["train"]
        atomic_write_csv(self.output_dir / "pseudo_labels.csv", [
            ["frame", "pseudo_label", "audio_label", "label", "recording"],
            *([i, int(k), "" if result.audio_labels is None else int(result.audio_labels[i]),
               "" if truth is None else dm.classes[truth[i]], train.recordings[train.recording_ids[i]]]
              for i, k in enumerate(result.labels))])

    def _log_tensorboard(self, trainer: L.Trainer, dm, result: PseudoLabels) -> None:
        logger = trainer.logger
        if not isinstance(logger, TensorBoardLogger):
            return
        writer = logger.experiment
        truth = dm.labels("train")
        rows = {"ground truth": truth} if truth is not None else {}
        for name, labels in (("pseudo labels", result.labels), ("audio EM sequences", result.audio_labels)):
            if labels is not None:
                # colours by the class each cluster maps to on this split, so rows can be compared by eye
                rows[name] = HungarianMap().fit(truth, labels, dm.num_classes).transform(labels) if truth is not None \
                    else labels
        writer.add_figure("cluster/timeline", timeline_figure(rows, dm.scene.fps, f"train split of {dm.scene.name}"),
                          global_step=trainer.global_step)
        if not self.log_embeddings:
            return
        n = len(result.labels)
        pick = np.linspace(0, n - 1, min(n, self.max_embedding_points)).astype(int)
        thumbs = torch.from_numpy(np.asarray(dm.splits["train"].images[pick])).permute(0, 3, 1, 2).float() / 255
        thumbs = torch.nn.functional.interpolate(thumbs, size=32, mode="area")
        header = ["frame", "pseudo label"] + (["ground truth"] if truth is not None else [])
        meta = [[str(i), str(result.labels[i])] + ([dm.classes[truth[i]]] if truth is not None else []) for i in pick]
        for key, z in result.features.items():
            if key in (IMAGE_STATS_KEY, MFCC_KEY):  # not latents (pixel statistics, the audio input): no projector view
                continue
            writer.add_embedding(torch.from_numpy(z[pick]), metadata=meta, metadata_header=header, label_img=thumbs,
                                 tag=f"latent_{key}", global_step=trainer.global_step)
