"""Training-time augmentation of ground images (functions of a batch and a random generator): the camera-only
classifier's, and the quarter turns a visual VAE may be trained on."""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
import torch.nn.functional as F

ROTATIONS = ("none", "quarter", "any")


def augment_ground(images: torch.Tensor, rotation: str = "none", jitter: float = 0.2, exposure: float = 0.0,
                   white_balance: float = 0.0, channel_mean: Sequence[float] | None = None,
                   channel_std: Sequence[float] | None = None) -> torch.Tensor:
    """Random flips, an optional random rotation, contrast/offset jitter and camera lighting changes of a
    normalised batch (N, C, H, W).

    A floor seen from above has no up or left (flips), and the platform crosses the same floor at any heading: a
    carpet's pile or a tile grid reads at 0° on one drive and at 90° or 45° on the next. ``rotation``:

    * ``none``: flips only;
    * ``quarter``: each image is also transposed with probability 1/2, so with the flips every image takes one
      of the 8 exact quarter-turn and mirror orientations (no resampling, square images only);
    * ``any``: each image is turned by an angle drawn uniformly from [-180°, 180°) (bicubic, borders reflected
      so that no blank corners appear). Resampling softens fine texture (bicubic less than bilinear), so these
      training images are smoother than the test frames.

    ``jitter`` is the full width of the gain and offset ranges, applied to the normalised values (a contrast
    change around the train mean and a small offset). ``exposure`` and ``white_balance`` change the light the
    camera records, on its pixel values (the batch de-normalised by ``channel_mean`` / ``channel_std``, the
    train split's statistics, and normalised again): each image's brightness is scaled by a factor drawn from
    [1 - exposure, 1 + exposure] (auto-exposure, sun and cloud, indoor lamps: tens of percent between places
    and drives) and each of its channels by one from [1 - white_balance, 1 + white_balance] (the light's colour
    and the camera's white balance). A 10 % brightness change of a floor at mean 0.3 and spread 0.1 moves the
    normalised values by 0.3, which ``jitter``'s offset alone never reaches.

    Draws from torch's global generator, so Lightning's seeding makes a fit repeatable; ``none`` draws exactly
    as before rotation existed, and exposure and white balance draw after everything else (nothing is drawn
    when both are 0), so fits without them repeat the earlier ones.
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
    x = x * gain + shift
    check_light(exposure, white_balance)
    if exposure or white_balance:
        if channel_mean is None or channel_std is None:
            raise ValueError("exposure and white_balance change the camera's pixel values: give channel_mean and "
                             "channel_std, the normalisation of the batch")
        mean = torch.as_tensor(channel_mean, dtype=x.dtype, device=x.device).view(1, -1, 1, 1)
        std = torch.as_tensor(channel_std, dtype=x.dtype, device=x.device).view(1, -1, 1, 1)
        if mean.shape[1] != x.shape[1] or std.shape[1] != x.shape[1]:
            raise ValueError(f"channel_mean and channel_std need one value per channel ({x.shape[1]}), got "
                             f"{len(channel_mean)} and {len(channel_std)}")
        light = (1 + exposure * (2 * torch.rand(n, 1, 1, 1, device=x.device) - 1)) \
            * (1 + white_balance * (2 * torch.rand(n, x.shape[1], 1, 1, device=x.device) - 1))
        x = ((x * std + mean) * light - mean) / std
    return x


def check_light(exposure: float, white_balance: float) -> None:
    """Both are the largest relative change of the light, in [0, 1): at 1 or more a factor could reach 0 or turn
    the image negative."""
    for name, value in (("exposure", exposure), ("white_balance", white_balance)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0.0 <= value < 1.0:
            raise ValueError(f"{name} must be a number in [0, 1) (the largest relative change of the light), "
                             f"got {value!r}")


def rotate(images: torch.Tensor, radians: torch.Tensor, mode: str = "bicubic") -> torch.Tensor:
    """Each image (N, C, H, W) turned by its angle about the centre; borders reflected."""
    cos, sin, zero = radians.cos(), radians.sin(), torch.zeros_like(radians)
    theta = torch.stack([torch.stack([cos, -sin, zero], 1), torch.stack([sin, cos, zero], 1)], 1)
    grid = F.affine_grid(theta.to(images.dtype), list(images.shape), align_corners=False)
    return F.grid_sample(images, grid, mode=mode, padding_mode="reflection", align_corners=False)


def random_quarter_turns(images: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
    """Each image of a batch (N, C, H, W) turned by 0, 1, 2 or 3 quarters, drawn uniformly (exact, no
    resampling; square images only), from ``generator`` (torch's global one if None).

    For a visual VAE (``image_turns``): the frames of a floor seen at another heading then lie in what it was
    trained on, so its code of a frame turned by a quarter is not that of an image it never saw.
    """
    if images.ndim != 4 or images.shape[-1] != images.shape[-2]:
        raise ValueError(f"quarter turns need a batch of square images (N, C, H, H), got shape {tuple(images.shape)}")
    turns = torch.randint(0, 4, (len(images),), generator=generator)
    out = images.clone()
    for k in range(1, 4):
        chosen = turns == k
        if chosen.any():
            out[chosen] = torch.rot90(images[chosen], k, (2, 3))
    return out
