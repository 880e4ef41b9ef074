"""`python -m terrain.predict ckpt_path=<classifier.ckpt> input=<video | frames/ | scene split dir>`

Camera only, as on the robot: every frame is prepared as in training (the checkpoint's ImagePreprocessing),
classified by Lightning's predict loop (``TerrainClassifier.predict_step``), and written as
``frame,time_s,label,cluster,confidence`` to ``output`` (atomically). ``time_s`` is the frame's time from the
video's start, index / fps, the time training pairs a frame with its audio by (scene.yaml's fps for a split
directory, a drive of it or their own video or frames/ folder, else the container's); it is empty for a frames
folder outside a scene. Reports frames per second, decoding included.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Iterator

import hydra
import lightning as L
import numpy as np
import torch
from omegaconf import DictConfig
from torch.utils.data import DataLoader, IterableDataset
from tqdm.auto import tqdm

from terrain.checks import is_int
from terrain.datamodules.preprocessing import ImagePreprocessing
from terrain.datamodules.scene import (IMAGE_SUFFIXES, VIDEO_NAMES, SceneFormatError, container_frame_rate,
                                       estimate_frame_count, iter_frames, read_scene_info, video_source)
from terrain.io import atomic_write_csv
from terrain.log import RankedLogger
from terrain.models import TerrainClassifier

log = RankedLogger(__name__)


def _scene_fps(split_dir: Path) -> float | None:
    """scene.yaml's fps for a split directory (<scene>/test) or one drive of it (<scene>/test/<drive>)."""
    split_dir = split_dir.absolute()  # "." has a parent too
    scene_dir = next((d for d in (split_dir.parent, split_dir.parent.parent) if (d / "scene.yaml").is_file()), None)
    return read_scene_info(scene_dir).fps if scene_dir is not None else None


def frame_source(path: Path) -> tuple[Path, float | None]:
    """A video file, a frames folder, or a split directory of a scene, with the frame rate of its scene.yaml where
    it is part of one (a split, a drive of it, or their own video or frames/ folder), else None.

    A directory holding a video (or a frames/ folder) is a split directory, whatever images lie beside it.
    """
    if not path.exists():
        raise SceneFormatError(f"{path}: input missing (a video file, a frames/ folder or a scene split directory)")
    if path.name in VIDEO_NAMES + ("frames",):  # a split's (or drive's) own source
        return path, _scene_fps(path.parent)
    if path.is_file():
        return path, None
    if any((path / name).exists() for name in VIDEO_NAMES + ("frames",)):
        source = video_source(path)
        stray = [p.name for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES]
        if stray:
            log.warning("%s: ignoring %d image(s) beside %s (%s)", path, len(stray), source.name,
                        ", ".join(stray[:3]))
        return source, _scene_fps(path)
    if any(p.suffix.lower() in IMAGE_SUFFIXES for p in path.iterdir()):
        return path, None
    if (path / "scene.yaml").is_file():  # a scene's root
        splits = sorted(d.name for d in path.iterdir() if d.is_dir())
        raise SceneFormatError(f"{path}: a scene's root (splits: {', '.join(splits)}); give a split folder "
                               f"({path.name}/test), one drive of it, or a video")
    drives = sorted(d.name for d in path.iterdir() if d.is_dir() and any((d / n).exists() for n in VIDEO_NAMES + ("frames",)))
    if drives:
        raise SceneFormatError(f"{path}: holds drive folders ({', '.join(drives)}); give one drive's folder or video")
    return video_source(path), None  # raises: names what is missing


class CameraFrames(IterableDataset):
    """Frames of a video or frames folder, decoded lazily and prepared as in training: {"image", "index"}.

    Warns once when the frames differ in size from the training frames; shows a progress bar with an ETA.
    """

    def __init__(self, source: Path, fps: float | None, preprocessing: ImagePreprocessing, progress: bool = True):
        self.source, self.fps, self.preprocessing, self.progress = source, fps, preprocessing, progress

    def __iter__(self) -> Iterator[dict[str, torch.Tensor]]:
        frames = iter_frames(self.source, self.fps, bgr=True)  # channels swapped on the crop (crop_resize)
        bar = tqdm(frames, total=estimate_frame_count(self.source) if self.progress else None, desc=f"predict {self.source.name}",
                   unit="fr", disable=not self.progress)
        for i, frame in enumerate(bar):
            if i == 0 and (warning := self.preprocessing.field_of_view_warning(frame, self.source)):
                log.warning(warning)
            crop = self.preprocessing.crop(frame, self.source, from_bgr=True)
            yield {"image": self.preprocessing.normalise(crop),
                   "index": torch.tensor(i, dtype=torch.long)}


