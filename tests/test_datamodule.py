"""The shared DataModule: batches, normalisation from train only, stride, pseudo-label installation."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from conftest import make_recorded_split
from terrain.datamodules import TerrainDataModule


@pytest.fixture(scope="module")
def dm(tiny_scene, tmp_path_factory):
    cache = tmp_path_factory.mktemp("cache")
    dm = TerrainDataModule({"name": "GHC", "path": str(tiny_scene)}, data_dir=str(tiny_scene.parent),
                           cache_dir=str(cache), batch_size=16, eval_batch_size=32, frame_stride=2,
                           val_fraction=0.1, progress=False)
    dm.prepare_data()
    dm.setup()
    return dm


def test_batches(dm):
    batch = next(iter(dm.train_dataloader()))
    assert set(batch) == {"image", "mfcc", "index", "label"}
    assert batch["image"].shape == (16, 3, 128, 128) and batch["image"].dtype == torch.float32
    assert batch["mfcc"].shape == (16, 26) and batch["label"].dtype == torch.int64
    test = next(iter(dm.test_dataloader()))
    assert set(test) == {"image", "mfcc", "index", "label"} and test["index"][:3].tolist() == [0, 1, 2]


def test_stride_and_val_block(dm):
    assert dm.n_frames("train") == 240
    assert len(dm.val_indices) == 24 and dm.val_indices[0] == 216  # the last 10 % in time
    np.testing.assert_array_equal(dm.fit_indices, np.arange(0, 216, 2))
    assert len(dm.train_dataloader().dataset) == 108
    dm.frame_stride = 4  # stages change the stride between fits
    assert len(dm.train_dataloader().dataset) == 54
    dm.frame_stride = 2


def test_normalisation_uses_train_statistics_only(dm):
    train = np.concatenate([b["mfcc"].numpy() for b in dm.frames_dataloader("train")])
    test = np.concatenate([b["mfcc"].numpy() for b in dm.frames_dataloader("test")])
    np.testing.assert_allclose(train.mean(0), 0, atol=1e-4)
    np.testing.assert_allclose(train.std(0), 1, atol=1e-3)
    assert not np.allclose(test.mean(0), 0, atol=1e-2)  # test statistics were not used
    images = np.concatenate([b["image"].numpy() for b in dm.frames_dataloader("train")])
    np.testing.assert_allclose(images.mean(axis=(0, 2, 3)), 0, atol=1e-3)


def test_pseudo_label_installation(dm):
    labels = np.arange(240) % 3
    dm.install_pseudo_labels(labels)
    assert dm.num_pseudo_classes == 3
    batch = next(iter(dm.frames_dataloader("train")))
    np.testing.assert_array_equal(batch["pseudo_label"].numpy(), labels[batch["index"].numpy()])
    assert "pseudo_label" not in next(iter(dm.test_dataloader()))
    with pytest.raises(ValueError, match=r"expected one pseudo label per train frame, shape \(240,\), got \(10,\)"):
        dm.install_pseudo_labels(np.zeros(10, dtype=int))
    with pytest.raises(ValueError, match="non-negative integers"):
        dm.install_pseudo_labels(np.full(240, -1))


def test_split_without_labels(tmp_path):
    root = make_recorded_split(tmp_path / "unlabelled", n_frames=40)
    (root / "train" / "labels.csv").unlink()
    dm = TerrainDataModule({"name": "unlabelled"}, data_dir=str(tmp_path), cache_dir=None,
                           features={"crop_size": None}, val_fraction=0.0, progress=False)
    dm.setup()
    assert dm.labels("train") is None and dm.val_dataloader() == []
    assert "label" not in next(iter(dm.train_dataloader()))


@pytest.mark.parametrize("kwargs, message", [
    (dict(frame_stride=0), "frame_stride must be >= 1"),
    (dict(val_fraction=0.7), r"val_fraction must be in \[0, 0.5\)"),
    (dict(features={"n_mfccs": 26}), r"unknown feature parameters \['n_mfccs'\]"),
])
def test_bad_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        TerrainDataModule({"name": "GHC"}, **kwargs)
