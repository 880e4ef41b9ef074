"""The one LightningDataModule over a scene's train and test splits, shared by every model.

Batches are dicts:

    image         float32 (3, S, S), standardised per channel with train-split statistics
    mfcc          float32 (n_mfcc,), standardised per coefficient with train-split statistics
    index         int64 frame index within its split
    label         int64 ground-truth class index (only when the split has labels.csv)
    pseudo_label  int64 pseudo label (train split, only once :meth:`install_pseudo_labels` was called)

The train split is cut in time: its last ``val_fraction`` of frames is the validation block (a contiguous block,
since neighbouring frames are near duplicates). ``frame_stride`` thins the fitting frames for fast CPU runs.
"""

from __future__ import annotations

import logging
from dataclasses import fields
from pathlib import Path
from typing import Any, Mapping

import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset

from terrain.datamodules.features import FeatureConfig, SplitFeatures, load_split_features
from terrain.datamodules.scene import SceneFormatError, SceneInfo, read_scene_info

log = logging.getLogger(__name__)


def resolve_scene_dir(name: str, data_dir: str | Path, synthetic: Mapping[str, Any] | None = None,
                      path: str | Path | None = None) -> Path:
    """Where a scene lives; a synthetic scene is generated there on first use.

    Recorded scenes: ``path`` if given, else ``<data_dir>/<name>``. Synthetic scenes:
    ``<data_dir>/synthetic/<name>_<size>_seed<seed>``.
    """
    if synthetic:
        # imported here: the simulator writes scenes with this package's scene format, so it imports us
        from terrain.synthetic import generate_scene, synthetic_scene_dir

        size, seed = synthetic.get("size", "default"), int(synthetic.get("seed", 0))
        scene_dir = synthetic_scene_dir(data_dir, name, size, seed)
        if not (scene_dir / "scene.yaml").is_file():
            generate_scene(scene_dir, name, size=size, seed=seed, classes=synthetic.get("classes"),
                           frames=synthetic.get("frames"))
        return scene_dir
    scene_dir = Path(path) if path else Path(data_dir) / name
    if not (scene_dir / "scene.yaml").is_file():
        raise SceneFormatError(
            f"{scene_dir / 'scene.yaml'}: missing; a recorded scene needs scene.yaml and train/ test/ folders "
            "(docs/DATASET.md), or pick a synthetic scene: scene=SH|NSH|WH|GHC|Garden|Playground|Parking"
        )
    return scene_dir


class FrameDataset(Dataset):
    def __init__(self, images: np.ndarray, mfcc: np.ndarray, indices: np.ndarray, image_mean: np.ndarray,
                 image_std: np.ndarray, labels: np.ndarray | None = None, pseudo_labels: np.ndarray | None = None):
        self.images, self.mfcc, self.indices = images, mfcc, indices
        self.mean = torch.as_tensor(image_mean, dtype=torch.float32).view(3, 1, 1)
        self.std = torch.as_tensor(image_std, dtype=torch.float32).view(3, 1, 1)
        self.labels, self.pseudo_labels = labels, pseudo_labels

    def __len__(self) -> int:
        return len(self.indices)

    def __getitem__(self, k: int) -> dict[str, torch.Tensor]:
        i = int(self.indices[k])
        image = torch.from_numpy(np.array(self.images[i])).permute(2, 0, 1).float().div_(255.0)
        item = {
            "image": (image - self.mean) / self.std,
            "mfcc": torch.from_numpy(self.mfcc[i]),
            "index": torch.tensor(i, dtype=torch.long),
        }
        if self.labels is not None:
            item["label"] = torch.tensor(int(self.labels[i]), dtype=torch.long)
        if self.pseudo_labels is not None:
            item["pseudo_label"] = torch.tensor(int(self.pseudo_labels[i]), dtype=torch.long)
        return item


