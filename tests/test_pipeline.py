"""End to end: every experiment runs on a tiny scene, metrics.json agrees with the files it describes, predict
prepares frames as training did, bad checkpoints are refused, recorded scenes run by name."""

from __future__ import annotations

import json
import logging
import re
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from scipy.optimize import linear_sum_assignment
from sklearn.metrics import accuracy_score, f1_score, normalized_mutual_info_score

from helpers import CONF, check_test_predictions_match, make_cfg, read_csv
from terrain.train import train

EXPERIMENTS = sorted(p.stem for p in Path(CONF, "experiment").glob("*.yaml"))
GHC = ["Tile", "Carpet", "Concrete flooring", "Rough concrete"]


def check_metrics_match_files(run: Path, metrics: dict) -> None:
    """metrics.json's NMI and Hungarian map are what pseudo_labels.csv gives when recomputed independently, and its
    test scores are consistent with its own confusion matrix."""
    rows = read_csv(run / "pseudo_labels.csv")
    pseudo = np.array([int(r["pseudo_label"]) for r in rows])
    truth = np.array([metrics["classes"].index(r["label"]) for r in rows])
    assert metrics["cluster"]["nmi"] == pytest.approx(100 * normalized_mutual_info_score(truth, pseudo), abs=1e-9)
    table = np.zeros((pseudo.max() + 1, len(metrics["classes"])), int)
    np.add.at(table, (pseudo, truth), 1)
    r, c = linear_sum_assignment(-table)
    assert [metrics["cluster_to_class"][k] for k in r] == [metrics["classes"][j] for j in c]
    if "test" in metrics:
        confusion = np.array(metrics["test"]["confusion"])
        assert confusion.sum() == metrics["n_test_frames"]
        assert metrics["test"]["accuracy"] == pytest.approx(100 * np.trace(confusion) / confusion.sum(), abs=1e-4)
        assert [metrics["test"]["per_class"][c]["support"] for c in metrics["classes"]] == confusion.sum(1).tolist()
        check_test_predictions_match(run, metrics)


@pytest.mark.slow
@pytest.mark.parametrize("experiment", EXPERIMENTS)
def test_every_experiment_runs_a_tiny_fast_version(tmp_path, data_dir, tiny_scene, experiment):
    extra = ["stages.representation.max_epochs=2", "model.representation.pretrain_epochs=1"] if "vade" in experiment else []
    cfg = make_cfg(tmp_path, data_dir, f"experiment={experiment}", "debug=fast", "baselines=null", *extra)
    train(cfg)
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["experiment"] == experiment
    check_metrics_match_files(tmp_path / "run", metrics)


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
    assert metrics["experiment"] == "ours" and metrics["scene"] == "GHC" and metrics["classes"] == GHC
    assert value == metrics["cluster"]["nmi"]  # train() returns optimized_metric
    check_metrics_match_files(run, metrics)
    rows = read_csv(run / "pseudo_labels.csv")
    truth = [r["label"] for r in rows]
    assert {"nmi_audio_em", "nmi_visual_em", "nmi_ours_no_switch", "nmi_ours_plus"} <= set(metrics["cluster"])
    audio = np.array([int(r["audio_label"]) for r in rows])
    assert metrics["cluster"]["audio_sequence_nmi"] == pytest.approx(100 * normalized_mutual_info_score(truth, audio))
    assert metrics["cluster"]["n_sequences"] == 1 + np.count_nonzero(np.diff(audio))
    assert metrics["skipped_baselines"] == []
    assert sum(c["support"] for c in metrics["test"]["per_class"].values()) == metrics["n_test_frames"] == 150
    assert {"features_s", "representation_s", "clustering_s", "classifier_s", "test_s", "total_s"} <= set(metrics["timings"])
    assert (run / "checkpoints" / "classifier.ckpt").is_file() and (run / "checkpoints" / "representation.ckpt").is_file()
    assert list((run / "tensorboard" / "representation").glob("events.*"))
    # the projector shows the latents only: the image statistics and the MFCCs ride along in the features
    # (eq. 3's visual side, the audio fallback) but are no latent space
    projector = (run / "tensorboard" / "representation" / "projector_config.pbtxt").read_text()
    assert set(re.findall(r'tensor_name: "latent_(\w+?):', projector)) == {"audio", "visual"}
    assert list((run / "tensorboard" / "classifier").glob("events.*"))
    assert len(rows) == metrics["n_train_frames"] == 240 and set(rows[0]) == {"frame", "pseudo_label", "audio_label", "label", "recording"}


