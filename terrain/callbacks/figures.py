"""Matplotlib figures for TensorBoard: label timelines (the paper's qualitative figure) and confusion matrices."""

from __future__ import annotations

from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def timeline_figure(rows: dict[str, np.ndarray], fps: float, title: str = "") -> plt.Figure:
    """One coloured band per labelling (ground truth, pseudo labels, audio-only sequences) over time."""
    fig, axes = plt.subplots(len(rows), 1, figsize=(12, 0.7 * len(rows) + 0.8), sharex=True, squeeze=False)
    for ax, (name, labels) in zip(axes[:, 0], rows.items()):
        labels = np.asarray(labels)
        ax.imshow(labels[None, :], aspect="auto", cmap="tab20", interpolation="nearest", vmin=0, vmax=19,
                  extent=(0, len(labels) / fps, 0, 1))
        ax.set_yticks([])
        ax.set_ylabel(name, rotation=0, ha="right", va="center", fontsize=9)
    axes[-1, 0].set_xlabel("time (s)")
    if title:
        axes[0, 0].set_title(title, fontsize=10)
    fig.tight_layout()
    return fig


def confusion_figure(confusion: Sequence[Sequence[int]], classes: Sequence[str], title: str = "") -> plt.Figure:
    cm = np.asarray(confusion, dtype=np.float64)
    norm = cm / np.maximum(cm.sum(axis=1, keepdims=True), 1)
    fig, ax = plt.subplots(figsize=(1.2 * len(classes) + 2, 1.0 * len(classes) + 1.5))
    ax.imshow(norm, cmap="Blues", vmin=0, vmax=1)
    ax.set_xticks(range(len(classes)), classes, rotation=30, ha="right")
    ax.set_yticks(range(len(classes)), classes)
    ax.set_xlabel("predicted")
    ax.set_ylabel("ground truth")
    for i in range(len(classes)):
        for j in range(len(classes)):
            ax.text(j, i, int(cm[i, j]), ha="center", va="center", color="white" if norm[i, j] > 0.5 else "black")
    if title:
        ax.set_title(title)
    fig.tight_layout()
    return fig
