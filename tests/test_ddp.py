"""Lightning DDP on CPU with 2 processes (gloo): the pseudo-label callback computes once and shares."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from helpers import check_test_predictions_match

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_two_process_ddp_gives_the_single_process_pseudo_labels(tmp_path):
    """An odd test split (151 frames): torch's DistributedSampler would pad it to 152 over two ranks."""
    run, data_dir = tmp_path / "run", tmp_path / "data"
    cmd = [sys.executable, "-m", "terrain.train", "debug=fast", "trainer=ddp", "trainer.accelerator=cpu",
           "trainer.devices=2", "baselines=null", "+scene.synthetic.frames={train: 240, test: 151}",
           f"paths.data_dir={data_dir}", f"hydra.run.dir={run}"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    log = (run / "train.log").read_text()
    assert log.count("pseudo labels:") == 1  # rank-aware logging: one line per message, not one per process
    assert log.count("scene GHC: 240 train frames") == 1
    metrics = json.loads((run / "metrics.json").read_text())
    # the test loop ran on both ranks and counted every test frame exactly once (no sampler padding)
    assert sum(c["support"] for c in metrics["test"]["per_class"].values()) == metrics["n_test_frames"] == 151
    assert 0.0 <= metrics["test"]["accuracy_majority_map"] <= 100.0  # the diagnostic's metric synced, no hang
    # ... and test_predictions.csv holds both ranks' frames (75 and 76), each once, as the synced confusion counts
    check_test_predictions_match(run, metrics)

    from hydra.utils import instantiate
    from omegaconf import OmegaConf

    from terrain.callbacks import encode_split
    from terrain.datamodules import TerrainDataModule
    from terrain.models import AudioVisualVAE

    model = AudioVisualVAE.load_from_checkpoint(run / "checkpoints" / "representation.ckpt", weights_only=True)
    dm = TerrainDataModule({"name": "GHC", "synthetic": {"size": "tiny", "seed": 0, "frames": {"test": 151}}},
                           data_dir=str(data_dir), cache_dir=str(data_dir / "cache"), progress=False)
    dm.setup()
    clusterer = instantiate(OmegaConf.load(run / ".hydra" / "config.yaml").clustering, n_clusters=4)  # the run's own
    single = clusterer.fit_predict(encode_split(model, dm, "train"))
    ddp = [int(r["pseudo_label"]) for r in csv.DictReader((run / "pseudo_labels.csv").open())]
    np.testing.assert_array_equal(ddp, single)
