"""The image path's speed against its peers: decode + centre crop + resize, frames/s.

    .venv/bin/pip install -e '.[bench]'    # PyAV (optional peer; its rows are left out without it)
    .venv/bin/python bench/image_speed.py [--frames 600] [--repeats 3]

A --frames-frame 640x480 mp4 (a common robot camera; smooth random texture, so the codec has work to do) and a
frames/ folder of the same frames as PNG, in a temp dir. The pipeline's path is `read_images` with
`crop_size=null` (the largest centred square, 480 px, area-resized to 128): decode (OpenCV), BGR -> RGB, crop,
resize. Peers, timed alternately in one process, median of --repeats:

* OpenCV decode alone (no colour conversion, crop or resize): the floor of any OpenCV-based path;
* PyAV (FFmpeg) decode to RGB, then the same crop + resize;
* the crop + resize alone on decoded frames: OpenCV INTER_AREA (ours) vs Pillow BOX vs torchvision's antialiased
  resize (tensor path);
* a frames/ folder: ours (cv2.imread) vs Pillow (open + crop + resize).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import torch

from terrain.datamodules.features import FeatureConfig, read_images
from terrain.datamodules.preprocessing import crop_resize
from terrain.datamodules.scene import write_split

FPS = 30.0


def frames_of(n: int, rng: np.random.Generator) -> list[np.ndarray]:
    base = cv2.resize(rng.integers(0, 255, (60, 80, 3), dtype=np.uint8), (640, 480), interpolation=cv2.INTER_CUBIC)
    return [np.roll(base, 4 * i, axis=1) for i in range(n)]  # a floor sliding past the camera


def timed(fn) -> float:
    t = time.perf_counter()
    n = fn()
    return n / (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=600)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    cfg = FeatureConfig(crop_size=None)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        frames = frames_of(args.frames, rng)
        audio = (0.1 * rng.standard_normal((int(args.frames / FPS * 22050) + 1, 1))).astype(np.float32)
        write_split(tmp / "video", frames, audio, 22050, FPS)
        write_split(tmp / "png", frames, audio, 22050, FPS, as_frames_folder=True)
        video, folder = tmp / "video" / "video.mp4", tmp / "png" / "frames"
        decoded = frames  # RGB, as read_images yields them

        def opencv_decode_only() -> int:
            cap, n = cv2.VideoCapture(str(video)), 0
            while cap.read()[0]:
                n += 1
            cap.release()
            return n

        def ours_video() -> int:
            return len(read_images(video, FPS, cfg)[0])

        def ours_folder() -> int:
            return len(read_images(folder, FPS, cfg)[0])

        def crop_ours() -> int:
            for f in decoded:
                crop_resize(f, None, 128)
            return len(decoded)

        def crop_pillow() -> int:
            from PIL import Image

            for f in decoded:
                h, w = f.shape[:2]
                s = min(h, w)
                box = ((w - s) // 2, (h - s) // 2, (w - s) // 2 + s, (h - s) // 2 + s)
                np.asarray(Image.fromarray(f).resize((128, 128), Image.Resampling.BOX, box=box))
            return len(decoded)

        def crop_torchvision() -> int:
            from torchvision.transforms.v2 import functional as TF

            for f in decoded:
                t = torch.from_numpy(f).permute(2, 0, 1)
                TF.resize(TF.center_crop(t, [min(f.shape[:2])] * 2), [128, 128], antialias=True)
            return len(decoded)

        def pillow_folder() -> int:
            from PIL import Image

            paths = sorted(folder.iterdir())
            for p in paths:
                with Image.open(p) as im:
                    w, h = im.size
                    s = min(w, h)
                    box = ((w - s) // 2, (h - s) // 2, (w - s) // 2 + s, (h - s) // 2 + s)
                    np.asarray(im.convert("RGB").resize((128, 128), Image.Resampling.BOX, box=box))
            return len(paths)

        cases = {
            ("video", "ours: read_images (OpenCV decode + RGB + crop + resize)"): ours_video,
            ("video", "OpenCV decode alone"): opencv_decode_only,
            ("crop + resize", "ours: OpenCV INTER_AREA"): crop_ours,
            ("crop + resize", "Pillow BOX"): crop_pillow,
            ("crop + resize", "torchvision resize (antialias)"): crop_torchvision,
            ("frames/ folder (PNG)", "ours: read_images (cv2.imread)"): ours_folder,
            ("frames/ folder (PNG)", "Pillow open + crop + resize"): pillow_folder,
        }
        try:
            import av

            def pyav_video() -> int:
                n = 0
                with av.open(str(video)) as container:
                    for frame in container.decode(video=0):
                        crop_resize(frame.to_ndarray(format="rgb24"), None, 128)
                        n += 1
                return n

            cases[("video", "PyAV decode to RGB + the same crop + resize")] = pyav_video
        except ImportError:
            print("PyAV not installed: its row is left out (pip install -e '.[bench]')")
        rates: dict = {key: [] for key in cases}
        for _ in range(args.repeats):
            for key, fn in cases.items():
                rates[key].append(timed(fn))
    print(f"{args.frames} frames of 640x480, crop 480 -> 128; OpenCV {cv2.__version__}, {cv2.getNumThreads()} "
          f"OpenCV threads, torch {torch.get_num_threads()} threads; median of {args.repeats}")
    print("| step | implementation | frames/s | × ours |")
    print("|---|---|---|---|")
    steps = list(dict.fromkeys(step for step, _ in rates))
    for (step, impl), values in sorted(rates.items(), key=lambda kv: steps.index(kv[0][0])):
        ours = statistics.median(next(v for (s, i), v in rates.items() if s == step and i.startswith("ours")))
        rate = statistics.median(values)
        print(f"| {step} | {impl} | {rate:.0f} | {rate / ours:.2f} |")


if __name__ == "__main__":
    main()
