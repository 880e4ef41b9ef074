"""Batched inference inside a fit (encoding every train frame for clustering, VaDE's mixture initialisation,
reconstruction figures): the one place that switches a module to eval mode and back.

Outside a fit, inference goes through Lightning's loops instead: the Table III test is ``trainer.test`` (the
classifier's ``test_step``), ``terrain.predict`` is ``trainer.predict`` (its ``predict_step``). Those loops cannot
run from inside ``Trainer.fit``'s callbacks and hooks, hence this helper.
"""

from __future__ import annotations

import contextlib
from typing import Callable, Iterable, Iterator

import numpy as np
import torch


@contextlib.contextmanager
def evaluating(module: torch.nn.Module) -> Iterator[torch.nn.Module]:
    """Eval mode and no gradients inside the block; the module's previous mode afterwards."""
    was_training = module.training
    module.eval()
    try:
        with torch.no_grad():
            yield module
    finally:
        module.train(was_training)


def map_batches(module: torch.nn.Module, batches: Iterable[dict[str, torch.Tensor]],
                fn: Callable[[dict[str, torch.Tensor]], dict[str, torch.Tensor]],
                device: torch.device | str | None = None) -> dict[str, np.ndarray]:
    """``fn`` over dict batches moved to the module's device, in eval mode; each output key's rows concatenated
    (float32 numpy, in batch order)."""
    device = device if device is not None else next(module.parameters()).device
    chunks: dict[str, list[np.ndarray]] = {}
    with evaluating(module):
        for batch in batches:
            out = fn({k: v.to(device) for k, v in batch.items()})
            for key, value in out.items():
                chunks.setdefault(key, []).append(value.float().cpu().numpy())
    return {key: np.concatenate(parts) for key, parts in chunks.items()}
