"""Peak memory of decoding + cropping a recording's frames: held in memory vs streamed into the cache's .npy.

    .venv/bin/python bench/image_memory.py [--frames 9000]

Writes a ``--frames``-frame 160x160 mp4 (5 min at 30 fps) to a temp dir, then in fresh processes: the imports alone,
``read_images`` into memory, and ``read_images(into=...)`` as the cache uses it. Peak RSS per process (torch,
OpenCV and torchaudio imports included); the crops are 128x128x3 bytes each (9,000 frames: 442 MB).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

CHILD = """
import resource, sys, time
from pathlib import Path
from terrain.datamodules.features import FeatureConfig, read_images
mode, src = sys.argv[1], Path(sys.argv[2])
t = time.perf_counter()
if mode != "imports":
    into = src.parent / "images.npy" if mode == "streamed" else None
    crops, _ = read_images(src, 30.0, FeatureConfig(crop_size=None), into=into)
    assert len(crops) > 0
print(f"{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} {time.perf_counter() - t:.1f}")
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=9000)
    args = ap.parse_args()
    import numpy as np

    from terrain.datamodules.scene import write_split

    with tempfile.TemporaryDirectory() as tmp:
        split = Path(tmp) / "train"
        rng = np.random.default_rng(0)
        frames = (np.full((160, 160, 3), (i * 7) % 256, np.uint8) for i in range(args.frames))
        write_split(split, frames, (0.1 * rng.standard_normal(args.frames * 735 + 2205)).astype(np.float32)[:, None],
                    22050, 30.0)
        print(f"{args.frames} frames\n\n| mode | peak RSS MB | decode + crop s |\n|---|---|---|")
        for mode in ("imports", "in memory", "streamed"):
            out = subprocess.run([sys.executable, "-c", CHILD, mode, str(split / "video.mp4")], capture_output=True,
                                 text=True, check=True).stdout.split()
            print(f"| {mode} | {out[0]} | {out[1] if mode != 'imports' else '–'} |")


if __name__ == "__main__":
    main()