@pytest.mark.slow
def test_predict_is_the_test_loop_on_a_video(ours_run, data_dir, tiny_scene, tmp_path, caplog):
    """predict decodes the video itself; its labels are the test loop's (same preprocessing, same class map), its
    confidences the softmax maximum computed directly on the DataModule's frames."""
    from terrain.datamodules import TerrainDataModule
    from terrain.datamodules.scene import iter_frames
    from terrain.predict import load_classifier, predict

    run, _ = ours_run
    ckpt = run / "checkpoints" / "classifier.ckpt"
    out = tmp_path / "pred.csv"
    summary = predict(ckpt, tiny_scene / "test" / "video.mp4", out, batch_size=32, progress=False)
    rows = read_csv(out)
    assert summary["frames"] == len(rows) == 150 and [int(r["frame"]) for r in rows] == list(range(150))
    assert summary["frames_per_s"] == pytest.approx(150 / summary["seconds"])
    metrics = json.loads((run / "metrics.json").read_text())
    truth = [r["label"] for r in read_csv(tiny_scene / "test" / "labels.csv")]
    labels = [r["label"] for r in rows]
    assert 100 * accuracy_score(truth, labels) == pytest.approx(metrics["test"]["accuracy"], abs=1e-4)
    assert 100 * f1_score(truth, labels, labels=GHC, average="macro", zero_division=0) == pytest.approx(
        metrics["test"]["macro_f1"], abs=1e-4)
    model = load_classifier(ckpt)
    assert model.cluster_names == metrics["cluster_to_class"]  # the train split's Hungarian map, carried over
    assert [model.cluster_names[int(r["cluster"])] for r in rows] == labels
    dm = TerrainDataModule({"name": "GHC", "synthetic": {"size": "tiny", "seed": 0}}, data_dir=str(data_dir),
                           cache_dir=str(data_dir / "cache"), progress=False)
    dm.setup()
    with torch.no_grad():
        probs = torch.softmax(model(next(iter(dm.frames_dataloader("test")))["image"][:20]), dim=1)
    np.testing.assert_allclose([float(r["confidence"]) for r in rows[:20]], probs.max(1).values.numpy(), atol=2e-4)
    # each frame's time is index / fps, the time its audio is taken at in training (the container's 30 fps here)
    assert summary["fps"] == 30 and [r["time_s"] for r in rows[:3]] == ["0.000000", "0.033333", "0.066667"]
    assert float(rows[-1]["time_s"]) == pytest.approx(149 / 30, abs=1e-6)
    # a split directory works too, and gives the same labels
    predict(ckpt, tiny_scene / "test", tmp_path / "pred2.csv", progress=False)
    assert [r["label"] for r in read_csv(tmp_path / "pred2.csv")] == labels
    # inside a scene, scene.yaml's rate gives the times (29.97 fps: within the container's 30 over 150 frames),
    # for its split, the split's video and its frames/ folder alike
    scene = tmp_path / "scene2997"
    (scene / "test" / "frames").mkdir(parents=True)
    (scene / "scene.yaml").write_text((tiny_scene / "scene.yaml").read_text().replace("fps: 30.0", "fps: 29.97"))
    (scene / "test" / "video.mp4").symlink_to(tiny_scene / "test" / "video.mp4")
    for i, frame in zip(range(3), iter_frames(tiny_scene / "test" / "video.mp4", bgr=True)):
        cv2.imwrite(str(scene / "test" / "frames" / f"{i:06d}.png"), frame)
    for source in (scene / "test" / "video.mp4", scene / "test" / "frames"):
        summary = predict(ckpt, source, tmp_path / "pred2997.csv", progress=False)
        rows2997 = read_csv(tmp_path / "pred2997.csv")
        assert summary["fps"] == 29.97 and [r["time_s"] for r in rows2997[:3]] == ["0.000000", "0.033367", "0.066733"]
        assert [r["label"] for r in rows2997] == labels[:len(rows2997)]
    # a bare frames folder has no rate: the times stay empty, with a warning that says so
    frames = tmp_path / "frames"
    frames.mkdir()
    for i, frame in zip(range(3), iter_frames(tiny_scene / "test" / "video.mp4", bgr=True)):
        cv2.imwrite(str(frames / f"{i:06d}.png"), frame)
    with caplog.at_level(logging.WARNING):
        summary = predict(ckpt, frames, tmp_path / "pred3.csv", progress=False)
    rows3 = read_csv(tmp_path / "pred3.csv")
    assert summary["fps"] is None and [r["time_s"] for r in rows3] == ["", "", ""]
    assert [r["label"] for r in rows3] == labels[:3]
    assert re.search(r"frames: no frame rate \(a frames folder outside a scene\): time_s is left empty", caplog.text)


@pytest.mark.slow
def test_predict_refuses_bad_checkpoints_and_inputs(ours_run, tmp_path):
    from terrain.datamodules.scene import SceneFormatError
    from terrain.predict import predict

    run, _ = ours_run
    out = tmp_path / "o.csv"
    with pytest.raises(FileNotFoundError, match=r"nope.ckpt: checkpoint missing"):
        predict(tmp_path / "nope.ckpt", tmp_path, out)
    (tmp_path / "noise.ckpt").write_bytes(np.random.default_rng(0).bytes(4096))
    with pytest.raises(ValueError, match=r"noise.ckpt: refused: not a checkpoint of plain tensors"):
        predict(tmp_path / "noise.ckpt", tmp_path, out)
    with pytest.raises(ValueError, match=r"representation.ckpt: not a classifier checkpoint"):
        predict(run / "checkpoints" / "representation.ckpt", tmp_path, out)
    with pytest.raises(SceneFormatError, match=r"no_such.mp4: input missing"):
        predict(run / "checkpoints" / "classifier.ckpt", tmp_path / "no_such.mp4", out)
    assert not out.exists()


