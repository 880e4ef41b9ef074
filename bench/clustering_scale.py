"""Seconds and peak memory of the clustering stage at 10k / 100k / 1M frames.

    .venv/bin/python bench/clustering_scale.py [--frames 10000 100000] [--methods ours audio_em ...] [--threads 2]
        [--repeats 3]

Latents are simulated like a drive's: terrain stretches of 4-20 s at 30 fps over 4 classes, 16-d audio and visual
latents per frame = the class's mean + a slow drift + per-frame noise strong enough that the sequence EM
over-segments (the sizes of real runs' latents, not their values: the cost depends on the frame and sequence
counts). Each (method, size) is fitted in its own subprocess so that its peak RSS is its own; the table gives wall
seconds of ``fit`` and the child's peak RSS (interpreter and imports included, ~150 MB). ``--methods stage``
times what the pipeline's clustering stage runs after encoding: ``ours`` plus every baseline of conf/train.yaml.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time

import numpy as np

METHODS = {
    "ours": "conf/clustering/ours.yaml",
    "audio_em": {"_target_": "terrain.clustering.FrameClustering", "method": "em", "feature_keys": ["audio"]},
    "audio_visual_em": {"_target_": "terrain.clustering.FrameClustering", "method": "em",
                        "feature_keys": ["audio", "visual"]},
    "audio_kmeans": {"_target_": "terrain.clustering.FrameClustering", "method": "kmeans", "feature_keys": ["audio"]},
}


def simulate(n_frames: int, n_classes: int = 4, dim: int = 16, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    lengths = rng.integers(120, 600, size=n_frames // 120 + 2)
    classes = rng.integers(0, n_classes, size=len(lengths))
    labels = np.repeat(classes, lengths)[:n_frames]
    out = {}
    for key, noise in (("audio", 0.6), ("visual", 0.9)):
        means = rng.standard_normal((n_classes, dim))
        drift = np.cumsum(rng.standard_normal((n_frames, dim)) * 0.01, axis=0)
        drift -= np.repeat(drift[::3000], 3000, axis=0)[:n_frames]  # drift stays local (re-centred every 100 s)
        out[key] = (means[labels] + drift + noise * rng.standard_normal((n_frames, dim))).astype(np.float32)
    # the frames' colour and texture statistics (12 per frame), which ours_plus reads beside z_visual
    out["image_stats"] = (rng.standard_normal((n_classes, 12))[labels]
                          + rng.standard_normal((n_frames, 12))).astype(np.float32)
    # the standardised MFCCs (26 per frame) that z_audio compresses, which ours_plus checks z_audio against
    mfcc = out["audio"] @ rng.standard_normal((dim, 26)) + 0.3 * rng.standard_normal((n_frames, 26))
    out["mfcc"] = ((mfcc - mfcc.mean(0)) / mfcc.std(0)).astype(np.float32)
    return out


def child(method: str, n_frames: int) -> None:
    from hydra.utils import instantiate
    from omegaconf import OmegaConf

    X = simulate(n_frames)
    if method == "stage":  # what the pipeline runs: ours, then every baseline of conf/train.yaml on the same latents
        from terrain.callbacks import cluster

        train = OmegaConf.load("conf/train.yaml")
        train.seed = 0
        clusterer = instantiate(OmegaConf.merge(OmegaConf.load(METHODS["ours"]), {"random_state": 0}), _convert_="all")
        baselines = {k: instantiate(v, _convert_="all") for k, v in train.baselines.items()}
        start = time.perf_counter()
        result = cluster(X, clusterer, baselines, None, 4, n_jobs=-1)  # the pipeline's default (threads: null)
        seconds = time.perf_counter() - start
        if result.skipped_baselines:  # a baseline whose features are missing would leave the timing short
            raise SystemExit(f"baselines skipped for want of features: {result.skipped_baselines}")
        model = type("Stage", (), {"n_sequences_": result.metrics.get("n_sequences", 0),
                                   "n_clusters_": result.n_clusters})
    else:
        spec = METHODS[method]
        cfg = OmegaConf.load(spec) if isinstance(spec, str) else OmegaConf.create(spec)
        cfg.n_clusters, cfg.random_state = 4, 0
        model = instantiate(cfg, _convert_="all")
        start = time.perf_counter()
        model.fit(X)
        seconds = time.perf_counter() - start
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps({"method": method, "frames": n_frames, "seconds": seconds, "peak_rss_mb": peak_mb,
                      "n_sequences": int(getattr(model, "n_sequences_", 0)), "n_clusters": int(model.n_clusters_)}))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, nargs="+", default=[10_000, 100_000, 1_000_000])
    ap.add_argument("--methods", nargs="+", default=list(METHODS),
                    help=f"of {list(METHODS)} and 'stage' (ours plus every baseline of conf/train.yaml)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=1, help="fits per row (each in a fresh process): median seconds, "
                                                             "largest peak RSS")
    ap.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        return child(args.child[0], int(args.child[1]))
    env = {**os.environ, "OMP_NUM_THREADS": str(args.threads), "OPENBLAS_NUM_THREADS": str(args.threads),
           "MKL_NUM_THREADS": str(args.threads)}
    print(f"threads {args.threads}; {args.repeats} fit(s) per row: median seconds, largest peak RSS\n\n"
          "| method | frames | sequences | fit s | peak RSS MB |\n|---|---|---|---|---|")
    for n in args.frames:
        for method in args.methods:
            rows = []
            for _ in range(args.repeats):
                r = subprocess.run([sys.executable, __file__, "--child", method, str(n)], capture_output=True,
                                   text=True, env=env, cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
                if r.returncode:
                    print(f"| {method} | {n} | – | failed: {r.stderr.strip().splitlines()[-1][:120]} | – |", flush=True)
                    break
                rows.append(json.loads(r.stdout.strip().splitlines()[-1]))
            else:
                seconds = float(np.median([row["seconds"] for row in rows]))
                peak = max(row["peak_rss_mb"] for row in rows)
                print(f"| {method} | {n:,} | {rows[0]['n_sequences'] or '–'} | {seconds:.1f} | {peak:.0f} |",
                      flush=True)

if __name__ == "__main__":
    main()
