"""The scene writer: one split's route, audio and frames from one seed, written in the recorded-scene format."""

from __future__ import annotations

import zlib
from pathlib import Path

import numpy as np
import yaml
from tqdm.auto import tqdm

from terrain.datamodules.scene import SPLITS, read_scene_info, write_scene_info, write_split
from terrain.io import atomic_directory
from terrain.clustering.metrics import nmi
from terrain.synthetic.library import CLASS_LIBRARY, SCENE_CLASSES
from terrain.synthetic.nuisance import NUISANCES, Nuisance
from terrain.synthetic.nuisance import nuisance as get_nuisance
from terrain.synthetic.looks import render_frames
from terrain.synthetic.route import AUDIO_RATE, CAMERA_LEAD_M, FPS, Route, make_route
from terrain.synthetic.sounds import synthesize_audio
from terrain.log import RankedLogger

log = RankedLogger(__name__)

GENERATOR_VERSION = 1

# frames per split, and the range of segment lengths in metres
SIZES = {
    "tiny": {"train": 240, "test": 150, "segment_m": (1.5, 3.0)},
    "default": {"train": 2700, "test": 1350, "segment_m": (4.0, 12.0)},
    "paper": {"train": 8000, "test": 8000, "segment_m": (4.0, 14.0)},
}


def synthetic_scene_dir(data_dir: str | Path, name: str, size: str = "default", seed: int = 0,
                        nuisance: str = "hard") -> Path:
    """``<data_dir>/synthetic/<name>_<size>[_<nuisance>]_seed<seed>`` (``hard`` keeps the name it always had)."""
    tag = "" if nuisance == "hard" else f"_{nuisance}"
    return Path(data_dir) / "synthetic" / f"{name}_{size}{tag}_seed{seed}"


def _split_seed(seed: int, scene_name: str, split: str) -> np.random.SeedSequence:
    return np.random.SeedSequence([seed, zlib.crc32(scene_name.encode()), SPLITS.index(split), GENERATOR_VERSION])


def simulate_split(class_names: tuple[str, ...], n_frames: int, segment_m: tuple[float, float], seed: int,
                   scene_name: str, split: str, layout: list[dict] | None = None, speed: float | None = None,
                   nz: Nuisance = NUISANCES["hard"]):
    """(route, audio, iterator of (frame, segment at the image centre)) for one split, all from one seed."""
    ss = _split_seed(seed, scene_name, split)
    rng = np.random.default_rng(ss)
    classes = [CLASS_LIBRARY[c] for c in class_names]
    route = make_route(rng, classes, n_frames, segment_m, layout, speed, nz)
    audio = synthesize_audio(np.random.default_rng(ss.spawn(1)[0]), classes, route, nz)
    return route, audio, render_frames(rng, classes, route, nz)


def generate_split(split_dir: Path, class_names: tuple[str, ...], n_frames: int, segment_m: tuple[float, float],
                   seed: int, scene_name: str, split: str, as_frames_folder: bool = False,
                   nz: Nuisance = NUISANCES["hard"]) -> tuple[float, int]:
    """Write one split; returns its lag ceiling, the NMI (x100) of the terrain under the wheel against the
    camera's labels (the best any labelling that follows the microphone without lag compensation can score), and
    its true camera -> wheel lag in frames (Route.camera_lag_frames; None for a route shorter than the lead)."""
    route, audio, rendered = simulate_split(class_names, n_frames, segment_m, seed, scene_name, split, nz=nz)
    labels: list[str] = []

    def frames():
        for frame, segment in tqdm(rendered, total=n_frames, desc=f"render {scene_name}/{split}", unit="fr",
                                   ):
            labels.append(class_names[route.segments[segment].cls])
            yield frame

    # labels fill while the frames are written; write_split reads them afterwards
    write_split(split_dir, frames(), audio, AUDIO_RATE, FPS, labels=labels, as_frames_folder=as_frames_folder)
    return nmi([class_names.index(c) for c in labels], route.frame_wheel_class), route.camera_lag_frames()