class TerrainDataModule(L.LightningDataModule):
    def __init__(self, scene: Mapping[str, Any] | str, data_dir: str = "data", cache_dir: str | None = "data/cache",
                 features: Mapping[str, Any] | None = None, batch_size: int = 64, eval_batch_size: int = 256,
                 num_workers: int = 0, frame_stride: int = 1, val_fraction: float = 0.1, pin_memory: bool = False,
                 progress: bool = True):
        super().__init__()
        scene = {"name": scene} if isinstance(scene, str) else dict(scene)
        if not scene.get("name"):
            raise ValueError("scene.name is required (a synthetic preset or the directory name of a recorded scene)")
        if frame_stride < 1:
            raise ValueError(f"frame_stride must be >= 1, got {frame_stride}")
        if not 0.0 <= val_fraction < 0.5:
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
        self.frame_stride, self.val_fraction, self.progress = frame_stride, val_fraction, progress
        self.scene: SceneInfo | None = None
        self.splits: dict[str, SplitFeatures] = {}
        self.pseudo_labels: np.ndarray | None = None

    # -- loading --------------------------------------------------------------------------------------------

    def _scene_dir(self) -> Path:
        return resolve_scene_dir(self.scene_cfg["name"], self.data_dir, self.scene_cfg.get("synthetic"),
                                 self.scene_cfg.get("path"))

    def prepare_data(self) -> None:
        """Generate a synthetic scene if needed and fill the feature cache (once per node)."""
        scene = read_scene_info(self._scene_dir())
        for split in ("train", "test"):
            load_split_features(scene, split, self.feature_cfg, self.cache_dir, self.progress)

    def setup(self, stage: str | None = None) -> None:
        if self.scene is not None:
            return
        self.scene = read_scene_info(self._scene_dir())
        for split in ("train", "test"):
            self.splits[split] = load_split_features(self.scene, split, self.feature_cfg, self.cache_dir, self.progress)
        train = self.splits["train"]
        self.mfcc_mean = train.mfcc.mean(axis=0)
        self.mfcc_std = train.mfcc.std(axis=0) + 1e-6
        self.image_mean, self.image_std = _channel_stats(train.images)
        self._mfcc_norm = {s: ((f.mfcc - self.mfcc_mean) / self.mfcc_std).astype(np.float32)
                           for s, f in self.splits.items()}
        n = train.n_frames
        self._n_val = int(round(n * self.val_fraction))
        log.info("scene %s: %d train frames (%d fit, %d val), %d test frames, classes %s", self.scene.name, n,
                 n - self._n_val, self._n_val, self.splits["test"].n_frames, list(self.scene.classes))

    @property
    def fit_indices(self) -> np.ndarray:
        """Train frames the models fit on: all but the validation block, every ``frame_stride``-th."""
        return np.arange(0, self.n_frames("train") - self._n_val, self.frame_stride)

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

    @property
    def image_preprocessing(self) -> dict:
        """What a deployed camera-only model needs to prepare frames as training did."""
        return {"crop_size": self.feature_cfg.crop_size, "image_size": self.feature_cfg.image_size,
                "image_mean": [float(v) for v in self.image_mean], "image_std": [float(v) for v in self.image_std]}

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
        return FrameDataset(f.images, self._mfcc_norm[split], indices, self.image_mean, self.image_std,
                            labels=f.labels, pseudo_labels=self.pseudo_labels if split == "train" else None)

    def _loader(self, dataset: Dataset, shuffle: bool, batch_size: int) -> DataLoader:
        return DataLoader(dataset, batch_size=batch_size, shuffle=shuffle, num_workers=self.num_workers,
                          pin_memory=self.pin_memory, persistent_workers=self.num_workers > 0, drop_last=False)

    def train_dataloader(self) -> DataLoader:
        return self._loader(self._dataset("train", self.fit_indices), True, self.batch_size)

    def val_dataloader(self):
        if len(self.val_indices) == 0:
            return []
        return self._loader(self._dataset("train", self.val_indices), False, self.eval_batch_size)

    def test_dataloader(self) -> DataLoader:
        return self.frames_dataloader("test")

    def predict_dataloader(self) -> DataLoader:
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
