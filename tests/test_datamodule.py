"""The shared DataModule: batches, normalisation from train only, per-stage thinning, one hashing per run,
pseudo-label installation, every test frame once under DDP."""

from __future__ import annotations

import logging
import re
from types import SimpleNamespace

import numpy as np
import pytest
import soundfile as sf
import torch

from helpers import make_recorded_split
from terrain.datamodules import TerrainDataModule
from terrain.datamodules import features as F
from terrain.datamodules.datamodule import UnpaddedDistributedSampler
from terrain.datamodules.scene import SceneFormatError


@pytest.fixture(scope="session")
def cache_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("cache")


@pytest.fixture
def dm(tiny_scene, cache_dir):
    """A fresh DataModule per test (the cache is shared, so this costs a memory map, not an extraction)."""
    dm = TerrainDataModule({"name": "GHC", "path": str(tiny_scene)}, data_dir=str(tiny_scene.parent),
                           cache_dir=str(cache_dir), batch_size=16, eval_batch_size=32,
                           frame_stride={"representation": 2, "classifier": 3}, val_fraction=0.1, progress=False)
    dm.prepare_data()
    dm.setup()
    return dm


def fitting(dm, stage: str):
    """Pretend a Trainer is fitting a module of ``stage`` (what Lightning sets before asking for loaders)."""
    dm.trainer = SimpleNamespace(lightning_module=SimpleNamespace(stage=stage), world_size=1)
    return dm


def test_batches(dm):
    batch = next(iter(fitting(dm, "representation").train_dataloader()))
    assert set(batch) == {"image", "mfcc", "index", "label"}
    assert batch["image"].shape == (16, 3, 128, 128) and batch["image"].dtype == torch.float32
    assert batch["mfcc"].shape == (16, 26) and batch["label"].dtype == torch.int64
    test = next(iter(dm.test_dataloader()))
    assert set(test) == {"image", "mfcc", "index", "label"} and test["index"][:3].tolist() == [0, 1, 2]


def test_each_stage_fits_on_its_own_stride(dm):
    assert dm.n_frames("train") == 240
    assert len(dm.val_indices) == 24 and dm.val_indices[0] == 216  # the last 10 % in time
    for stage, stride in (("representation", 2), ("classifier", 3)):
        indices = torch.cat([b["index"] for b in fitting(dm, stage).train_dataloader()]).sort().values
        assert indices.tolist() == list(range(0, 216, stride))
    dm.trainer = SimpleNamespace(lightning_module=torch.nn.Linear(1, 1), world_size=1)
    with pytest.raises(RuntimeError, match="a module with a `stage` attribute"):
        dm.train_dataloader()
    with pytest.raises(ValueError, match="data.frame_stride has no entry for stage 'test'"):
        dm.fit_indices("test")


def test_files_are_hashed_once_however_often_lightning_prepares(tiny_scene, cache_dir, monkeypatch):
    hashed = []
    real = F._hash_files
    monkeypatch.setattr(F, "_hash_files", lambda paths: hashed.extend(paths) or real(paths))
    dm = TerrainDataModule({"name": "GHC", "path": str(tiny_scene)}, data_dir=str(tiny_scene.parent),
                           cache_dir=str(cache_dir), progress=False)
    for _ in range(3):  # train.py, then each Trainer.fit
        dm.prepare_data()
        dm.setup()
    names = sorted(p.relative_to(tiny_scene).as_posix() for p in hashed)
    assert names == ["test/audio.wav", "test/video.mp4", "train/audio.wav", "train/video.mp4"]


def test_normalisation_uses_train_statistics_only(dm):
    train = np.concatenate([b["mfcc"].numpy() for b in dm.frames_dataloader("train")])
    test = np.concatenate([b["mfcc"].numpy() for b in dm.frames_dataloader("test")])
    np.testing.assert_allclose(train.mean(0), 0, atol=1e-4)
    np.testing.assert_allclose(train.std(0), 1, atol=1e-3)
    assert not np.allclose(test.mean(0), 0, atol=1e-2)  # test statistics were not used
    images = np.concatenate([b["image"].numpy() for b in dm.frames_dataloader("train")])
    np.testing.assert_allclose(images.mean(axis=(0, 2, 3)), 0, atol=1e-3)
    np.testing.assert_allclose(images.std(axis=(0, 2, 3)), 1, atol=1e-3)


