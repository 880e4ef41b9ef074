"""An hour of driving end to end: features -> representation -> pseudo labels, wall time and peak memory per stage.

    .venv/bin/python bench/hour_run.py [--minutes 60] [--epochs 2] [--keep DIR]

Writes a synthetic GHC scene whose train split lasts --minutes (30 fps: 60 min = 108,000 frames; audio at the
generator's 44.1 kHz; `hard` nuisance) and a 10 s test split, in the recorded format, then runs

    python -m terrain.train experiment=ours scene=recorded scene.path=<it> stages.representation.max_epochs=<E>
        stages.classifier.max_epochs=0

in a subprocess (pseudo labels only: the classifier's cost per image is bench/training_speed.py's). The
representation trains on every 2nd frame (data.frame_stride.representation, the default), so one epoch is
54,000 images for an hour. Prints the generation time, each stage's wall time and the process's peak RSS at the
end of each stage (from metrics.json; memory-mapped cache pages the process touched count), and the run's NMI.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--epochs", type=int, default=2)
    ap.add_argument("--keep", type=Path, default=None, help="work here (kept) instead of a temp dir")
    args = ap.parse_args()

    n_frames = int(round(args.minutes * 60 * 30))
    with tempfile.TemporaryDirectory() as tmp:
        work = args.keep or Path(tmp)
        t = time.perf_counter()
        scene = work / "scene" / "GHC_hour"
        # in its own process: the generator holds the hour's audio and route in memory, and a process started
        # from this one must not look as if it had
        subprocess.run([sys.executable, "-c", "import sys; from terrain.synthetic import generate_scene; "
                        f"generate_scene(sys.argv[1], 'GHC', seed=0, frames={{'train': {n_frames}, 'test': 300}})",
                        str(scene)], cwd=ROOT, check=True, stderr=subprocess.DEVNULL)
        generate_s = time.perf_counter() - t
        # a fresh run directory and feature cache each time, also in a kept --keep dir: features measured cold
        run = work / "runs" / time.strftime("%Y%m%d-%H%M%S")
        cmd = [sys.executable, "-m", "terrain.train", "experiment=ours", "scene=recorded", "scene.name=GHC",
               f"scene.path={scene}", f"stages.representation.max_epochs={args.epochs}",
               "stages.classifier.max_epochs=0", f"paths.data_dir={run}/data", f"paths.cache_dir={run}/cache",
               f"paths.log_dir={run}/logs", f"hydra.run.dir={run}/out", "trainer.enable_progress_bar=false"]
        t = time.perf_counter()
        subprocess.run(cmd, cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
        wall = time.perf_counter() - t
        metrics = json.loads((run / "out" / "metrics.json").read_text())
    timings, peaks = metrics["timings"], metrics["peak_rss_mib"]
    print(f"train split: {metrics['n_train_frames']:,} frames ({metrics['n_train_frames'] / 30 / 60:.1f} min at "
          f"30 fps); representation: {args.epochs} epochs on every 2nd frame; scene generation "
          f"{generate_s:.0f} s (not a pipeline stage)")
    print("| stage | wall s | peak RSS MiB (end of stage) |")
    print("|---|---|---|")
    print(f"| features (MFCC + crops, cached) | {timings['features_s']:.0f} | {peaks['features']:,.0f} |")
    print(f"| representation (VAE training) | {timings['representation_s']:.0f} | – |")
    print(f"| pseudo labels (encode + cluster + baselines) | {timings['clustering_s']:.0f} | "
          f"{peaks['representation']:,.0f} |")
    print(f"| whole run (python -m terrain.train) | {wall:.0f} | {max(peaks.values()):,.0f} |")
    c = metrics["cluster"]
    print(f"cluster/nmi {c.get('nmi', float('nan')):.1f}, sequences {c.get('n_sequences', '?')}, "
          f"sequence ceiling {c.get('sequence_ceiling_nmi', float('nan')):.1f}, visual share of eq. 3 "
          f"{c.get('switch_visual_share', float('nan')):.2f}; same-latent baselines: "
          + ", ".join(f"{k[4:]} {v:.1f}" for k, v in c.items() if k.startswith("nmi_")))


if __name__ == "__main__":
    main()
