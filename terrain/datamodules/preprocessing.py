"""How a camera frame becomes a network input: the one definition shared by training, evaluation and predict.

Frame (H, W, 3) uint8 RGB -> centre square crop (``crop_size`` source pixels, or the largest square when None) ->
resize to ``image_size`` (area interpolation) -> float in [0, 1] -> standardised per channel with the train
split's statistics. The parameters travel in the classifier's checkpoint so that the robot prepares frames
exactly as training did.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from functools import cached_property
from pathlib import Path
from typing import Sequence

import cv2
import numpy as np
import torch

from terrain.datamodules.scene import SceneFormatError


def crop_resize(frame: np.ndarray, crop_size: int | None, image_size: int, source: Path | None = None,
                advice: str = "set data.features.crop_size to null for the largest centred square",
                from_bgr: bool = False) -> np.ndarray:
    """Centre square crop resized to ``image_size``: (image_size, image_size, 3) uint8; ``from_bgr``: the frame is
    in OpenCV's BGR order and the crop is returned as RGB."""
    h, w = frame.shape[:2]
    side = crop_size or min(h, w)
    if side > min(h, w):
        raise SceneFormatError(f"{source or 'frame'}: frames are {w}x{h}, smaller than the {side}x{side} centre crop "
                               f"({advice})")
    top, left = (h - side) // 2, (w - side) // 2
    crop = frame[top:top + side, left:left + side]
    if side != image_size:
        crop = cv2.resize(crop, (image_size, image_size), interpolation=cv2.INTER_AREA)
    return cv2.cvtColor(crop, cv2.COLOR_BGR2RGB) if from_bgr else np.ascontiguousarray(crop)


@dataclass(frozen=True)
class ImagePreprocessing:
    crop_size: int | None
    image_size: int
    image_mean: Sequence[float]  # per RGB channel, of the train split's crops in [0, 1]
    image_std: Sequence[float]
    source_size: Sequence[int] | None = None  # (width, height) of the training frames; None: not recorded

    def crop(self, frame: np.ndarray, source: Path | None = None, from_bgr: bool = False) -> np.ndarray:
        trained = f"{self.source_size[0]}x{self.source_size[1]} " if self.source_size else ""
        return crop_resize(frame, self.crop_size, self.image_size, source,
                           advice=f"the classifier was trained on centre crops of {trained}frames; give frames of "
                                  "the training camera's size", from_bgr=from_bgr)

    def field_of_view_warning(self, frame: np.ndarray, source: Path | None = None) -> str | None:
        """What is wrong when frames differ in size from the training frames: a fixed-pixel crop then covers
        another part of the view (and the textures another scale)."""
        h, w = frame.shape[:2]
        if self.source_size is None or (w, h) == tuple(self.source_size):
            return None
        tw, th = self.source_size
        if self.crop_size is None and abs(w * th - h * tw) <= 0.01 * w * th:
            return None  # the largest centred square of the same aspect: the same view, only rescaled
        crop = f"the {self.crop_size}-pixel centre crop" if self.crop_size else "the largest centred square"
        return (f"{source or 'input'}: frames are {w}x{h} but the classifier was trained on "
                f"{self.source_size[0]}x{self.source_size[1]} frames; {crop} covers another field of view, so "
                "predictions may be wrong (resize the video to the training size, or retrain)")

    @cached_property
    def _mean_std(self) -> tuple[torch.Tensor, torch.Tensor]:  # built once, not per frame
        return (torch.as_tensor(self.image_mean, dtype=torch.float32).view(3, 1, 1),
                torch.as_tensor(self.image_std, dtype=torch.float32).view(3, 1, 1))

    def normalise(self, crops: np.ndarray) -> torch.Tensor:
        """uint8 crops (..., S, S, 3) -> standardised float32 tensor (..., 3, S, S)."""
        x = torch.from_numpy(np.array(crops, dtype=np.uint8, copy=True)).movedim(-1, -3).float().div_(255.0)
        mean, std = self._mean_std
        return (x - mean) / std

    def to_dict(self) -> dict:
        """Plain types only: stored in checkpoints as hyper-parameters."""
        d = asdict(self)
        d["image_mean"], d["image_std"] = [float(v) for v in self.image_mean], [float(v) for v in self.image_std]
        d["source_size"] = None if self.source_size is None else [int(v) for v in self.source_size]
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "ImagePreprocessing":
        size = d.get("source_size")
        return cls(crop_size=d["crop_size"], image_size=d["image_size"], image_mean=tuple(d["image_mean"]),
                   image_std=tuple(d["image_std"]), source_size=None if size is None else tuple(size))
