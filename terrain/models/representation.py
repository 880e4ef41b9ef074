"""The base of the stage-1 modules (the VAEs and VaDE): per-modality nets, one logged step, one optimiser.

A subclass says what its loss terms are (``losses``) and what it encodes (``encode``); logging, the train and
validation steps and the optimiser are here once. Metric names: ``{train,val}/loss`` and ``{train,val}/<term>``.
"""

from __future__ import annotations

from functools import partial
from typing import Callable

import lightning as L
import torch
from torch import nn

# modality -> the batch key its net reads
MODALITY_KEYS = {"audio": "mfcc", "visual": "image"}
OptimizerFactory = Callable[..., torch.optim.Optimizer]


class RepresentationModule(L.LightningModule):
    stage = "representation"  # which data.frame_stride entry the DataModule uses while this module is fitted

    def __init__(self, nets: dict[str, nn.Module], optimizer: OptimizerFactory | None = None):
        super().__init__()
        unknown = set(nets) - set(MODALITY_KEYS)
        if not nets or unknown:
            raise ValueError(f"modalities must be a non-empty subset of {sorted(MODALITY_KEYS)}, got {sorted(nets)}")
        self.nets = nn.ModuleDict(nets)
        self.optimizer_factory = optimizer or partial(torch.optim.Adam, lr=1e-3)

    @property
    def modalities(self) -> tuple[str, ...]:
        """The nets this module trains ("audio", "visual"); batch keys in MODALITY_KEYS."""
        return tuple(self.nets.keys())

    def losses(self, batch: dict) -> dict[str, torch.Tensor]:
        """Loss terms of a batch; ``"loss"`` is the one minimised."""
        raise NotImplementedError

    def encode(self, batch: dict) -> dict[str, torch.Tensor]:
        """Features per feature key, for the clusterers."""
        raise NotImplementedError

    def _step(self, batch: dict, stage: str) -> torch.Tensor:
        terms = self.losses(batch)
        for name, value in terms.items():
            main = name == "loss"
            self.log(f"{stage}/{name}", value, prog_bar=main, on_step=main and stage == "train", on_epoch=True,
                     batch_size=len(batch["index"]), sync_dist=stage != "train")
        return terms["loss"]

    def training_step(self, batch: dict, batch_idx: int) -> torch.Tensor:
        return self._step(batch, "train")

    def validation_step(self, batch: dict, batch_idx: int) -> None:
        self._step(batch, "val")

    def configure_optimizers(self):
        return self.optimizer_factory(self.parameters())
