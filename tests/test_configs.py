"""Config composition: presets build the objects they promise, launchers resolve, run directories never collide."""

from __future__ import annotations

import time

import pytest
import torch
from hydra import compose, initialize_config_dir
from hydra.utils import get_class, instantiate
from lightning.pytorch.accelerators import CPUAccelerator
from lightning.pytorch.strategies import DDPStrategy, SingleDeviceStrategy
from omegaconf import OmegaConf
from sklearn.base import BaseEstimator

from helpers import CONF


def hydra_cfg(*overrides: str):
    with initialize_config_dir(CONF, version_base="1.3"):
        return compose("train", overrides=list(overrides), return_hydra_config=True)


def test_cpu_and_ddp_presets_build_those_trainers(tmp_path):
    cpu = instantiate(hydra_cfg("trainer=cpu").trainer, logger=False, default_root_dir=tmp_path)
    assert isinstance(cpu.accelerator, CPUAccelerator) and isinstance(cpu.strategy, SingleDeviceStrategy)
    ddp = instantiate(hydra_cfg("trainer=ddp", "trainer.accelerator=cpu", "trainer.devices=2").trainer, logger=False,
                      default_root_dir=tmp_path)
    assert isinstance(ddp.strategy, DDPStrategy) and isinstance(ddp.accelerator, CPUAccelerator) and ddp.num_devices == 2


@pytest.mark.skipif(torch.cuda.is_available(), reason="checks the preset's refusal on a machine without a GPU")
def test_gpu_preset_asks_for_a_gpu(tmp_path):
    from hydra.errors import InstantiationException

    with pytest.raises(InstantiationException, match="No supported gpu backend"):
        instantiate(hydra_cfg("trainer=gpu").trainer, logger=False, default_root_dir=tmp_path)


@pytest.mark.parametrize("requested, trainer_precision, native, expected", [
    (None, "32-true", True, "32-true"),          # null: the trainer's
    ("auto", "32-true", True, "bf16-mixed"),     # auto on bf16 hardware
    ("auto", "32-true", False, "32-true"),       # auto where bf16 would be emulated (slower than float32)
    ("auto", "16-mixed", True, "16-mixed"),      # a mixed precision the trainer chose is kept (trainer=gpu)
    ("bf16-mixed", "32-true", False, "bf16-mixed"),  # a stated precision is Lightning's to check
])
def test_stage_precision(monkeypatch, requested, trainer_precision, native, expected):
    import terrain.train as train_module

    monkeypatch.setattr(train_module, "native_bf16", lambda accelerator: native)
    trainer_cfg = OmegaConf.create({"precision": trainer_precision, "accelerator": "cpu"})
    assert train_module.stage_precision(requested, trainer_cfg) == expected


def test_classifier_trains_in_bf16_where_native_and_tests_in_the_trainers_precision(monkeypatch, tmp_path):
    """Only the fit is mixed: the test loop (Table III) computes what terrain.predict computes, in float32."""
    import terrain.train as train_module
    from helpers import make_cfg

    monkeypatch.setattr(train_module, "native_bf16", lambda accelerator: True)
    cfg = make_cfg(tmp_path, tmp_path / "data", "logger=[]")
    assert train_module.make_trainer(cfg, "classifier", []).precision == "bf16-mixed"
    assert train_module.make_trainer(cfg, "classifier", [], fitting=False).precision == "32-true"
    assert train_module.make_trainer(cfg, "representation", []).precision == "32-true"  # pseudo labels unchanged


def test_native_bf16_reads_the_cpu_flags(monkeypatch):
    import terrain.train as train_module

    flags = {"plain": "flags : fpu sse avx2 avx512f\n", "amx": "flags : fpu avx512f amx_bf16 amx_tile\n"}
    for name, expected in (("plain", False), ("amx", True)):
        monkeypatch.setattr(train_module.Path, "read_text", lambda self, text=flags[name]: text)
        assert train_module.native_bf16("cpu") is expected
    assert train_module.native_bf16("mps") is False