def generate_scene(scene_dir: str | Path, name: str, size: str = "default", seed: int = 0,
                   classes: tuple[str, ...] | None = None, frames: dict[str, int] | None = None,
                   as_frames_folder: bool = False, nuisance: str = "hard") -> Path:
    """Write a synthetic scene (both splits) to ``scene_dir`` atomically; returns ``scene_dir``.

    ``name`` selects the class list of one of the paper's scenes unless ``classes`` is given; ``nuisance`` is a
    preset of terrain/synthetic/nuisance.py.
    """
    scene_dir = Path(scene_dir)
    if (scene_dir / "scene.yaml").is_file():
        return scene_dir
    if size not in SIZES:
        raise ValueError(f"unknown synthetic size {size!r}; choose one of {sorted(SIZES)}")
    if classes is None:
        if name not in SCENE_CLASSES:
            raise ValueError(f"no class list for synthetic scene {name!r}; known: {sorted(SCENE_CLASSES)}")
        classes = SCENE_CLASSES[name]
    unknown = [c for c in classes if c not in CLASS_LIBRARY]
    if unknown:
        raise ValueError(f"no synthetic model for classes {unknown}; known: {sorted(CLASS_LIBRARY)}")
    nz = get_nuisance(nuisance)
    counts = {s: (frames or {}).get(s, SIZES[size][s]) for s in SPLITS}
    segment_m = nz.segment_m or SIZES[size]["segment_m"]
    log.info("generating synthetic scene %s (%s, %s nuisance, seed %d) in %s", name, size, nuisance, seed, scene_dir)
    with atomic_directory(scene_dir) as tmp:
        written = {split: generate_split(tmp / split, tuple(classes), counts[split], segment_m, seed, name, split,
                                         as_frames_folder, nz) for split in SPLITS}
        write_scene_info(tmp, name, FPS, classes, extra={
            "synthetic": {"generator_version": GENERATOR_VERSION, "size": size, "seed": seed, "frames": counts,
                          "nuisance": nuisance, "audio_rate": AUDIO_RATE,
                          "camera_lead_m": CAMERA_LEAD_M, "labels": "terrain at the image centre",
                          "lag_ceiling_nmi": {split: w[0] for split, w in written.items()},
                          "camera_lag_frames": {split: w[1] for split, w in written.items() if w[1] is not None}},
        })
    return scene_dir


def split_route(scene_dir: str | Path, split: str) -> Route | None:
    """The route (segments, speed, wheel position per frame) of a synthetic split, simulated again from
    scene.yaml's generator settings (no frames or audio are made); None for a recorded scene."""
    info = read_scene_info(scene_dir)
    meta = (yaml.safe_load((Path(scene_dir) / "scene.yaml").read_text(encoding="utf-8")) or {}).get("synthetic")
    if not isinstance(meta, dict):
        return None
    if meta.get("generator_version") != GENERATOR_VERSION:
        raise ValueError(f"{Path(scene_dir) / 'scene.yaml'}: written by generator version "
                         f"{meta.get('generator_version')!r}, this is version {GENERATOR_VERSION}")
    # scenes from before the presets are the hard generator
    return planned_route(info.name, split, meta["size"], meta["seed"], meta.get("nuisance", "hard"),
                         tuple(info.classes), meta["frames"][split])


def planned_route(name: str, split: str, size: str = "default", seed: int = 0, nuisance: str = "hard",
                  classes: tuple[str, ...] | None = None, n_frames: int | None = None) -> Route:
    """The route (segments, speed, wheel position per frame) that :func:`generate_scene` with these settings draws
    for ``split``, simulated without writing or rendering anything (e.g. to find scene seeds whose test split
    shows a look the train split lacks)."""
    nz = get_nuisance(nuisance)
    classes = SCENE_CLASSES[name] if classes is None else classes
    return make_route(np.random.default_rng(_split_seed(seed, name, split)), [CLASS_LIBRARY[c] for c in classes],
                      SIZES[size][split] if n_frames is None else n_frames, nz.segment_m or SIZES[size]["segment_m"],
                      nz=nz)


def true_camera_lag_frames(scene_dir: str | Path, split: str) -> int | None:
    """The true camera -> wheel lag of a synthetic split (scene.yaml's ``camera_lag_frames``); for a scene written
    before that field, from its route (:func:`split_route`). None for a recorded scene."""
    info = read_scene_info(scene_dir)
    if info.camera_lag_frames is not None:
        return info.camera_lag_frames.get(split)
    route = split_route(scene_dir, split)
    return None if route is None else route.camera_lag_frames()


def looks_unseen_in_train(scene_dir: str | Path, train_frames=None) -> np.ndarray | None:
    """Per test frame, whether the look of its terrain at the image centre (e.g. the sand linoleum, not only
    "Linoleum") appears in none of the train frames ``train_frames`` (indices; None: all); None for a recorded
    scene.

    Each segment draws one of its class's looks, so a short test split can show a look the train frames never
    do. A camera-only classifier fitted on those frames has not seen that appearance: its test accuracy on them
    says how far it generalises beyond the looks it was taught (bench/classifier_seeds.py passes the frames the
    classifier fits on).
    """
    routes = {split: split_route(scene_dir, split) for split in ("train", "test")}
    if routes["train"] is None:
        return None
    train = routes["train"].frame_camera_look
    taught = set(map(tuple, train if train_frames is None else train[np.asarray(train_frames)]))
    return np.array([tuple(key) not in taught for key in routes["test"].frame_camera_look], dtype=bool)
