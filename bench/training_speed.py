"""Training-step throughput (images/s) of the representation and the classifier, by numeric format.

    .venv/bin/python bench/training_speed.py [--repeats 3] [--steps 6] [--batch 64]

The modules are the ones `experiment=ours` builds (composed from conf/, so the figures follow the configs); one
step = forward, the loss, backward and the optimiser step on a random batch of 128x128 crops (+ 26 MFCCs), as
Lightning runs it. Formats, timed alternately in one process, median over --repeats of the per-step median:

* float32, the tensors' default layout (the pipeline before channels_last);
* float32, channels_last;
* bf16 autocast + channels_last (what ``stages.classifier.precision=auto`` picks on bf16 hardware).

The representation is timed in float32 and under bf16 autocast; the pipeline trains it in float32
(``stages.representation.precision: null``: its pseudo labels, and every result, stay as measured).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

import torch
import torch.nn.functional as F
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate

CONF = str(Path(__file__).resolve().parents[1] / "conf")


def step_rate(step, batch_size: int, steps: int) -> float:
    times = []
    for _ in range(steps):
        t = time.perf_counter()
        step()
        times.append(time.perf_counter() - t)
    return batch_size / statistics.median(times[1:])  # the first step allocates


def classifier_step(cfg, backbone: str, channels_last: bool, bf16: bool, batch: int):
    model = instantiate(cfg.model.classifier, _convert_="all", backbone=backbone, num_classes=4)
    net = model.net if channels_last else model.net.to(memory_format=torch.contiguous_format)
    opt = model.configure_optimizers()
    x = torch.randn(batch, 3, 128, 128)
    x = x.contiguous(memory_format=torch.channels_last) if channels_last else x
    y = torch.randint(0, 4, (batch,))

    def step():
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            loss = F.cross_entropy(net(x), y)
        opt.zero_grad()
        loss.backward()
        opt.step()
    return step


def representation_step(cfg, bf16: bool, batch: int):
    model = instantiate(cfg.model.representation, _convert_="all")
    opt = model.configure_optimizers()
    data = {"mfcc": torch.randn(batch, 26), "image": torch.randn(batch, 3, 128, 128), "index": torch.arange(batch)}

    def step():
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            loss = model.losses(data)["loss"]
        opt.zero_grad()
        loss.backward()
        opt.step()
    return step


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--steps", type=int, default=6)
    ap.add_argument("--batch", type=int, default=64)
    args = ap.parse_args()
    torch.manual_seed(0)
    with initialize_config_dir(CONF, version_base="1.3"):
        cfg = compose("train", overrides=["experiment=ours"])
    formats = {"float32": (False, False), "float32 channels_last": (True, False), "bf16 + channels_last": (True, True)}
    cases = {}
    for backbone in ("resnet50", "resnet18"):
        for name, (cl, bf16) in formats.items():
            cases[(f"classifier {backbone}", name)] = classifier_step(cfg, backbone, cl, bf16, args.batch)
    cases[("representation (audio-visual VAE)", "float32")] = representation_step(cfg, False, args.batch)
    cases[("representation (audio-visual VAE)", "bf16 autocast")] = representation_step(cfg, True, args.batch)
    rates: dict = {key: [] for key in cases}
    for _ in range(args.repeats):
        for key, step in cases.items():  # alternated, so that a slow spell hits every format alike
            rates[key].append(step_rate(step, args.batch, args.steps))
    print(f"torch threads: {torch.get_num_threads()} ({os.cpu_count()} cores); batch {args.batch}; "
          f"median of {args.repeats} x median of {args.steps - 1} steps; bf16 autocast: CPU capability "
          f"{torch.backends.cpu.get_cpu_capability()}")
    print("| module | format | images/s | × float32 |")
    print("|---|---|---|---|")
    for (module, fmt), values in rates.items():
        base = statistics.median(rates[(module, "float32")])
        rate = statistics.median(values)
        print(f"| {module} | {fmt} | {rate:.1f} | {rate / base:.2f} |")


if __name__ == "__main__":
    main()
