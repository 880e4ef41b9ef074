"""Training-time augmentation of ground images for the camera-only classifier (a pure function of a batch)."""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F


def augment_ground(images: torch.Tensor, max_rotation_deg: float = 0.0, jitter: float = 0.2) -> torch.Tensor:
    """Random flips, an optional random rotation and brightness/contrast jitter of a batch (N, C, H, W).

    A floor seen from above has no up or left (flips), and the platform crosses the same floor at any heading: a
    tile grid or a carpet's pile reads at 0° on one drive and 45° on the next. ``max_rotation_deg`` > 0 rotates
    each image by an angle drawn uniformly from [-max, max] (bilinear, reflected at the borders so no blank
    corners appear); 0 keeps the flips only. ``jitter`` is the full width of the gain and offset ranges (lighting
    drift). Draws from torch's global generator, so Lightning's seeding makes a fit repeatable.
    """
    if images.ndim != 4:
        raise ValueError(f"expected a batch of images (N, C, H, W), got shape {tuple(images.shape)}")
    if not 0.0 <= max_rotation_deg <= 180.0:
        raise ValueError(f"max_rotation_deg must be in [0, 180], got {max_rotation_deg}")
    x = images
    if torch.rand(()) < 0.5:
        x = x.flip(-1)
    if torch.rand(()) < 0.5:
        x = x.flip(-2)
    n = len(x)
    if max_rotation_deg > 0:
        angle = (2 * torch.rand(n, device=x.device) - 1) * math.radians(max_rotation_deg)
        cos, sin, zero = angle.cos(), angle.sin(), torch.zeros_like(angle)
        theta = torch.stack([torch.stack([cos, -sin, zero], 1), torch.stack([sin, cos, zero], 1)], 1)
        grid = F.affine_grid(theta.to(x.dtype), list(x.shape), align_corners=False)
        x = F.grid_sample(x, grid, mode="bilinear", padding_mode="reflection", align_corners=False)
    gain = 1 + jitter * (torch.rand(n, 1, 1, 1, device=x.device) - 0.5)
    shift = jitter * (torch.rand(n, 1, 1, 1, device=x.device) - 0.5)
    return x * gain + shift