def load_classifier(ckpt_path: Path, map_location: str = "cpu") -> TerrainClassifier:
    """The camera-only classifier of a checkpoint written by terrain.train.

    Read with ``weights_only=True``: tensors and plain containers only, so a file that would run code when
    unpickled is refused before anything in it runs.
    """
    if not ckpt_path.is_file():
        raise FileNotFoundError(f"{ckpt_path}: checkpoint missing")
    try:
        ckpt = torch.load(ckpt_path, map_location=map_location, weights_only=True)
    except Exception as err:  # a truncated zip, random bytes or a pickle with code all land here
        reason = (str(err).strip().splitlines() or [type(err).__name__])[-1][:200]
        if "omegaconf" in str(err):
            raise ValueError(f"{ckpt_path}: refused: written by a terrain.train before 2026-12-13 (OmegaConf objects "
                             "in its hyper-parameters, which a safe load does not accept); retrain, or load it "
                             "yourself with an unsafe torch.load only if you trust the file") from err
        raise ValueError(f"{ckpt_path}: refused: not a checkpoint of plain tensors and containers as terrain.train "
                         f"writes them ({reason})") from err
    hparams = ckpt.get("hyper_parameters") if isinstance(ckpt, dict) else None
    if not isinstance(hparams, dict) or "num_classes" not in hparams or "state_dict" not in ckpt:
        raise ValueError(f"{ckpt_path}: not a classifier checkpoint (give checkpoints/classifier.ckpt of a "
                         "terrain.train run, not representation.ckpt)")
    if not hparams.get("preprocessing"):
        raise ValueError(f"{ckpt_path}: the checkpoint has no preprocessing parameters (trained by terrain.train?)")
    model = TerrainClassifier(**{**hparams, "weights_path": None})  # its weights are in the state_dict
    model.load_state_dict(ckpt["state_dict"])
    return model.eval()


def predict(ckpt_path: str | Path, input_path: str | Path, output: str | Path, batch_size: int = 64,
            accelerator: str = "cpu", progress: bool = True) -> dict:
    ckpt_path = Path(ckpt_path)
    model = load_classifier(ckpt_path)
    prep = ImagePreprocessing.from_dict(model.hparams.preprocessing)
    source, fps = frame_source(Path(input_path))
    # the frames' own bar (CameraFrames) has a total and an ETA; Lightning's would not, for a stream
    trainer = L.Trainer(accelerator=accelerator, devices=1, logger=False, enable_checkpointing=False,
                        enable_model_summary=False, enable_progress_bar=False)
    log.info("labelling %s with %s", source, ckpt_path)
    start = time.perf_counter()
    batches = trainer.predict(model, DataLoader(CameraFrames(source, fps, prep, progress), batch_size=batch_size))
    seconds = time.perf_counter() - start
    probs = torch.cat([b["probs"] for b in batches]).float().numpy()
    names = model.cluster_names
    rate = fps or container_frame_rate(source)  # iter_frames checked the frames' stamps against index / rate
    if rate is None:
        log.warning("%s: no frame rate (%s): time_s is left empty", source,
                    "a frames folder outside a scene" if source.is_dir() else "its container states none")
    atomic_write_csv(output, [["frame", "time_s", "label", "cluster", "confidence"],
                              *([i, "" if rate is None else f"{i / rate:.6f}", names[k], int(k), f"{probs[i, k]:.4f}"]
                                for i, k in enumerate(np.argmax(probs, axis=1)))])
    summary = {"frames": len(probs), "seconds": seconds, "frames_per_s": len(probs) / seconds, "output": str(output),
               "fps": rate}
    log.info("labelled %d frames in %.2f s (%.1f frames/s) -> %s", len(probs), seconds, summary["frames_per_s"], output)
    return summary


@hydra.main(version_base="1.3", config_path="../conf", config_name="predict")
def main(cfg: DictConfig) -> None:
    threads = cfg.get("threads")
    if threads is not None:
        if not is_int(threads) or threads < 1:
            raise ValueError(f"threads must be a whole number >= 1 or null, got {threads!r}")
        torch.set_num_threads(threads)
    summary = predict(cfg.ckpt_path, cfg.input, cfg.output, cfg.batch_size, cfg.accelerator)
    print(f"{summary['frames']} frames, {summary['frames_per_s']:.1f} frames/s -> {summary['output']}")


if __name__ == "__main__":
    main()
