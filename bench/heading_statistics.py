"""How a terrain's image statistics change with the platform's heading: the same look at two headings, as seen and
with one turned by a quarter.

    .venv/bin/python bench/heading_statistics.py <run or multirun dir> [...]

For every synthetic run below the given directories (as bench/select_variant.py reads them) and every pair of
route segments of one class and one look at two headings, prints the mean speed of each and, per column of
terrain.models.components.image_statistics (mean, standard deviation, vertical and horizontal neighbour
differences; R, G, B each), the difference of the two segments' means in standard deviations over the split's
frames: as seen, and with the second segment's frames turned by 90 degrees (torch.rot90) before the statistics.
A turn swaps the two difference directions; if the statistics of a look depended on the heading through the
texture's orientation alone, the turned differences would be near 0. What is left is what the heading changes
beyond orientation (motion blur lies along the direction of travel whatever the heading). A development tool for
issue 8: the route only names the segments.
"""

from __future__ import annotations

import argparse

import torch

from terrain.inference import map_batches
from terrain.models import AudioVisualVAE
from terrain.models.components import image_statistics
from terrain.synthetic.library import CLASS_LIBRARY

from finished_runs import synthetic_runs  # bench/

COLUMNS = [f"{stat} {c}" for stat in ("mean", "sd", "vertical", "horizontal") for c in "RGB"]


def turned_statistics(images: torch.Tensor) -> dict[str, torch.Tensor]:
    """The statistics of a batch as seen and with every image turned by a quarter."""
    return {"seen": image_statistics(images), "turned": image_statistics(torch.rot90(images, 1, dims=(2, 3)))}


def heading_pairs(route) -> list[tuple[int, int]]:
    """The (i, j), i < j, of route segments of one class and one look at two headings."""
    segments = route.segments
    return [(i, j) for i in range(len(segments)) for j in range(i + 1, len(segments))
            if segments[i].cls == segments[j].cls and segments[i].look == segments[j].look
            and segments[i].heading_deg != segments[j].heading_deg]


def main(roots: list[str]) -> None:
    print("columns: " + ", ".join(COLUMNS))
    for run, route in synthetic_runs(roots):
        dm = run.datamodule
        pairs = heading_pairs(route)
        if not pairs:
            continue
        model = AudioVisualVAE.load_from_checkpoint(run.checkpoint, weights_only=True)
        stats = map_batches(model, dm.frames_dataloader("train"), lambda batch: turned_statistics(batch["image"]))
        mean, sd = stats["seen"].mean(0), stats["seen"].std(0)
        segment = route.frame_camera_segment
        for i, j in pairs:
            a, b = route.segments[i], route.segments[j]
            name = dm.classes[a.cls]
            seen = (stats["seen"][segment == i].mean(0) - mean) / sd
            other = {key: (stats[key][segment == j].mean(0) - mean) / sd for key in ("seen", "turned")}
            print(f"{run.label}: {name}, {CLASS_LIBRARY[name].looks[a.look].name}, segments {i} ({a.heading_deg:.0f} "
                  f"deg, {route.frame_speed[segment == i].mean():.2f} m/s) and {j} ({b.heading_deg:.0f} deg, "
                  f"{route.frame_speed[segment == j].mean():.2f} m/s)")
            for key, values in other.items():
                print(f"    {key:6s} " + " ".join(f"{v:6.2f}" for v in seen - values))


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("roots", nargs="+")
    main(ap.parse_args().roots)
