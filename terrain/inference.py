"""Camera-only inference shared by evaluation and predict: class probabilities for every frame."""

from __future__ import annotations

import numpy as np
import torch
from torch.utils.data import DataLoader
from tqdm.auto import tqdm


@torch.no_grad()
def predict_probs(model: torch.nn.Module, loader: DataLoader, device: torch.device | str = "cpu",
                  progress: bool = True) -> np.ndarray:
    """Softmax outputs (N, K) over a loader of dict batches with an ``image`` key, in loader order."""
    was_training = model.training
    model.eval().to(device)
    out = []
    for batch in tqdm(loader, desc="predict", unit="batch", disable=not progress, leave=False):
        out.append(torch.softmax(model(batch["image"].to(device)), dim=1).float().cpu().numpy())
    model.train(was_training)
    return np.concatenate(out)