@pytest.mark.parametrize("launcher, cls", [("slurm", "SlurmLauncher"), ("local", "JoblibLauncher")])
def test_launchers_resolve_to_importable_plugins(launcher, cls):
    cfg = hydra_cfg(f"hydra/launcher={launcher}", "hydra.launcher.partition=gpu" if launcher == "slurm" else "threads=1")
    launcher_cls = get_class(cfg.hydra.launcher._target_)
    assert launcher_cls.__name__ == cls
    if launcher == "slurm":
        assert cfg.hydra.launcher.partition == "gpu"  # the override reaches the plugin's structured config


def test_optuna_search_returns_the_metric_it_maximises():
    cfg = hydra_cfg("hparams_search=nmi_optuna", "experiment=ours")
    assert get_class(cfg.hydra.sweeper._target_).__name__ == "OptunaSweeper"
    from terrain.train import lookup_metric

    # the sweeper maximises what train() returns: metrics.json's value under optimized_metric
    assert lookup_metric({"cluster": {"nmi": 61.5}}, cfg.optimized_metric) == 61.5
    with pytest.raises(KeyError, match="optimized_metric 'cluster/nmi' is not in metrics.json"):
        lookup_metric({"cluster": {}}, cfg.optimized_metric)


def test_runs_started_in_the_same_second_get_different_directories(tmp_path):

    cfg = hydra_cfg(f"paths.root_dir={tmp_path}")
    dirs = []
    for _ in range(2):
        OmegaConf.clear_cache(cfg)  # `now` is cached per config by OmegaConf
        dirs.append(OmegaConf.to_container(cfg.hydra.run, resolve=True)["dir"])
        time.sleep(0.002)
    assert dirs[0] != dirs[1]  # 2 ms apart: only a sub-second field tells them apart
    assert all(d.startswith(f"{tmp_path}/outputs/train/runs/") for d in dirs)
    assert OmegaConf.to_container(cfg.hydra, resolve=False)["sweep"]["subdir"] == "${hydra.job.num}"


def test_scene_size_reaches_the_synthetic_scene_and_recorded_scenes_have_none():
    cfg = hydra_cfg("scene=Parking", "scene_size=paper")
    assert cfg.data.scene.name == "Parking" and cfg.data.scene.synthetic.size == "paper"
    cfg = hydra_cfg("scene=recorded", "scene.name=my_lab", "debug=fast")
    assert cfg.data.scene.synthetic is None and cfg.data.scene.name == "my_lab"


@pytest.mark.parametrize("threads, n_jobs", [(None, -1), (1, 1)])
def test_threads_bound_the_clustering_stage_too(threads, n_jobs):
    """`threads=1` (parallel sweeps on one machine) must also keep the stage's baselines and the consensus's
    members to one thread, or n_jobs sweeps each fit on every core; unset, they use every core."""
    cfg = hydra_cfg("experiment=ours_plus", *([f"threads={threads}"] if threads else []))
    assert cfg.callbacks.pseudo_labels.n_jobs == n_jobs
    assert instantiate(cfg.clustering).n_jobs == n_jobs and instantiate(cfg.baselines.ours_plus).n_jobs == n_jobs


@pytest.mark.parametrize("name", sorted(hydra_cfg().baselines))
def test_baselines_scored_beside_every_run_are_the_experiments_of_that_name(name):
    """`cluster/nmi_<name>` on an `ours` run must mean what `experiment=<name>` would cluster with."""
    own = instantiate(hydra_cfg(f"experiment={name}").clustering, _convert_="all")
    baseline = instantiate(hydra_cfg("experiment=ours").baselines[name], _convert_="all")
    def params(estimator):  # a tuple default and a config's list of the same keys are the same setting; a member
        # estimator is compared by its own parameters (get_params(deep=True) lists them as estimator__<name>)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in estimator.get_params().items()
                if not isinstance(v, BaseEstimator)}

    assert type(baseline) is type(own) and params(baseline) == params(own)