class _RunsCode:
    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (self.marker,))


def test_predict_never_runs_code_from_a_checkpoint(tmp_path):
    """A pickle whose loading would call a function is refused, and the function never ran."""
    from terrain.predict import predict

    marker = tmp_path / "code_ran"
    torch.save({"state_dict": {}, "hyper_parameters": _RunsCode(marker)}, tmp_path / "evil.ckpt")
    with pytest.raises(ValueError, match=r"evil.ckpt: refused: not a checkpoint of plain tensors"):
        predict(tmp_path / "evil.ckpt", tmp_path, tmp_path / "o.csv")
    assert not marker.exists()


def test_backbone_errors(tmp_path):
    from terrain.models.components import build_resnet

    with pytest.raises(ValueError, match="unknown backbone 'vgg16'"):
        build_resnet("vgg16", 4)
    with pytest.raises(FileNotFoundError, match=r"w.pt: backbone weights file missing"):
        build_resnet("resnet18", 4, str(tmp_path / "w.pt"))
    good = build_resnet("resnet18", 10)
    state = good.state_dict()
    torch.save({**state, "conv1.weight": torch.zeros(1)}, tmp_path / "shape.pt")
    with pytest.raises(ValueError, match=r"shape.pt: not resnet18 weights .*wrong shapes \['conv1.weight \(1,\) vs"):
        build_resnet("resnet18", 4, str(tmp_path / "shape.pt"))
    torch.save({k: v for k, v in state.items() if k != "layer1.0.conv1.weight"}, tmp_path / "part.pt")
    with pytest.raises(ValueError, match=r"part.pt: not resnet18 weights \(missing \['layer1.0.conv1.weight'\]"):
        build_resnet("resnet18", 4, str(tmp_path / "part.pt"))
    torch.save(state, tmp_path / "good.pt")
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


def test_test_predictions_refuse_frames_twice_out_of_order_outside_or_with_a_gap(tmp_path, caplog):
    """test_predictions.csv's rows must be the split's frames, each once: a frame twice (a sampler that pads with
    repeats), out of order, outside the split, or a gap (a gather that kept one DDP rank's share) is refused by
    name, and nothing is written. A test loop cut short (limit_test_batches) names the first frames: written,
    with a warning."""
    from types import SimpleNamespace

    from terrain.train import write_test_predictions

    dm = SimpleNamespace(labels=lambda split: np.array([0, 1, 0]), n_frames=lambda split: 3, classes=["A", "B"],
                         splits={"test": SimpleNamespace(recordings=["d"], recording_ids=np.zeros(3, int))})
    for index, message in (([0, 1, 1], "named test frame 1 twice or out of frame order"),
                           ([1, 0, 2], "named test frame 0 twice or out of frame order"),
                           ([0, 3], "named test frame 3, outside the test split's 3 frames"),
                           ([-1, 0], "named test frame -1, outside the test split's 3 frames"),
                           ([0, 2], "named 2 of the test split's 3 frames, not the first 2: test frame 1 is "
                                    "missing")):
        with pytest.raises(RuntimeError, match=message):
            write_test_predictions(tmp_path / "t.csv", dm, {"index": np.array(index), "class": np.zeros(len(index), int)})
    assert not list(tmp_path.iterdir())
    write_test_predictions(tmp_path / "t.csv", dm, {"index": np.arange(3), "class": np.array([1, 1, 0])})
    assert read_csv(tmp_path / "t.csv") == [{"frame": "0", "label": "A", "predicted": "B", "recording": "d"},
                                            {"frame": "1", "label": "B", "predicted": "B", "recording": "d"},
                                            {"frame": "2", "label": "A", "predicted": "A", "recording": "d"}]
    with caplog.at_level("WARNING"):
        write_test_predictions(tmp_path / "t.csv", dm, {"index": np.array([0, 1]), "class": np.array([1, 0])})
    assert "holds 2 of the test split's 3 frames" in caplog.text
    assert [r["frame"] for r in read_csv(tmp_path / "t.csv")] == ["0", "1"]


