"""torchvision ResNets without downloads; optional local weights file."""

from __future__ import annotations

from pathlib import Path

import torch
import torchvision
from torch import nn

BACKBONES = ("resnet18", "resnet34", "resnet50", "resnet101")


def build_resnet(name: str, num_classes: int, weights_path: str | None = None) -> nn.Module:
    """A ResNet with a fresh ``num_classes`` head. ``weights_path``: a local state_dict (e.g. ImageNet weights saved
    with torch.save) loaded into the backbone; its fc layer is ignored. Nothing is fetched from the network."""
    if name not in BACKBONES:
        raise ValueError(f"unknown backbone {name!r}; choose one of {BACKBONES}")
    net = getattr(torchvision.models, name)(weights=None)
    if weights_path:
        path = Path(weights_path)
        if not path.is_file():
            raise FileNotFoundError(f"{path}: backbone weights file missing")
        state = torch.load(path, map_location="cpu", weights_only=True)
        if not isinstance(state, dict):
            raise ValueError(f"{path}: not a state_dict (a mapping of parameter names to tensors)")
        own = net.state_dict()
        state = {k: v for k, v in state.items() if not k.startswith("fc.")}
        missing = [k for k in own if k not in state and not k.startswith("fc.")]
        unexpected = [k for k in state if k not in own]
        wrong = [f"{k} {tuple(v.shape)} vs {tuple(own[k].shape)}" for k, v in state.items()
                 if k in own and getattr(v, "shape", None) != own[k].shape]
        if missing or unexpected or wrong:
            raise ValueError(f"{path}: not {name} weights (missing {missing[:3]}, unexpected {unexpected[:3]}, "
                             f"wrong shapes {wrong[:3]})")
        net.load_state_dict(state, strict=False)
    net.fc = nn.Linear(net.fc.in_features, num_classes)
    return net
