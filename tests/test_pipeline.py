"""End to end: configs compose, `experiment=ours` runs on a tiny scene, the callback, predict, recorded scenes."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from terrain.train import train

CONF = str(Path(__file__).resolve().parents[1] / "conf")
EXPERIMENTS = sorted(p.stem for p in Path(CONF, "experiment").glob("*.yaml"))


def make_cfg(tmp: Path, data_dir: Path, *overrides: str, config: str = "train"):
    with initialize_config_dir(CONF, version_base="1.3"):
        return compose(config, overrides=[
            f"paths.root_dir={tmp}", f"paths.data_dir={data_dir}", f"paths.log_dir={tmp}/logs",
            f"paths.output_dir={tmp}/run", *overrides])


@pytest.mark.slow
@pytest.mark.parametrize("experiment", EXPERIMENTS)
def test_every_experiment_runs_a_tiny_fast_version(tmp_path, data_dir, tiny_scene, experiment):
    extra = ["stages.representation.max_epochs=2", "model.representation.pretrain_epochs=1"] if "vade" in experiment else []
    cfg = make_cfg(tmp_path, data_dir, f"experiment={experiment}", "debug=fast", "baselines=null", *extra)
    assert cfg.experiment_name == experiment
    train(cfg)
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["experiment"] == experiment and 0.0 <= metrics["cluster"]["nmi"] <= 100.0
    assert 0.0 <= metrics["test"]["accuracy"] <= 100.0


@pytest.fixture(scope="module")
def ours_run(tmp_path_factory, data_dir, tiny_scene):
    tmp = tmp_path_factory.mktemp("ours")
    cfg = make_cfg(tmp, data_dir, "experiment=ours", "debug=fast", "scene=GHC")
    value = train(cfg)
    return tmp / "run", value


@pytest.mark.slow
def test_ours_end_to_end_writes_metrics(ours_run):
    run, value = ours_run
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["experiment"] == "ours" and metrics["scene"] == "GHC"
    assert metrics["classes"] == ["Tile", "Carpet", "Concrete flooring", "Rough concrete"]
    assert 0.0 <= metrics["cluster"]["nmi"] <= 100.0 and value == metrics["cluster"]["nmi"]
    assert {"nmi_audio_em", "nmi_visual_em", "audio_sequence_nmi", "n_sequences"} <= set(metrics["cluster"])
    test = metrics["test"]
    assert 0.0 <= test["accuracy"] <= 100.0 and set(test["per_class"]) == set(metrics["classes"])
    assert sum(c["support"] for c in test["per_class"].values()) == metrics["n_test_frames"] == 150
    assert {"features_s", "representation_s", "clustering_s", "classifier_s", "test_s", "total_s"} <= set(metrics["timings"])
    assert (run / "checkpoints" / "classifier.ckpt").is_file() and (run / "checkpoints" / "representation.ckpt").is_file()
    assert list((run / "tensorboard" / "representation").glob("events.*"))
    assert list((run / "tensorboard" / "classifier").glob("events.*"))
    rows = list(csv.DictReader((run / "pseudo_labels.csv").open()))
    assert len(rows) == metrics["n_train_frames"] == 240
    assert set(rows[0]) == {"frame", "pseudo_label", "audio_label", "label"}


@pytest.mark.slow
def test_predict_labels_every_frame_of_a_video(ours_run, tiny_scene, tmp_path):
    from terrain.predict import predict

    run, _ = ours_run
    out = tmp_path / "pred.csv"
    summary = predict(run / "checkpoints" / "classifier.ckpt", tiny_scene / "test" / "video.mp4", out, batch_size=32)
    rows = list(csv.DictReader(out.open()))
    assert summary["frames"] == len(rows) == 150 and summary["frames_per_s"] > 0
    classes = {"Tile", "Carpet", "Concrete flooring", "Rough concrete"}
    assert {r["label"] for r in rows} <= classes
    assert all(0.0 <= float(r["confidence"]) <= 1.0 for r in rows)
    # a split directory works too, and gives the same labels
    predict(run / "checkpoints" / "classifier.ckpt", tiny_scene / "test", tmp_path / "pred2.csv")
    assert [r["label"] for r in csv.DictReader((tmp_path / "pred2.csv").open())] == [r["label"] for r in rows]


def test_predict_bad_input(tmp_path):
    from terrain.datamodules.scene import SceneFormatError
    from terrain.predict import predict

    with pytest.raises(FileNotFoundError, match=r"nope.ckpt: checkpoint missing"):
        predict(tmp_path / "nope.ckpt", tmp_path, tmp_path / "o.csv")


@pytest.mark.slow
def test_predict_missing_input(ours_run, tmp_path):
    from terrain.datamodules.scene import SceneFormatError
    from terrain.predict import predict

    run, _ = ours_run
    with pytest.raises(SceneFormatError, match=r"no_such.mp4: input missing"):
        predict(run / "checkpoints" / "classifier.ckpt", tmp_path / "no_such.mp4", tmp_path / "o.csv")
    assert not (tmp_path / "o.csv").exists()


def test_backbone_errors(tmp_path):
    import torch

    from terrain.models.components import build_resnet

    with pytest.raises(ValueError, match="unknown backbone 'vgg16'"):
        build_resnet("vgg16", 4)
    with pytest.raises(FileNotFoundError, match=r"w.pt: backbone weights file missing"):
        build_resnet("resnet18", 4, str(tmp_path / "w.pt"))
    torch.save({"conv1.weight": torch.zeros(1)}, tmp_path / "bad.pt")
    with pytest.raises((ValueError, RuntimeError), match=r"bad.pt|size mismatch"):
        build_resnet("resnet18", 4, str(tmp_path / "bad.pt"))
    good = build_resnet("resnet18", 10)
    torch.save(good.state_dict(), tmp_path / "good.pt")
    net = build_resnet("resnet18", 4, str(tmp_path / "good.pt"))  # a local file of the right shape loads, fc replaced
    assert net.fc.out_features == 4 and torch.equal(net.conv1.weight, good.conv1.weight)


@pytest.mark.slow
def test_recorded_scene_by_directory_name(tmp_path, tiny_scene):
    """A scene with no conf/scene file, laid out by hand in the documented format, runs by its name."""
    import shutil

    data = tmp_path / "data"
    shutil.copytree(tiny_scene, data / "my_lab")
    (data / "my_lab" / "scene.yaml").write_text("name: my_lab\nfps: 30\nclasses: [Tile, Carpet, Concrete flooring, Rough concrete]\n")
    cfg = make_cfg(tmp_path, data, "debug=fast", "scene=recorded", "scene.name=my_lab", "stages.classifier.max_epochs=0",
                   "baselines=null")
    train(cfg)
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["scene"] == "my_lab" and metrics["n_train_frames"] == 240 and "test" not in metrics


def test_unknown_recorded_scene_is_reported(tmp_path):
    from terrain.datamodules.scene import SceneFormatError

    cfg = make_cfg(tmp_path, tmp_path / "data", "debug=fast", "scene=recorded", "scene.name=missing_lab")
    with pytest.raises(SceneFormatError, match=r"missing_lab/scene.yaml: missing"):
        train(cfg)


def test_pseudo_label_callback_installs_labels_and_writes_csv(tmp_path, tiny_scene, data_dir):
    import lightning as L

    from terrain.callbacks import PseudoLabelCallback, encode_split
    from terrain.clustering import FeatureSwitchingClustering, FrameClustering
    from terrain.datamodules import TerrainDataModule
    from terrain.models import AudioVisualVAE

    L.seed_everything(0)
    dm = TerrainDataModule({"name": "GHC", "synthetic": {"size": "tiny", "seed": 0}}, data_dir=str(data_dir),
                           cache_dir=str(data_dir / "cache"), batch_size=32, frame_stride=4, progress=False)
    model = AudioVisualVAE(visual={"channels": [8, 16, 32, 32]})
    cb = PseudoLabelCallback(FeatureSwitchingClustering(4), output_dir=tmp_path, log_embeddings=False,
                             baselines={"audio_em": FrameClustering("em", ["audio"], 4)})
    trainer = L.Trainer(max_epochs=1, logger=False, enable_checkpointing=False, enable_progress_bar=False,
                        enable_model_summary=False, callbacks=[cb])
    trainer.fit(model, datamodule=dm)
    assert dm.pseudo_labels.shape == (240,)
    # the installed labels are the clusterer's labels on the encoded train split
    again = FeatureSwitchingClustering(4).fit_predict(encode_split(model, dm, "train"))
    np.testing.assert_array_equal(dm.pseudo_labels, again)
    assert set(cb.result["metrics"]) >= {"cluster/nmi", "cluster/nmi_audio_em", "cluster/n_sequences"}
    rows = list(csv.reader((tmp_path / "pseudo_labels.csv").open()))
    assert rows[0] == ["frame", "pseudo_label", "audio_label", "label"] and len(rows) == 241
    assert [int(r[1]) for r in rows[1:]] == dm.pseudo_labels.tolist()
    batch = next(iter(dm.train_dataloader()))
    np.testing.assert_array_equal(batch["pseudo_label"].numpy(), dm.pseudo_labels[batch["index"].numpy()])
