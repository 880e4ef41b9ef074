"""Score clustering variants on the latents of finished runs, without retraining (how ours_plus was chosen).

    .venv/bin/python bench/select_variant.py <run or multirun dir> [...]

For every run below the given directories (each with checkpoints/representation.ckpt and .hydra/config.yaml of
an AudioVisualVAE experiment and its metrics.json), encodes the train split once and prints the NMI of each candidate in CANDIDATES,
per run and averaged. Use it on development scenes (e.g. scene.synthetic.seed=1), not on the reported ones.
"""

from __future__ import annotations

import json
import statistics
import sys
from pathlib import Path

from hydra.utils import instantiate
from omegaconf import OmegaConf

from terrain.callbacks import encode_split
from terrain.clustering import FeatureSwitchingClustering, nmi
from terrain.models import AudioVisualVAE

CANDIDATES = {
    "ours (paper)": {},
    "median": {"scale": "median"},
    "anchor30": {"anchor_frames": 30},
    "median+anchor30": {"scale": "median", "anchor_frames": 30},
    "median+anchor30+2k": {"scale": "median", "anchor_frames": 30, "n_sequence_components": "2k"},
    "median+smooth15": {"scale": "median", "min_sequence_frames": 15},
    "median+smooth15+anchor30": {"scale": "median", "min_sequence_frames": 15, "anchor_frames": 30},
    "median+smooth15+anchor30+2k": {"scale": "median", "min_sequence_frames": 15, "anchor_frames": 30,
                                    "n_sequence_components": "2k"},
    "no_switch+median+anchor30": {"switching": False, "scale": "median", "anchor_frames": 30},
    "median+complete": {"scale": "median", "linkage": "complete"},
    "median+anchor30+complete": {"scale": "median", "anchor_frames": 30, "linkage": "complete"},
}


def main(roots: list[str]) -> None:
    scores: dict[str, list[float]] = {name: [] for name in CANDIDATES}
    for root in roots:
        for ckpt in sorted(Path(root).rglob("checkpoints/representation.ckpt")):
            run = ckpt.parent.parent
            cfg = OmegaConf.create(json.loads((run / "metrics.json").read_text())["config"])  # resolved at run time
            dm = instantiate(cfg.data, progress=False)
            dm.setup()
            model = AudioVisualVAE.load_from_checkpoint(ckpt, weights_only=True)
            features = encode_split(model, dm, "train")
            k = dm.num_classes
            row = []
            for name, params in CANDIDATES.items():
                params = dict(params)
                if params.get("n_sequence_components") == "2k":
                    params["n_sequence_components"] = 2 * k
                labels = FeatureSwitchingClustering(k, random_state=int(cfg.seed), **params).fit_predict(features)
                scores[name].append(nmi(dm.labels("train"), labels))
                row.append(f"{scores[name][-1]:.1f}")
            print(f"{dm.scene.name} seed {cfg.seed}: " + ", ".join(f"{n} {v}" for n, v in zip(CANDIDATES, row)),
                  flush=True)
    print("\n| variant | mean NMI | runs |\n|---|---|---|")
    for name, values in scores.items():
        print(f"| {name} | {statistics.fmean(values):.1f} | {len(values)} |")


if __name__ == "__main__":
    main(sys.argv[1:])