@pytest.mark.filterwarnings("ignore:You are trying to `self.log\\(\\)`")  # the epoch-end hook runs without a Trainer here
def test_macro_f1_counts_a_class_the_test_split_lacks_as_zero():
    """The paper's macro F1 averages over every terrain class; torchmetrics' own "macro" would drop a class that
    is neither in the split nor predicted, and report more."""
    from sklearn.metrics import f1_score

    from terrain.models import TerrainClassifier

    model = TerrainClassifier(2, backbone="resnet18", class_names=["A", "B", "C"], cluster_to_class=[0, 1])
    truth = torch.tensor([0, 0, 1, 1, 1, 0])
    logits = torch.tensor([[2.0, 0], [2, 0], [0, 2], [2, 0], [0, 2], [0, 2]])
    batches = iter([logits[3:], logits[:3]])
    model.forward = lambda images: next(batches)
    model.test_step({"image": torch.zeros(3, 3, 8, 8), "label": truth[3:], "index": torch.arange(3, 6)}, 0)
    model.test_step({"image": torch.zeros(3, 3, 8, 8), "label": truth[:3], "index": torch.arange(3)}, 1)
    model.on_test_epoch_end()
    pred = logits.argmax(1).numpy()
    # each frame's named class in frame order, whatever order the batches came in (for scores on subsets of
    # frames: classifier_seeds' accuracy by look; test_predictions.csv)
    assert model.test_predictions["index"].tolist() == list(range(6))
    assert model.test_predictions["class"].tolist() == pred.tolist()  # cluster_to_class is the identity here
    assert model.test_scores["macro_f1"] == pytest.approx(
        100 * f1_score(truth.numpy(), pred, labels=[0, 1, 2], average="macro", zero_division=0), abs=1e-4)
    assert model.test_scores["per_class"]["C"] == {"precision": 0.0, "recall": 0.0, "f1": 0.0, "support": 0}


@pytest.mark.filterwarnings("ignore:You are trying to `self.log\\(\\)`")
def test_the_majority_map_accuracy_is_a_second_score_beside_the_one_to_one_one():
    from terrain.models import TerrainClassifier

    # three outputs; outputs 0 and 1 are both mostly class 0 on the train split, so the one-to-one map names 1 "B"
    model = TerrainClassifier(3, backbone="resnet18", class_names=["A", "B", "C"], cluster_to_class=[0, 1, 2],
                              cluster_to_majority_class=[0, 0, 2])
    truth = torch.tensor([0, 0, 0, 1, 2, 2])
    logits = torch.nn.functional.one_hot(torch.tensor([0, 1, 1, 1, 2, 2]), 3).float()
    model.forward = lambda images: logits
    model.test_step({"image": torch.zeros(6, 3, 8, 8), "label": truth, "index": torch.arange(6)}, 0)
    model.on_test_epoch_end()
    assert model.test_scores["accuracy"] == pytest.approx(100 * 4 / 6)  # frames 1, 2 named B
    assert model.test_scores["accuracy_majority_map"] == pytest.approx(100 * 5 / 6)  # only frame 3 (B named A)
    without = TerrainClassifier(3, backbone="resnet18", class_names=["A", "B", "C"], cluster_to_class=[0, 1, 2])
    without.forward = lambda images: logits
    without.test_step({"image": torch.zeros(6, 3, 8, 8), "label": truth, "index": torch.arange(6)}, 0)
    without.on_test_epoch_end()
    assert "accuracy_majority_map" not in without.test_scores


@pytest.mark.parametrize("kwargs, message", [
    (dict(cluster_to_majority_class=[0, 0, 2]),
     "cluster_to_majority_class is a diagnostic beside cluster_to_class: give both"),
    (dict(cluster_to_class=[0, 1, 2], cluster_to_majority_class=[0, 3, 2]),
     r"cluster_to_majority_class must give each of the 3 outputs a class index into class_names, got \[0, 3, 2\]"),
    (dict(cluster_to_class=[0, 1]), r"cluster_to_class must give each of the 3 outputs a class index"),
])
def test_bad_class_maps_are_refused(kwargs, message):
    from terrain.models import TerrainClassifier

    with pytest.raises(ValueError, match=message):
        TerrainClassifier(3, backbone="resnet18", class_names=["A", "B", "C"], **kwargs)


def test_predict_names_an_old_checkpoint_as_old(tmp_path):
    from omegaconf import OmegaConf

    from terrain.predict import predict

    torch.save({"state_dict": {}, "hyper_parameters": {"cluster_names": OmegaConf.create(["Tile"])}},
               tmp_path / "old.ckpt")
    with pytest.raises(ValueError, match=r"old.ckpt: refused: written by a terrain.train before 2026-12-13"):
        predict(tmp_path / "old.ckpt", tmp_path, tmp_path / "o.csv")


@pytest.mark.slow
def test_unlabelled_train_split_runs_and_says_why_nothing_is_scored(tmp_path, tiny_scene, caplog):
    import shutil

    data = tmp_path / "data"
    shutil.copytree(tiny_scene, data / "no_labels")
    (data / "no_labels" / "train" / "labels.csv").unlink()
    cfg = make_cfg(tmp_path, data, "debug=fast", "scene=recorded", "scene.name=no_labels", "baselines=null")
    with caplog.at_level("WARNING"):
        value = train(cfg)
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert np.isnan(value) and "nmi" not in metrics["cluster"] and "test" not in metrics
    assert not (tmp_path / "run" / "test_predictions.csv").exists()  # no map to class names: nothing to name
    assert "the train split has no labels.csv, so no map from clusters to class names" in caplog.text
    assert "optimized_metric cluster/nmi is not in metrics.json" in caplog.text


