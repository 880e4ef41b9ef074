"""Wall time of the main job, cold (scene generated and features extracted) as a new user sees it.

    .venv/bin/python bench/main_job.py [--seeds 0 1 2] [--compare DIR] [-- extra Hydra overrides]

Runs `python -m terrain.train experiment=ours scene=GHC seed=<s>` in a subprocess with a fresh data directory per
run, and prints a Markdown table: wall time, the stage timings from each run's metrics.json, NMI and test accuracy,
per run and as medians / means per code. `--compare DIR` (a checkout of other code, e.g. `git worktree add
/tmp/before <commit>`) runs that code's `terrain.train` too, alternating with this checkout's run by run, so both
see the same machine state.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run_once(code: Path, seed: int, overrides: list[str]) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "terrain.train", "experiment=ours", "scene=GHC", f"seed={seed}",
               f"paths.data_dir={tmp}/data", f"paths.log_dir={tmp}/outputs", "trainer.enable_progress_bar=false",
               *overrides]
        # `-m` puts the working directory first on sys.path: the run imports `code`'s terrain package
        env = {**os.environ, "PYTHONPATH": str(code)}
        start = time.perf_counter()
        subprocess.run(cmd, cwd=code, env=env, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        wall = time.perf_counter() - start
        metrics = json.loads(next(Path(tmp, "outputs").rglob("metrics.json")).read_text())
    return {"wall_s": wall, **{k: metrics["timings"].get(k, float("nan")) for k in TIMINGS},
            "nmi": metrics["cluster"]["nmi"], "test_accuracy": metrics["test"]["accuracy"]}


TIMINGS = ("features_s", "representation_s", "clustering_s", "classifier_s", "test_s", "total_s")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--compare", type=Path, default=None, help="another checkout, run alternately with this one")
    ap.add_argument("overrides", nargs="*", default=[])
    args = ap.parse_args()
    codes = {"this": ROOT} | ({"compare": args.compare.resolve()} if args.compare else {})
    rows = []
    for seed in args.seeds:
        for name, code in codes.items():
            row = {"code": name, "seed": seed, **run_once(code, seed, args.overrides)}
            rows.append(row)
            print(row, file=sys.stderr, flush=True)
    keys = [k for k in rows[0] if k not in ("code", "seed")]
    print(f"machine: {platform.machine()}, {platform.processor() or '?'}, {os.cpu_count()} cores; "
          f"python {platform.python_version()}; " + "; ".join(f"{n} = {c}" for n, c in codes.items()))
    print("| code | seed | " + " | ".join(keys) + " |")
    print("|" + "---|" * (len(keys) + 2))
    for r in rows:
        print(f"| {r['code']} | {r['seed']} | " + " | ".join(f"{r[k]:.1f}" for k in keys) + " |")
    for name in codes:
        mine = [r for r in rows if r["code"] == name]
        cells = [f"{statistics.median(r[k] for r in mine):.1f}" if k.endswith("_s")
                 else f"{statistics.mean(r[k] for r in mine):.1f}" for k in keys]
        print(f"| **{name}** | median (s) / mean | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
