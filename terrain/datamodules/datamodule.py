"""The one LightningDataModule over a scene's train and test splits, shared by every model.

Batches are dicts:

    image         float32 (3, S, S), standardised per channel with train-split statistics (ImagePreprocessing)
    mfcc          float32 (n_mfcc,), standardised per coefficient with train-split statistics
    index         int64 frame index within its split
    label         int64 ground-truth class index (only when the split has labels.csv)
    pseudo_label  int64 pseudo label (train split, only once :meth:`install_pseudo_labels` was called)

The train split is cut in time: its last ``val_fraction`` of frames is the validation block (a contiguous block,
since neighbouring frames are near duplicates). ``frame_stride`` thins the fitting frames for fast CPU runs: one
int for every stage, or one per stage name (``{"representation": 2, "classifier": 3}``), the stage being the one
the LightningModule under ``Trainer.fit`` declares in its ``stage`` attribute.

The scene's files are hashed once per DataModule (the cache key): ``prepare_data`` and ``setup``, which every
``Trainer.fit`` calls, do their work the first time only.
"""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path
from typing import Any, Mapping

import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset, DistributedSampler

from terrain.checks import is_finite_number, is_int
from terrain.datamodules.features import (FeatureConfig, SplitFeatures, cache_entry, check_one_audio_rate,
                                          ensure_cached, join_recordings, read_cached, recording_features)
from terrain.datamodules.preprocessing import ImagePreprocessing
from terrain.datamodules.scene import SceneFormatError, SceneInfo, read_scene_info, split_recordings
from terrain.io import remove_stale_temporaries
from terrain.log import RankedLogger

log = RankedLogger(__name__)


def resolve_scene_dir(name: str, data_dir: str | Path, synthetic: Mapping[str, Any] | None = None,
                      path: str | Path | None = None) -> Path:
    """Where a scene lives; a synthetic scene is generated there on first use.

    Recorded scenes: ``path`` if given, else ``<data_dir>/<name>``. Synthetic scenes:
    ``<data_dir>/synthetic/<name>_<size>[_<nuisance>]_seed<seed>``.
    """
    if synthetic:
        # imported here: the simulator writes scenes with this package's scene format, so it imports us
        from terrain.synthetic import generate_scene, synthetic_scene_dir

        size, seed = synthetic.get("size", "default"), int(synthetic.get("seed", 0))
        nuisance = synthetic.get("nuisance", "hard")
        scene_dir = synthetic_scene_dir(data_dir, name, size, seed, nuisance)
        if not (scene_dir / "scene.yaml").is_file():
            if scene_dir.parent.is_dir():
                remove_stale_temporaries(scene_dir.parent)  # scenes half-written by killed runs
            generate_scene(scene_dir, name, size=size, seed=seed, classes=synthetic.get("classes"),
                           frames=synthetic.get("frames"), nuisance=nuisance)
        return scene_dir
    scene_dir = Path(path) if path else Path(data_dir) / name
    if not (scene_dir / "scene.yaml").is_file():
        raise SceneFormatError(
            f"{scene_dir / 'scene.yaml'}: missing; a recorded scene needs scene.yaml and train/ test/ folders "
            "(docs/DATASET.md), or pick a synthetic scene: scene=SH|NSH|WH|GHC|Garden|Playground|Parking"
        )
    return scene_dir


class FrameDataset(Dataset):
    def __init__(self, images: np.ndarray, mfcc: np.ndarray, indices: np.ndarray, preprocessing: ImagePreprocessing,
                 labels: np.ndarray | None = None, pseudo_labels: np.ndarray | None = None):
        self.images, self.mfcc, self.indices = images, mfcc, indices
        self.preprocessing = preprocessing
        self.labels, self.pseudo_labels = labels, pseudo_labels

    def __len__(self) -> int:
        return len(self.indices)

    def __getitem__(self, k: int) -> dict[str, torch.Tensor]:
        i = int(self.indices[k])
        item = {
            "image": self.preprocessing.normalise(self.images[i]),
            "mfcc": torch.from_numpy(self.mfcc[i]),
            "index": torch.tensor(i, dtype=torch.long),
        }
        if self.labels is not None:
            item["label"] = torch.tensor(int(self.labels[i]), dtype=torch.long)
        if self.pseudo_labels is not None:
            item["pseudo_label"] = torch.tensor(int(self.pseudo_labels[i]), dtype=torch.long)
        return item