def test_classifier_schedule_spans_the_whole_fit_and_steps_per_batch():
    """The factory gets the fit's optimiser steps (a per-epoch count would leave OneCycleLR's annealing unfinished
    or raise when stepped past it) and asks Lightning to step it per optimiser step, not per epoch; a fit of
    unknown length is refused with a message (the end-to-end runs fit with the default schedule)."""
    from functools import partial
    from types import SimpleNamespace

    from terrain.models import TerrainClassifier

    model = TerrainClassifier(2, backbone="resnet18",
                              scheduler=partial(torch.optim.lr_scheduler.OneCycleLR, max_lr=1e-3))
    model._trainer = SimpleNamespace(estimated_stepping_batches=12)
    config = model.configure_optimizers()
    scheduler = config["lr_scheduler"]["scheduler"]
    assert config["lr_scheduler"]["interval"] == "step" and scheduler.total_steps == 12
    assert scheduler.optimizer is config["optimizer"]
    assert isinstance(TerrainClassifier(2, backbone="resnet18").configure_optimizers(), torch.optim.AdamW)
    model._trainer = SimpleNamespace(estimated_stepping_batches=float("inf"))
    with pytest.raises(ValueError, match=r"scheduler needs a fit of known, positive length; Lightning estimates inf"):
        model.configure_optimizers()


@pytest.mark.slow
def test_bench_diagnostics_reproduce_the_finished_run(ours_run, monkeypatch, capsys):
    """The bench/ scripts that RESULTS' tables come from read a finished run as it ran: re-encoding its train split
    and fitting the shipped `ours` (select_variant's "median x4", merge_diagnose's run clustering) gives the NMI,
    sequence ceiling and true-run merge NMI the run logged (a wrong split, config or checkpoint in
    bench/finished_runs.py, or a candidate drifting from conf/clustering/ours.yaml, shows here), and merge_diagnose's `ours_plus` gives the logged consensus
    and, as its members' mean, lag_diagnose's. latent_factors, error_kinds and lag_diagnose are otherwise only run
    through: shares in range, the route's lag frames, and the true lag of the run's own scene and split. A lag estimate refused at the search bound
    is marked and left out of the lag error, and merge_diagnose refuses a clusterer that is no eq. 3 fit by name."""
    import importlib
    import re

    run, _ = ours_run
    logged = json.loads((run / "metrics.json").read_text())["cluster"]
    importlib.import_module("select_variant").main([str(run)], only=["median x4"])
    line = next(l for l in capsys.readouterr().out.splitlines() if l.startswith("GHC seed"))
    nmi_, ceiling = map(float, re.search(r"median x4 ([\d.]+) \(ceiling ([\d.]+)", line).groups())
    assert nmi_ == pytest.approx(logged["nmi"], abs=0.051)
    assert ceiling == pytest.approx(logged["sequence_ceiling_nmi"], abs=0.051)
    true_run_merge = float(re.search(r"median x4 [\d.]+ \(.*?true-run merge ([\d.]+)", line).group(1))
    assert true_run_merge == pytest.approx(logged["true_run_merge_nmi"], abs=0.051)

    importlib.import_module("merge_diagnose").main([str(run)], "run")
    diagnosed = json.loads(capsys.readouterr().out.splitlines()[0])
    assert diagnosed["nmi"] == pytest.approx(logged["nmi"], abs=1e-3)
    assert diagnosed["ceiling"] == pytest.approx(logged["sequence_ceiling_nmi"], abs=1e-3)

    importlib.import_module("latent_factors").main([str(run)])
    row = next(l for l in capsys.readouterr().out.splitlines() if l.startswith("| GHC"))
    shares = [float(v) for v in row.strip(" |").split("|")[1:]]
    assert len(shares) >= 4 and all(-1e-6 <= v <= 100 + 1e-6 for v in shares)

    # error_kinds: the shipped ours's NMI as logged; the lag frames are the route's frames where the wheel is on
    # another class than the camera shows (read from the scene itself here); the stretch errors' split covers them
    error_kinds = importlib.import_module("error_kinds")
    error_kinds.main([str(run)], only=["median x4"])
    row = next(l for l in capsys.readouterr().out.splitlines() if l.startswith("| GHC") and "| median x4 |" in l)
    cells = [c.strip() for c in row.strip(" |").split("|")]
    assert float(cells[3]) == pytest.approx(logged["nmi"], abs=0.051)
    (_, route), = importlib.import_module("finished_runs").synthetic_runs([str(run)])
    lag_share = float(cells[1].split(",")[0])
    assert lag_share == pytest.approx(100 * (route.frame_wheel_class != route.frame_camera_class).mean(), abs=0.051)
    column = dict(zip(error_kinds.COLUMNS, map(float, cells[3:])))
    assert sum(column[c] for c in error_kinds.STRETCH_BY) == pytest.approx(column["stretch"], abs=0.3)

    lag = importlib.import_module("lag_diagnose")
    lag.main([str(run)], lag.ROOT / "conf" / "clustering" / "ours_plus.yaml")
    row = next(l for l in capsys.readouterr().out.splitlines() if l.startswith("| GHC"))
    assert int(row.split("|")[4]) == logged["true_lag_frames"]
    low, mean, high = map(float, row.split("|")[11].split("/"))  # ours_plus's nine members
    assert 0 <= low <= mean <= high <= 100
    at_zero, at_true = map(float, row.split("|")[12].split("/"))  # their mean at lag 0 and at the true lag
    assert 0 <= at_zero <= 100 and 0 <= at_true <= 100
    if int(row.split("|")[5].split()[0]) == 0:  # estimated (or refused) lag 0: the same fits as at lag 0
        assert at_zero == pytest.approx(mean, abs=0.051)

    # ours_plus through merge_diagnose: its consensus is the run's logged baseline, its row the members' mean
    importlib.import_module("merge_diagnose").main([str(run)], "ours_plus")
    members = json.loads(capsys.readouterr().out.splitlines()[0])
    assert members["consensus_nmi"] == pytest.approx(logged["nmi_ours_plus"], abs=1e-3)
    assert members["nmi"] == pytest.approx(mean, abs=0.051)

    # an estimate refused at the search bound (lag 0 applied) is marked, and is no estimate in the lag error
    import terrain.clustering.estimators as estimators
    from terrain.clustering.lag import LagEstimate

    def at_the_bound(audio, visual, max_lag, *args, **kwargs):
        return LagEstimate(frames=0, gain=0.0, curve=np.zeros(max_lag + 1), at_search_bound=True)

    monkeypatch.setattr(estimators, "estimate_lag", at_the_bound)
    lag.main([str(run)], lag.ROOT / "conf" / "clustering" / "ours_plus.yaml")
    out = capsys.readouterr().out
    row = next(l for l in out.splitlines() if l.startswith("| GHC"))
    assert row.split("|")[5].strip() == "0 (search bound: not applied)"
    assert "lag error over" not in out  # the run's only estimate was refused: no error to report

    # a clusterer that is no eq. 3 fit has nothing for merge_diagnose to explain: refused with its name
    with pytest.raises(SystemExit, match=r"merge_diagnose explains eq. 3 fits; --clusterer audio_kmeans on run "
                                         r".* is a FrameClustering: pass a FeatureSwitchingClustering baseline"):
        importlib.import_module("merge_diagnose").main([str(run)], "audio_kmeans")


