"""Convolutional encoder/decoder for square RGB images (stride-2 stages, 4x4 kernels)."""

from __future__ import annotations

from typing import Sequence

import torch
from torch import nn


class ConvEncoder(nn.Module):
    def __init__(self, image_size: int, channels: Sequence[int], latent_dim: int, in_channels: int = 3):
        super().__init__()
        if image_size % (2 ** len(channels)):
            raise ValueError(f"image_size {image_size} must be divisible by 2**{len(channels)}")
        layers: list[nn.Module] = []
        prev = in_channels
        for c in channels:
            layers += [nn.Conv2d(prev, c, 4, stride=2, padding=1), nn.BatchNorm2d(c), nn.LeakyReLU(0.2)]
            prev = c
        self.body = nn.Sequential(*layers, nn.Flatten())
        self.grid = image_size // 2 ** len(channels)
        flat = prev * self.grid ** 2
        self.mu = nn.Linear(flat, latent_dim)
        self.logvar = nn.Linear(flat, latent_dim)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h = self.body(x)
        return self.mu(h), self.logvar(h)


class ConvDecoder(nn.Module):
    def __init__(self, image_size: int, channels: Sequence[int], latent_dim: int, out_channels: int = 3):
        super().__init__()
        channels = list(reversed(list(channels)))
        self.grid = image_size // 2 ** len(channels)
        self.first = channels[0]
        self.fc = nn.Linear(latent_dim, self.first * self.grid ** 2)
        layers: list[nn.Module] = []
        for a, b in zip(channels[:-1], channels[1:]):
            layers += [nn.ConvTranspose2d(a, b, 4, stride=2, padding=1), nn.BatchNorm2d(b), nn.LeakyReLU(0.2)]
        layers.append(nn.ConvTranspose2d(channels[-1], out_channels, 4, stride=2, padding=1))
        self.body = nn.Sequential(*layers)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        return self.body(self.fc(z).view(-1, self.first, self.grid, self.grid))
