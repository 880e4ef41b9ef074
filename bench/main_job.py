"""Wall time of the main job, cold (scene generated and features extracted) as a new user sees it.

    .venv/bin/python bench/main_job.py [--runs 1] [-- extra Hydra overrides]

Runs `python -m terrain.train experiment=ours scene=GHC` in a subprocess with a fresh data directory per run,
and prints a Markdown table: total wall time and the stage timings from each run's metrics.json (medians over runs).
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=1)
    ap.add_argument("overrides", nargs="*", default=[])
    args = ap.parse_args()
    rows = []
    for _ in range(args.runs):
        with tempfile.TemporaryDirectory() as tmp:
            cmd = [sys.executable, "-m", "terrain.train", "experiment=ours", "scene=GHC", f"paths.data_dir={tmp}/data",
                   f"paths.log_dir={tmp}/outputs", "trainer.enable_progress_bar=false", *args.overrides]
            start = time.perf_counter()
            subprocess.run(cmd, cwd=ROOT, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            wall = time.perf_counter() - start
            metrics = json.loads(next(Path(tmp, "outputs").rglob("metrics.json")).read_text())
            rows.append({"wall_s": wall, **metrics["timings"], "nmi": metrics["cluster"]["nmi"],
                         "test_accuracy": metrics["test"]["accuracy"]})
    keys = list(rows[0])
    print(f"machine: {platform.machine()}, {platform.processor() or '?'}; python {platform.python_version()}; "
          f"runs: {len(rows)}")
    print("| " + " | ".join(keys) + " |")
    print("|" + "---|" * len(keys))
    print("| " + " | ".join(f"{statistics.median(r[k] for r in rows):.1f}" for k in keys) + " |")


if __name__ == "__main__":
    main()