@pytest.mark.slow
def test_classifier_seeds_runs_through_with_the_accuracy_by_look(ours_run, tiny_scene, monkeypatch, capsys):
    """bench/classifier_seeds.py on a synthetic run prints the share of test frames of looks the classifier was
    not taught (those of the frames it fits on) and the accuracy on either side, which make up the test accuracy;
    what the pseudo labels taught is printed once for fits on the same frames."""
    import importlib
    import sys

    from terrain.synthetic import looks_unseen_in_train

    run, _ = ours_run
    monkeypatch.setattr(sys, "argv", ["classifier_seeds.py", str(run), "--seeds", "0", "--epochs", "4",
                                      "--variant", "config=", "--variant", "plain=model.classifier.augment=false"])
    importlib.import_module("classifier_seeds").main()
    out = capsys.readouterr().out
    assert out.count("  taught (") == 1 and out.count("  taught: as for seed 0 config above") == 1
    assert out.count("  tested (") == 2
    row = next(l for l in out.splitlines() if l.startswith("| config |"))
    fitted_on = np.arange(0, 216, 8)  # debug=fast: the first 90 % of the 240 train frames, every 8th
    # the per-segment report covers every fit frame and every test frame once
    taught = out.split("  taught (")[1].split("  tested (")[0]
    tested = out.split("  tested (")[1].split("seed 0 config:")[0]
    count = lambda block: sum(int(n) for n in re.findall(r"\((\d+) frames, mean pixel 0\.\d{3}\)", block))
    assert count(taught) == len(fitted_on) and count(tested) == 150
    cells = [c.strip() for c in row.strip(" |").split("|")]
    share, sides = cells[-1].split(" %, ")
    seen, unseen = map(float, sides.split(" / "))
    assert float(share) == pytest.approx(100 * looks_unseen_in_train(tiny_scene, fitted_on).mean(), abs=0.051)
    assert 0 < float(share) < 100
    assert float(cells[2]) == pytest.approx((1 - float(share) / 100) * seen + float(share) / 100 * unseen, abs=0.2)


