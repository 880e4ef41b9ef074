"""EpochCheckpoint: a stage's whole training state after every epoch, so that a killed run resumes where it was.

The file holds what ``Trainer.fit(ckpt_path=...)`` restores (weights, optimiser, loop counters) plus the random
number generators' states, which Lightning does not keep: a run resumed from epoch k draws the same shuffles and
latent samples as one that never stopped, so it ends with the same weights (same seed and thread count).
Written to a temporary file and renamed: a kill during the write leaves the previous epoch's file intact.
"""

from __future__ import annotations

import os
import random
from pathlib import Path

import lightning as L
import numpy as np
import torch

from terrain.io import current_umask
from terrain.log import RankedLogger

log = RankedLogger(__name__)


def rng_states() -> dict:
    """This process's generator states (Python, numpy, torch, CUDA), as tensors and plain types
    (weights_only-safe)."""
    kind, keys, pos, has_gauss, cached = np.random.get_state()
    version, state, gauss = random.getstate()
    return {"torch": torch.get_rng_state(), "python": [version, list(state), gauss],
            "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else [],
            "numpy": {"kind": kind, "keys": torch.from_numpy(keys.astype(np.int64)), "pos": int(pos),
                      "has_gauss": int(has_gauss), "cached": float(cached)}}


def set_rng_states(states: dict) -> None:
    torch.set_rng_state(states["torch"])
    if states.get("cuda") and torch.cuda.is_available() and len(states["cuda"]) == torch.cuda.device_count():
        torch.cuda.set_rng_state_all(states["cuda"])
    version, state, gauss = states["python"]
    random.setstate((version, tuple(state), gauss))
    n = states["numpy"]
    np.random.set_state((n["kind"], n["keys"].numpy().astype(np.uint32), n["pos"], n["has_gauss"], n["cached"]))


def _fsync(path: Path) -> None:
    with open(path, "rb+") as f:
        os.fsync(f.fileno())


class EpochCheckpoint(L.Callback):
    def __init__(self, path: str | Path):
        self.path = Path(path)

    def on_train_epoch_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        tmp = self.path.with_name(f".{self.path.name}.partial")
        trainer.save_checkpoint(tmp)  # every rank calls it; rank 0 writes (with optimiser and loop states: resume)
        if trainer.is_global_zero:
            _fsync(tmp)
            os.chmod(tmp, 0o666 & ~current_umask())
            os.replace(tmp, self.path)
        trainer.strategy.barrier("EpochCheckpoint")

    def on_save_checkpoint(self, trainer: L.Trainer, pl_module: L.LightningModule, checkpoint: dict) -> None:
        # every rank's states (under DDP each rank draws its own numbers), gathered into rank 0's file
        states = rng_states()
        if torch.distributed.is_available() and torch.distributed.is_initialized():
            gathered = [None] * torch.distributed.get_world_size()
            torch.distributed.all_gather_object(gathered, states)
        else:
            gathered = [states]
        checkpoint["rng_states"] = {"per_rank": gathered}

    def on_load_checkpoint(self, trainer: L.Trainer, pl_module: L.LightningModule, checkpoint: dict) -> None:
        per_rank = (checkpoint.get("rng_states") or {}).get("per_rank") or []
        if len(per_rank) == trainer.world_size:
            set_rng_states(per_rank[trainer.global_rank])
        elif per_rank:
            log.warning("the checkpoint holds the random generators of %d processes, this run has %d: not "
                        "restored, so the resumed run draws other numbers than an uninterrupted one would",
                        len(per_rank), trainer.world_size)
