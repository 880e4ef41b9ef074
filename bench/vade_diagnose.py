"""Why a VaDE run found fewer clusters than asked: its mixture against the spread of its encoded frames.

    .venv/bin/python bench/vade_diagnose.py <run or multirun dir> [...]

For every VaDE run below the directories (checkpoints/representation.ckpt + metrics.json), encodes the train split
and prints one Markdown row: the clusters asked for and found (distinct argmax q(c|x) at the posterior means),
the mixture weights π, the mean standard deviation of the posterior means over frames (how far the encoder
spreads the data), the mean posterior standard deviation (the noise of a sampled z) and the mean component
standard deviation σ_c. A mixture whose components are no wider than the sampling noise, over data that the
encoder barely spreads, has fitted the noise of the sampled z, and every posterior mean falls into one component.
For comparison, runs of the plain VAEs (``ours`` and the EM/K-means experiments) get a row per modality with the
two spreads of their own encoder (no mixture).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import torch
from hydra.utils import get_class, instantiate
from omegaconf import OmegaConf

from terrain.models import VaDE
from terrain.models.representation import MODALITY_KEYS


def _load(run: Path):
    metrics = json.loads((run / "metrics.json").read_text())
    cfg = OmegaConf.create(metrics["config"])  # resolved at run time
    dm = instantiate(cfg.data, progress=False)
    dm.setup()
    model = get_class(cfg.model.representation._target_).load_from_checkpoint(
        run / "checkpoints" / "representation.ckpt", weights_only=True, map_location="cpu").eval()
    return metrics, dm, model


def _spreads(dm, encoder) -> tuple[float, float]:
    """Encode the train split with ``encoder(batch) -> (mu, logvar)``: the mean over dimensions of the std of the
    posterior means over frames, and the mean posterior std."""
    mus, stds = [], []
    for batch in dm.frames_dataloader("train"):
        mu, logvar = encoder(batch)
        mus.append(mu.numpy())
        stds.append(torch.exp(0.5 * logvar).numpy())
    return float(np.concatenate(mus).std(0).mean()), float(np.concatenate(stds).mean())


@torch.no_grad()
def diagnose(run: Path) -> list[dict]:
    """One record per run of a VaDE, one per modality of a plain VAE run (mixture fields None)."""
    metrics, dm, model = _load(run)
    base = {"experiment": metrics["experiment"], "scene": metrics["scene"], "seed": metrics["seed"],
            "nmi": metrics["cluster"]["nmi"]}
    if isinstance(model, VaDE):
        spread, sigma = _spreads(dm, model._encode)
        found = [model.encode(batch)["vade_posterior"].argmax(1).numpy() for batch in dm.frames_dataloader("train")]
        pi = torch.softmax(model.log_pi, 0).numpy()
        return [{**base, "asked": len(pi), "found": len(np.unique(np.concatenate(found))), "pi": pi,
                 "spread": spread, "sigma": sigma, "sigma_c": torch.exp(0.5 * model.logvar_c).mean().item()}]
    records = []
    for modality, net in model.nets.items():
        spread, sigma = _spreads(dm, lambda batch, net=net, key=MODALITY_KEYS[modality]: net.encoder(batch[key]))
        records.append({**base, "experiment": f"{metrics['experiment']} ({modality} VAE)", "asked": None,
                        "found": None, "pi": None, "spread": spread, "sigma": sigma, "sigma_c": None})
    return records


def row(r: dict) -> str:
    mixture = r["asked"] is not None
    return (f"| {r['experiment']} | {r['scene']} | {r['seed']} | "
            + (f"{r['asked']} / {r['found']} | {' '.join(f'{p:.2f}' for p in r['pi'])} | " if mixture else "– | – | ")
            + f"{r['spread']:.2f} | {r['sigma']:.2f} | " + (f"{r['sigma_c']:.2f}" if mixture else "–")
            + f" | {r['nmi']:.1f} |")


def summary(records: list[dict]) -> str:
    """Per experiment: runs, runs that found fewer clusters than asked, mean spread of μ and posterior σ."""
    groups: dict[str, list[dict]] = {}
    for r in records:
        groups.setdefault(r["experiment"], []).append(r)
    lines = ["| experiment | runs | fewer clusters than asked | mean spread of μ | mean posterior σ |",
             "|---|---|---|---|---|"]
    for name, rs in groups.items():
        fewer = sum(r["found"] < r["asked"] for r in rs) if rs[0]["asked"] is not None else "–"
        lines.append(f"| {name} | {len(rs)} | {fewer} | {np.mean([r['spread'] for r in rs]):.2f} | "
                     f"{np.mean([r['sigma'] for r in rs]):.2f} |")
    return "\n".join(lines)


def main(roots: list[str]) -> None:
    records: list[dict] = []
    print("| experiment | scene | seed | clusters asked / found | π | spread of μ | posterior σ | σ_c | NMI |")
    print("|---|---|---|---|---|---|---|---|---|")
    for root in roots:
        for ckpt in sorted(Path(root).rglob("checkpoints/representation.ckpt"),
                           key=lambda p: (len(str(p)), str(p))):
            for r in diagnose(ckpt.parent.parent):
                print(row(r), flush=True)
                records.append(r)
    print("\n" + summary(records))


if __name__ == "__main__":
    main(sys.argv[1:])