@pytest.mark.slow
def test_classifier_diagnose_explains_the_finished_runs_test_accuracy(ours_run, tiny_scene, monkeypatch, capsys):
    """bench/classifier_diagnose.py reads the saved classifier of a finished run: its test split named again gives
    the test accuracy the run logged (a wrong checkpoint, split order or preprocessing shows here), split by look
    into the parts that make it up, and the per-segment report covers every fit and test frame once."""
    import importlib
    import sys

    from terrain.synthetic import looks_unseen_in_train

    run, _ = ours_run
    logged = json.loads((run / "metrics.json").read_text())["test"]["accuracy"]
    diagnose = importlib.import_module("classifier_diagnose")
    monkeypatch.setattr(sys, "argv", ["classifier_diagnose.py", str(run), "--no-train-fit"])
    diagnose.main()
    assert "% agree" not in capsys.readouterr().out  # the train split is not named again
    monkeypatch.setattr(sys, "argv", ["classifier_diagnose.py", str(run)])
    diagnose.main()
    out = capsys.readouterr().out
    assert 0 <= float(re.search(r"train split: ([\d.]+) % agree", out).group(1)) <= 100
    mapped = float(re.search(r"mapped accuracy ([\d.]+) %", out).group(1))
    assert mapped == pytest.approx(logged, abs=0.051)
    fitted_on = np.arange(0, 216, 8)  # debug=fast: the first 90 % of the 240 train frames, every 8th
    expected_share = 100 * looks_unseen_in_train(tiny_scene, fitted_on).mean()
    assert 0 < expected_share < 100  # both sides have frames: neither accuracy is printed as nan
    share, seen, unseen = map(float, re.search(r"not taught: ([\d.]+) %; accuracy on the taught looks ([\d.]+) %, "
                                                r"on the others ([\d.]+) %", out).groups())
    assert share == pytest.approx(expected_share, abs=0.051)
    assert mapped == pytest.approx((1 - share / 100) * seen + share / 100 * unseen, abs=0.2)
    segment = r"(\w[\w ]*?) look \d+, -?\d+ deg \((\d+) frames, mean pixel 0\.\d{3}\): (.*)"
    taught, tested = out.split("  taught (")[1].split("  tested (")
    assert sum(int(n) for _, n, _ in re.findall(segment, taught)) == len(fitted_on)
    tested_segments = re.findall(segment, tested)
    assert sum(int(n) for _, n, _ in tested_segments) == 150
    # the report names classes, not cluster ids: each segment's share named as its own terrain makes up the
    # mapped accuracy (shares rounded to 1 %; the tiny scene has no ragged-boundary frame)
    own = lambda terrain, shares: float(dict((m[0], m[1]) for m in re.findall(r"(\w[\w ]*?) (\d+) %", shares))
                                        .get(terrain, 0))
    right = sum(int(n) * own(terrain, shares) / 100 for terrain, n, shares in tested_segments)
    assert 100 * right / 150 == pytest.approx(mapped, abs=0.6)


@pytest.mark.slow
def test_classifier_diagnose_refuses_pseudo_labels_the_classifier_was_not_trained_on(ours_run, tmp_path,
                                                                                      monkeypatch):
    """Stage 1 made again after the fit can rename the clusters: the saved classifier's own map must match
    pseudo_labels.npz's, or every class it names would be read under the wrong name."""
    import importlib
    import shutil
    import sys

    from terrain.callbacks import PseudoLabels

    run = tmp_path / "run"
    shutil.copytree(ours_run[0], run)
    saved = PseudoLabels.load(run / "checkpoints" / "pseudo_labels.npz")
    trained = saved.cluster_to_class()
    saved.class_map.mapping_ = saved.class_map.mapping_[::-1].copy()  # another naming of the same clusters
    assert saved.cluster_to_class() != trained
    saved.save(run / "checkpoints" / "pseudo_labels.npz")
    monkeypatch.setattr(sys, "argv", ["classifier_diagnose.py", str(run), "--no-train-fit"])
    with pytest.raises(ValueError, match=r"run: checkpoints/classifier\.ckpt names its clusters .*, "
                                         r"checkpoints/pseudo_labels\.npz .*: not the naming it was trained with"):
        importlib.import_module("classifier_diagnose").main()


def test_accuracy_by_look_pairs_each_prediction_with_its_frame():
    """Predictions come in the test loop's order, by frame index: test_named puts them in frame order (and refuses
    where a frame was not named), accuracy_by_look scores them against their own frames' labels, split by the look
    mask."""
    from classifier_seeds import accuracy_by_look, test_named

    truth = np.array([0, 0, 1, 1, 2, 2])
    unseen = np.array([False, False, False, True, True, True])
    order = np.array([5, 2, 0, 4, 1, 3])  # shuffled frame indices
    named = test_named({"index": order, "class": np.array([0, 0, 1, 0, 0, 2])[order]}, len(truth))
    np.testing.assert_array_equal(named, [0, 0, 1, 0, 0, 2])  # per frame: right on 0, 1, 2 and 5, wrong on 3 and 4
    scores = accuracy_by_look(named, truth, unseen)
    assert scores == pytest.approx({"unseen_look_share": 50.0, "accuracy_seen_looks": 100.0,
                                    "accuracy_unseen_looks": 100.0 / 3, "boundary_frames_left_out": 0})
    paired = np.array([True, True, True, False, True, True])  # frame 3 on a ragged boundary: scored on neither side
    assert accuracy_by_look(named, truth, unseen, paired) == pytest.approx(
        {"unseen_look_share": 40.0, "accuracy_seen_looks": 100.0, "accuracy_unseen_looks": 50.0,
         "boundary_frames_left_out": 1})
    assert np.isnan(accuracy_by_look(named, truth, np.zeros(6, bool))["accuracy_unseen_looks"])
    with pytest.raises(ValueError, match=r"the test named 5 of 6 test frames \(a test loop cut short\?\)"):
        test_named({"index": order[:5], "class": named[order[:5]]}, len(truth))


