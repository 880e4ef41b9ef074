"""Colour and texture statistics of image batches: a visual descriptor that is not learned."""

from __future__ import annotations

import torch

IMAGE_STATS_KEY = "image_stats"


def image_statistics(images: torch.Tensor) -> torch.Tensor:
    """(B, 3, H, W) -> (B, 12): per channel the mean, the standard deviation and the mean absolute difference of
    vertically and of horizontally adjacent pixels.

    A VAE trained to reconstruct pixels spends its latent on what dominates the pixel variance (brightness,
    shading, the low-frequency layout) and drops fine texture, which is much of what tells floors apart
    (docs/RESULTS.md, "How much terrain each representation keeps"). These twelve numbers keep it. Any per-channel
    affine normalisation of the images scales or shifts each column alike for every frame, so after the
    clusterer's standardisation over frames the columns are those of the raw pixels.

    >>> flat = torch.zeros(1, 3, 4, 4)
    >>> stripes = torch.zeros(1, 3, 4, 4); stripes[..., ::2] = 1.0  # vertical stripes: change along the rows
    >>> image_statistics(torch.cat([flat, stripes]))[:, [0, 3, 6, 9]].tolist()
    [[0.0, 0.0, 0.0, 0.0], [0.5, 0.5, 0.0, 1.0]]
    """
    if images.ndim != 4 or images.shape[1] != 3 or min(images.shape[2:]) < 2:
        raise ValueError("images must have shape (batch, 3, height, width) with height and width >= 2, got "
                         f"{tuple(images.shape)}")
    x = images.float()
    return torch.cat([x.mean((2, 3)), x.std((2, 3), unbiased=False),
                      (x[:, :, 1:] - x[:, :, :-1]).abs().mean((2, 3)),
                      (x[..., 1:] - x[..., :-1]).abs().mean((2, 3))], dim=1)
