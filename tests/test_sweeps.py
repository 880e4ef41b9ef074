"""Hydra sweeps for real: the Optuna search space composes and a two-trial study maximises the runs' NMI."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

ROOT = Path(__file__).resolve().parents[1]


def optuna_choices() -> dict[str, list[str]]:
    params = yaml.safe_load((ROOT / "conf" / "hparams_search" / "nmi_optuna.yaml").read_text())["hydra"]["sweeper"]["params"]
    return {key: [v.strip() for v in re.fullmatch(r"choice\((.*)\)", spec).group(1).split(",")]
            for key, spec in params.items()}


@pytest.mark.parametrize("key", sorted(optuna_choices()))
def test_every_optuna_parameter_is_a_config_key(key):
    """A search-space key missing from the composed config fails only when a trial starts: catch it here."""
    with initialize_config_dir(str(ROOT / "conf"), version_base="1.3"):
        base = compose("train", overrides=["experiment=ours"])
        assert OmegaConf.select(base, key, default="<missing>") != "<missing>", f"{key} is not in the config"
        for value in optuna_choices()[key]:
            cfg = compose("train", overrides=["experiment=ours", f"{key}={value}"])
            assert str(OmegaConf.select(cfg, key)) == value


@pytest.mark.slow
def test_optuna_study_maximises_the_runs_nmi(tmp_path, data_dir, tiny_scene):
    sweep = tmp_path / "optuna"
    cmd = [sys.executable, "-m", "terrain.train", "-m", "hparams_search=nmi_optuna", "debug=fast",
           "hydra.sweeper.n_trials=2", "hydra.sweeper.sampler.n_startup_trials=2", "threads=1",
           f"paths.data_dir={data_dir}", f"hydra.sweep.dir={sweep}"]
    proc = subprocess.run(cmd, cwd=ROOT, env={**os.environ, "OMP_NUM_THREADS": "1"}, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    nmis = [json.loads((sweep / str(i) / "metrics.json").read_text())["cluster"]["nmi"] for i in range(2)]
    result = yaml.safe_load((sweep / "optimization_results.yaml").read_text())
    assert result["best_value"] == pytest.approx(max(nmis))
    assert set(result["best_params"]) == set(optuna_choices())


@pytest.mark.slow
def test_joblib_launcher_runs_jobs_in_parallel_processes(tmp_path, data_dir, tiny_scene):
    sweep = tmp_path / "joblib"
    cmd = [sys.executable, "-m", "terrain.train", "-m", "hydra/launcher=local", "threads=1", "debug=fast",
           "seed=0,1", "baselines=null", f"paths.data_dir={data_dir}", f"hydra.sweep.dir={sweep}"]
    proc = subprocess.run(cmd, cwd=ROOT, env={**os.environ, "OMP_NUM_THREADS": "1"}, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    runs = [json.loads((sweep / str(i) / "metrics.json").read_text()) for i in range(2)]
    assert [r["seed"] for r in runs] == [0, 1]
    pids = {int(re.search(r"pid (\d+)", (sweep / str(i) / "train.log").read_text()).group(1)) for i in range(2)}
    assert len(pids) == 2 and os.getpid() not in pids  # two worker processes, not the launcher's