class UnpaddedDistributedSampler(DistributedSampler):
    """Every frame on exactly one rank and none repeated, so that evaluation under DDP counts each frame once
    (torch's sampler pads with repeats to give ranks equal shares). Lightning keeps a DistributedSampler it is
    given instead of inserting its own."""

    def __iter__(self):
        return iter(range(self.rank, len(self.dataset), self.num_replicas))

    def __len__(self) -> int:
        return len(range(self.rank, len(self.dataset), self.num_replicas))


class TerrainDataModule(L.LightningDataModule):
    def __init__(self, scene: Mapping[str, Any] | str, data_dir: str = "data", cache_dir: str | None = "data/cache",
                 features: Mapping[str, Any] | None = None, batch_size: int = 64, eval_batch_size: int = 256,
                 num_workers: int = 0, frame_stride: int | Mapping[str, int] = 1, val_fraction: float = 0.1,
                 pin_memory: bool = False, progress: bool = True):
        super().__init__()
        scene = {"name": scene} if isinstance(scene, str) else dict(scene)
        if not scene.get("name"):
            raise ValueError("scene.name is required (a synthetic preset or the directory name of a recorded scene)")
        strides = list(frame_stride.values()) if isinstance(frame_stride, Mapping) else [frame_stride]
        if not strides or not all(is_int(v) and v >= 1 for v in strides):
            raise ValueError(f"frame_stride must be an int >= 1 or a mapping stage -> int >= 1, got {frame_stride}")
        if not is_finite_number(val_fraction) or not 0.0 <= val_fraction < 0.5:
            raise ValueError(f"val_fraction must be in [0, 0.5), got {val_fraction}")
        known = {f.name for f in fields(FeatureConfig)}
        unknown = set(features or {}) - known
        if unknown:
            raise ValueError(f"unknown feature parameters {sorted(unknown)}; known: {sorted(known)}")
        self.scene_cfg = scene
        self.data_dir, self.cache_dir = data_dir, cache_dir
        self.feature_cfg = FeatureConfig(**(features or {}))
        self.batch_size, self.eval_batch_size = batch_size, eval_batch_size
        self.num_workers, self.pin_memory = num_workers, pin_memory
        self.frame_stride = dict(frame_stride) if isinstance(frame_stride, Mapping) else frame_stride
        self.val_fraction, self.progress = val_fraction, progress
        self.scene: SceneInfo | None = None
        self._entries: dict[str, Path] | None = None  # cache entry of each split, hashed once
        self.splits: dict[str, SplitFeatures] = {}
        self.pseudo_labels: np.ndarray | None = None

    # -- loading --------------------------------------------------------------------------------------------

    def _scene_dir(self) -> Path:
        return resolve_scene_dir(self.scene_cfg["name"], self.data_dir, self.scene_cfg.get("synthetic"),
                                 self.scene_cfg.get("path"))

    def _prepare(self) -> None:
        """Read scene.yaml, hash each recording's files once and fill the cache; a no-op the second time."""
        if self._entries is not None:
            return
        self.scene = read_scene_info(self._scene_dir())
        check_one_audio_rate(self.scene, self.feature_cfg)
        entries: dict[Path, Path | None] = {}  # each recording (split or drive) -> its cache entry, or None: in memory
        for split in ("train", "test"):
            for recording in split_recordings(self.scene, split):
                entry = None
                if self.cache_dir is not None:
                    entry = cache_entry(self.scene, recording, self.feature_cfg, self.cache_dir)
                    if not ensure_cached(self.scene, recording, self.feature_cfg, entry, self.progress):
                        entry = None  # read-only cache: setup extracts it in memory
                entries[recording] = entry
        self._entries = entries

    def prepare_data(self) -> None:
        """Generate a synthetic scene if needed and fill the feature cache (Lightning: once per node)."""
        self._prepare()

    def setup(self, stage: str | None = None) -> None:
        if self.splits:
            return
        self._prepare()
        for split in ("train", "test"):
            parts = []
            for recording in split_recordings(self.scene, split):
                entry = self._entries[recording]
                parts.append(read_cached(self.scene, recording, entry) if entry is not None else
                             recording_features(self.scene, recording, self.feature_cfg, None, self.progress))
            self.splits[split] = join_recordings(self.scene.split_dir(split), parts)
        train = self.splits["train"]
        self.mfcc_mean = train.mfcc.mean(axis=0)
        self.mfcc_std = train.mfcc.std(axis=0) + 1e-6
        mean, std = _channel_stats(train.images)
        self.preprocessing = ImagePreprocessing(self.feature_cfg.crop_size, self.feature_cfg.image_size,
                                                tuple(float(v) for v in mean), tuple(float(v) for v in std),
                                                train.frame_size)
        test_size = self.splits["test"].frame_size  # the test frames meet the train split's fixed crop too
        if test_size is not None and (warning := self.preprocessing.field_of_view_warning(
                np.zeros((test_size[1], test_size[0], 0), np.uint8), self.scene.split_dir("test"))):
            log.warning(warning)
        self._mfcc_norm = {s: ((f.mfcc - self.mfcc_mean) / self.mfcc_std).astype(np.float32)
                           for s, f in self.splits.items()}
        n = train.n_frames
        self._n_val = int(round(n * self.val_fraction))
        drives = {s: len(f.recordings) for s, f in self.splits.items() if len(f.recordings) > 1}
        log.info("scene %s: %d train frames (%d fit, %d val), %d test frames, classes %s%s", self.scene.name, n,
                 n - self._n_val, self._n_val, self.splits["test"].n_frames, list(self.scene.classes),
                 "".join(f", {k} in {v} drives" for k, v in drives.items()))

    def stride(self, stage: str) -> int:
        if not isinstance(self.frame_stride, Mapping):  # one stride for every stage (checked in __init__)
            return int(self.frame_stride)
        if stage not in self.frame_stride:
            raise ValueError(f"data.frame_stride has no entry for stage {stage!r} (it has {sorted(self.frame_stride)})")
        return int(self.frame_stride[stage])

    def fit_indices(self, stage: str) -> np.ndarray:
        """Train frames that ``stage`` fits on: all but the validation block, every ``stride(stage)``-th."""
        return np.arange(0, self.n_frames("train") - self._n_val, self.stride(stage))

    @property
    def val_indices(self) -> np.ndarray:
        n = self.n_frames("train")
        return np.arange(n - self._n_val, n)

    # -- what models need to know ------------------------------------------------------------------------

    @property
    def classes(self) -> tuple[str, ...]:
        return self.scene.classes

    @property
    def num_classes(self) -> int:
        return len(self.scene.classes)

    @property
    def mfcc_dim(self) -> int:
        return self.feature_cfg.n_mfcc

    @property
    def image_size(self) -> int:
        return self.feature_cfg.image_size

    def n_frames(self, split: str) -> int:
        return self.splits[split].n_frames

    def labels(self, split: str) -> np.ndarray | None:
        return self.splits[split].labels

    @property
    def num_pseudo_classes(self) -> int:
        if self.pseudo_labels is None:
            raise RuntimeError("no pseudo labels installed yet")
        return int(self.pseudo_labels.max()) + 1

    def install_pseudo_labels(self, labels: np.ndarray) -> None:
        """Give every train frame a pseudo label (cluster ids 0..K-1); later train/val loaders carry them."""
        labels = np.asarray(labels)
        n = self.n_frames("train")
        if labels.shape != (n,):
            raise ValueError(f"expected one pseudo label per train frame, shape ({n},), got {labels.shape}")
        if not np.issubdtype(labels.dtype, np.integer) or labels.min() < 0:
            raise ValueError("pseudo labels must be non-negative integers")
        self.pseudo_labels = labels.astype(np.int64)

    # -- loaders -----------------------------------------------------------------------------------------

    def _dataset(self, split: str, indices: np.ndarray) -> FrameDataset:
        f = self.splits[split]
        return FrameDataset(f.images, self._mfcc_norm[split], indices, self.preprocessing, labels=f.labels,
                            pseudo_labels=self.pseudo_labels if split == "train" else None)

    def _loader(self, dataset: Dataset, shuffle: bool, batch_size: int, sampler=None) -> DataLoader:
        return DataLoader(dataset, batch_size=batch_size, shuffle=shuffle, sampler=sampler,
                          num_workers=self.num_workers, pin_memory=self.pin_memory,
                          persistent_workers=self.num_workers > 0, drop_last=False)

    def stage_dataloader(self, stage: str) -> DataLoader:
        """Shuffled batches of the train frames that ``stage`` fits on."""
        return self._loader(self._dataset("train", self.fit_indices(stage)), True, self.batch_size)

    def train_dataloader(self) -> DataLoader:
        stage = getattr(self.trainer.lightning_module if self.trainer is not None else None, "stage", None)
        if stage is None:
            raise RuntimeError("train_dataloader() serves a Trainer fitting a module with a `stage` attribute "
                               "('representation' or 'classifier'); outside a fit use stage_dataloader(stage)")
        return self.stage_dataloader(stage)

    def val_dataloader(self):
        if len(self.val_indices) == 0:
            return []
        return self._loader(self._dataset("train", self.val_indices), False, self.eval_batch_size)

    def test_dataloader(self) -> DataLoader:
        """Every test frame exactly once, also under DDP."""
        world = self.trainer.world_size if self.trainer is not None else 1
        if world == 1:
            return self.frames_dataloader("test")
        dataset = self._dataset("test", np.arange(self.n_frames("test")))
        sampler = UnpaddedDistributedSampler(dataset, world, self.trainer.global_rank, shuffle=False)
        return self._loader(dataset, False, self.eval_batch_size, sampler)

    def predict_dataloader(self) -> DataLoader:
        """The test split (``trainer.predict(model, datamodule=dm)``); terrain.predict reads videos itself."""
        return self.frames_dataloader("test")

    def frames_batch(self, split: str, indices) -> dict[str, torch.Tensor]:
        """A batch of the given frames of a split (for figures: e.g. frames spread over the whole split)."""
        dataset = self._dataset(split, np.asarray(indices, dtype=np.int64))
        return torch.utils.data.default_collate([dataset[i] for i in range(len(dataset))])

    def frames_dataloader(self, split: str) -> DataLoader:
        """Every frame of a split, in time order (for encoding, clustering and evaluation)."""
        return self._loader(self._dataset(split, np.arange(self.n_frames(split))), False, self.eval_batch_size)


def _channel_stats(images: np.ndarray, chunk: int = 512) -> tuple[np.ndarray, np.ndarray]:
    total = np.zeros(3)
    total_sq = np.zeros(3)
    count = 0
    for start in range(0, len(images), chunk):
        block = np.asarray(images[start:start + chunk], dtype=np.float64) / 255.0
        total += block.sum(axis=(0, 1, 2))
        total_sq += (block ** 2).sum(axis=(0, 1, 2))
        count += block.shape[0] * block.shape[1] * block.shape[2]
    mean = total / count
    std = np.sqrt(np.maximum(total_sq / count - mean ** 2, 1e-12))
    return mean.astype(np.float32), std.astype(np.float32)
