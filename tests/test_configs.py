"""Config composition: presets, launchers, the Optuna sweeper, run directories."""

from __future__ import annotations

from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

CONF = str(Path(__file__).resolve().parents[1] / "conf")


def hydra_cfg(*overrides: str):
    with initialize_config_dir(CONF, version_base="1.3"):
        return compose("train", overrides=list(overrides), return_hydra_config=True)


@pytest.mark.parametrize("preset, accelerator, strategy", [("cpu", "cpu", "auto"), ("gpu", "gpu", "auto"),
                                                           ("ddp", "auto", "ddp")])
def test_trainer_presets(preset, accelerator, strategy):
    cfg = hydra_cfg(f"trainer={preset}")
    assert cfg.trainer.accelerator == accelerator and cfg.trainer.strategy == strategy


def test_slurm_launcher_composes():
    cfg = hydra_cfg("hydra/launcher=slurm", "hydra.launcher.partition=gpu")
    assert cfg.hydra.launcher._target_.endswith("SlurmLauncher")
    assert cfg.hydra.launcher.gpus_per_node == 1 and cfg.hydra.launcher.partition == "gpu"


def test_local_parallel_launcher_composes():
    cfg = hydra_cfg("hydra/launcher=local")
    assert cfg.hydra.launcher._target_.endswith("JoblibLauncher") and cfg.hydra.launcher.n_jobs == 2


def test_optuna_search_maximises_nmi():
    cfg = hydra_cfg("hparams_search=nmi_optuna", "experiment=ours")
    assert cfg.hydra.sweeper._target_.endswith("OptunaSweeper")
    assert cfg.hydra.sweeper.direction == "maximize" and cfg.optimized_metric == "cluster/nmi"
    assert "clustering.scale" in cfg.hydra.sweeper.params and cfg.stages.classifier.max_epochs == 0


def test_run_directories_carry_microseconds():
    """Two runs started in the same second get different directories (and multirun jobs their job number)."""
    from omegaconf import OmegaConf

    cfg = hydra_cfg()
    raw = OmegaConf.to_container(cfg.hydra, resolve=False)
    assert "%f" in raw["run"]["dir"] and "%f" in raw["sweep"]["dir"]
    assert raw["sweep"]["subdir"] == "${hydra.job.num}"


def test_scene_size_and_recorded_scene():
    cfg = hydra_cfg("scene=Parking", "scene_size=paper")
    assert cfg.scene.name == "Parking" and cfg.scene.synthetic.size == "paper"
    cfg = hydra_cfg("scene=recorded", "scene.name=my_lab", "debug=fast")
    assert cfg.scene.synthetic is None and cfg.scene.name == "my_lab"