def test_pseudo_label_installation(dm):
    labels = np.arange(240) % 3
    dm.install_pseudo_labels(labels)
    assert dm.num_pseudo_classes == 3
    batch = next(iter(dm.stage_dataloader("classifier")))
    np.testing.assert_array_equal(batch["pseudo_label"].numpy(), labels[batch["index"].numpy()])
    assert "pseudo_label" not in next(iter(dm.test_dataloader()))
    with pytest.raises(ValueError, match=r"expected one pseudo label per train frame, shape \(240,\), got \(10,\)"):
        dm.install_pseudo_labels(np.zeros(10, dtype=int))
    with pytest.raises(ValueError, match="non-negative integers"):
        dm.install_pseudo_labels(np.full(240, -1))


def test_ddp_test_loader_serves_every_frame_once(dm):
    """torch's DistributedSampler pads 150 frames over 4 ranks to 152 (two frames counted twice in Table III)."""
    seen = []
    for rank in range(4):
        dm.trainer = SimpleNamespace(world_size=4, global_rank=rank)
        loader = dm.test_dataloader()
        assert isinstance(loader.sampler, UnpaddedDistributedSampler)
        seen += torch.cat([b["index"] for b in loader]).tolist()
    assert sorted(seen) == list(range(150))


def test_split_without_labels(tmp_path):
    root = make_recorded_split(tmp_path / "unlabelled", n_frames=40)
    (root / "train" / "labels.csv").unlink()
    dm = TerrainDataModule({"name": "unlabelled"}, data_dir=str(tmp_path), cache_dir=None,
                           features={"crop_size": None}, val_fraction=0.0, progress=False)
    dm.setup()
    assert dm.labels("train") is None and dm.val_dataloader() == []
    assert "label" not in next(iter(dm.stage_dataloader("representation")))


@pytest.mark.parametrize("kwargs, message", [
    (dict(frame_stride=0), "frame_stride must be an int >= 1 or a mapping stage -> int >= 1, got 0"),
    (dict(frame_stride={"classifier": 0}), r"frame_stride must be .* got \{'classifier': 0\}"),
    (dict(frame_stride={"classifier": True}), r"frame_stride must be .* got \{'classifier': True\}"),
    (dict(val_fraction=0.7), r"val_fraction must be in \[0, 0.5\)"),
    (dict(val_fraction=False), r"val_fraction must be in \[0, 0.5\), got False"),
    (dict(features={"n_mfccs": 26}), r"unknown feature parameters \['n_mfccs'\]"),
])
def test_bad_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        TerrainDataModule({"name": "GHC"}, **kwargs)


def test_test_frames_of_another_size_than_the_train_frames_are_warned(tmp_path, caplog):
    """The fixed crop fitted on the train frames covers another field of view on test frames of another size, so
    Table III would score another view: warned naming the test split (predict warns alike)."""
    import shutil

    from terrain.datamodules.scene import write_split

    root = make_recorded_split(tmp_path / "resized", n_frames=40)
    shutil.rmtree(root / "test")
    data, rate = sf.read(str(root / "train" / "audio.wav"))
    write_split(root / "test", [np.full((120, 200, 3), 90, np.uint8)] * 40, data, rate, 30.0,
                labels=["A"] * 20 + ["B"] * 20, as_frames_folder=True)
    dm = TerrainDataModule({"name": "resized"}, data_dir=str(tmp_path), cache_dir=None,
                           features={"crop_size": None}, val_fraction=0.0, progress=False)
    with caplog.at_level(logging.WARNING):
        dm.setup()
    assert re.search(r"resized/test: frames are 200x120 but the classifier was trained on 160x160 frames",
                     caplog.text)


def test_train_and_test_audio_at_two_rates_analysed_at_their_own_are_refused(tmp_path):
    root = make_recorded_split(tmp_path / "rates", n_frames=40, rate=400)
    data, _ = sf.read(str(root / "test" / "audio.wav"))
    sf.write(str(root / "test" / "audio.wav"), data[::2], 200)
    dm = TerrainDataModule({"name": "rates"}, data_dir=str(tmp_path), cache_dir=None,
                           features={"crop_size": None, "sample_rate": None}, val_fraction=0.0, progress=False)
    with pytest.raises(SceneFormatError, match=r"rates: with data.features.sample_rate=null each recording is "
                                               r"analysed at its own rate, but they differ \(train/audio.wav 400 Hz, "
                                               r"test/audio.wav 200 Hz\)"):
        dm.setup()