def test_by_segment_gives_each_segment_the_shares_of_its_own_frames():
    """classifier_seeds' per-segment report: each segment of the route (in route order, with its terrain, look and
    heading) gets the classes named on the frames of ``frames`` whose image centre lies on it; frames left out of
    ``frames`` count nowhere (a misaligned ``named`` would move shares between segments)."""
    from terrain.synthetic.route import CAMERA_LEAD_M, Route, Segment

    from classifier_seeds import by_segment

    segments = [Segment(cls=0, look=0, heading_deg=0.0, start_m=0.0, end_m=1.0),
                Segment(cls=1, look=1, heading_deg=90.0, start_m=1.0, end_m=2.0),
                Segment(cls=0, look=1, heading_deg=45.0, start_m=2.0, end_m=3.0)]
    centre = np.array([0.1, 0.2, 0.3, 1.1, 1.2, 2.5])  # on segments 0, 0, 0, 1, 1, 2
    route = Route(segments, np.zeros(1), np.zeros(1), centre - CAMERA_LEAD_M, np.zeros(6))
    frames = np.array([0, 1, 3, 4, 5])  # frame 2 is not among them
    assert by_segment(route, np.array([0, 1, 1, 1, 0]), frames, ["Carpet", "Tile"]) == [
        "Carpet look 0, 0 deg (2 frames): Carpet 50 %, Tile 50 %",
        "Tile look 1, 90 deg (2 frames): Tile 100 %",
        "Carpet look 1, 45 deg (1 frames): Carpet 100 %"]
    assert by_segment(route, np.array([0, 1, 1, 1, 0]), frames, ["Carpet", "Tile"],
                      np.array([0.2, 0.4, 0.1, 0.3, 0.5]))[:2] == [
        "Carpet look 0, 0 deg (2 frames, mean pixel 0.300): Carpet 50 %, Tile 50 %",
        "Tile look 1, 90 deg (2 frames, mean pixel 0.200): Tile 100 %"]


def test_classifier_seeds_refuses_labels_that_are_not_the_route(tiny_scene):
    """A synthetic scene whose test labels were changed after it was written: its looks cannot be paired with
    its frames, and classifier_seeds says so, naming the labels file, before any fit. A frame that differs next to a
    segment boundary (the rendered strip's ragged boundaries) is only left out of the scores by look."""
    from types import SimpleNamespace

    from terrain.datamodules.scene import read_scene_info

    import classifier_seeds

    info = read_scene_info(tiny_scene)
    written = np.array([info.classes.index(r["label"]) for r in read_csv(tiny_scene / "test" / "labels.csv")])
    labels = {"test": written}
    dm = SimpleNamespace(scene=info, labels=lambda split: labels[split], fit_indices=lambda stage: np.arange(216))
    unseen, paired = classifier_seeds.test_looks_unseen(dm)  # the written labels pass
    assert unseen.shape == written.shape and paired.all()
    boundary = int(np.flatnonzero(np.diff(written))[0]) + 1  # the first frame of the second segment
    labels["test"] = written.copy()
    labels["test"][boundary] = written[boundary - 1]  # the ragged boundary one frame later: left out of the scores
    assert np.flatnonzero(~classifier_seeds.test_looks_unseen(dm)[1]).tolist() == [boundary]
    labels["test"] = written.copy()
    middle = boundary // 2  # well inside the first segment
    labels["test"][middle] = (written[middle] + 1) % len(info.classes)  # one label edited away from any boundary
    with pytest.raises(ValueError, match=r"GHC_tiny_seed0/test/labels.csv: 1 labels away from any segment boundary "
                                         r"are not the route's terrain at the image centre \(changed after"):
        classifier_seeds.test_looks_unseen(dm)
    labels["test"] = None
    with pytest.raises(ValueError, match=r"GHC_tiny_seed0/test/labels.csv: missing; the test split has no labels"):
        classifier_seeds.test_looks_unseen(dm)


def test_latent_factors_refuses_a_route_of_another_split(tiny_scene):
    """Scoring the train split's latents against the test split's route would pair frames with the wrong floor."""
    from terrain.synthetic import split_route

    import latent_factors

    features = {"audio": np.zeros((240, 2)), "visual": np.zeros((240, 2))}
    with pytest.raises(ValueError, match="the route has 150 frames, the features 240: not this split's route"):
        latent_factors.factors(features, split_route(tiny_scene, "test"), 4, 0)
