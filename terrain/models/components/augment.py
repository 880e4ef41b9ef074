"""Training-time augmentation of ground images for the camera-only classifier (a pure function of a batch)."""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F

ROTATIONS = ("none", "quarter", "any")


def augment_ground(images: torch.Tensor, rotation: str = "none", jitter: float = 0.2) -> torch.Tensor:
    """Random flips, an optional random rotation and brightness/contrast jitter of a batch (N, C, H, W).

    A floor seen from above has no up or left (flips), and the platform crosses the same floor at any heading: a
    carpet's pile or a tile grid reads at 0° on one drive and at 90° or 45° on the next. ``rotation``:

    * ``none``: flips only;
    * ``quarter``: each image is also transposed with probability 1/2, so with the flips every image takes one
      of the 8 exact quarter-turn and mirror orientations (no resampling, square images only);
    * ``any``: each image is turned by an angle drawn uniformly from [-180°, 180°) (bicubic, borders reflected
      so that no blank corners appear). Resampling softens fine texture (bicubic less than bilinear), so these
      training images are smoother than the test frames.

    ``jitter`` is the full width of the gain and offset ranges (lighting drift). Draws from torch's global
    generator, so Lightning's seeding makes a fit repeatable; ``none`` draws exactly as before rotation existed.
    """
    if images.ndim != 4:
        raise ValueError(f"expected a batch of images (N, C, H, W), got shape {tuple(images.shape)}")
    if rotation not in ROTATIONS:
        raise ValueError(f"rotation must be one of {', '.join(ROTATIONS)}, got {rotation!r}")
    x = images
    if torch.rand(()) < 0.5:
        x = x.flip(-1)
    if torch.rand(()) < 0.5:
        x = x.flip(-2)
    n = len(x)
    if rotation == "quarter":
        if x.shape[-1] != x.shape[-2]:
            raise ValueError(f"rotation 'quarter' needs square images, got {x.shape[-2]}x{x.shape[-1]}")
        turn = torch.rand(n, 1, 1, 1, device=x.device) < 0.5
        x = torch.where(turn, x.transpose(-1, -2), x)
    elif rotation == "any":
        x = rotate(x, (2 * torch.rand(n, device=x.device) - 1) * math.pi)
    gain = 1 + jitter * (torch.rand(n, 1, 1, 1, device=x.device) - 0.5)
    shift = jitter * (torch.rand(n, 1, 1, 1, device=x.device) - 0.5)
    return x * gain + shift


def rotate(images: torch.Tensor, radians: torch.Tensor, mode: str = "bicubic") -> torch.Tensor:
    """Each image (N, C, H, W) turned by its angle about the centre; borders reflected."""
    cos, sin, zero = radians.cos(), radians.sin(), torch.zeros_like(radians)
    theta = torch.stack([torch.stack([cos, -sin, zero], 1), torch.stack([sin, cos, zero], 1)], 1)
    grid = F.affine_grid(theta.to(images.dtype), list(images.shape), align_corners=False)
    return F.grid_sample(images, grid, mode=mode, padding_mode="reflection", align_corners=False)
