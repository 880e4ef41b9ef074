"""Pool bench/select_variant.py outputs of disjoint run sets: each candidate's mean NMI over all their runs, and
one candidate's per-run difference from another (the paired comparison a selection rule reads).

    .venv/bin/python bench/pool_select.py OUTPUT.md [OUTPUT.md ...] [--paired CANDIDATE REFERENCE] [--by-scene]

Each OUTPUT.md is the stdout of one select_variant.py command; its per-run lines ("<scene> seed <n>: <name>
<nmi> (ceiling ...); ...") are read, so the means are of the runs' values, not of the rounded table means. A
candidate missing from some file is left out (the pooled table needs every run). ``--by-scene``: each
candidate's mean per scene over the pooled runs, the total as the mean of the scene means (as select_variant's
per-scene table), and each scene's best candidate.
"""

from __future__ import annotations

import argparse
import re
import statistics
from pathlib import Path

RUN_LINE = re.compile(r"^(\S+) seed (\d+): (.*)$")
ENTRY = re.compile(r"^(.*?) (-?[\d.]+) \(ceiling")


def per_run(path: Path, scenes: list[str] | None = None) -> dict[str, list[float]]:
    """Candidate -> its NMI on each run of the file, in the file's run order (``scenes``, where given, gets each
    run's scene appended)."""
    scores: dict[str, list[float]] = {}
    runs = 0
    for line in path.read_text().splitlines():
        match = RUN_LINE.match(line.strip())
        if not match:
            continue
        runs += 1
        if scenes is not None:
            scenes.append(match.group(1))
        for entry in match.group(3).split("; "):
            found = ENTRY.match(entry)
            if found is None:
                raise SystemExit(f"{path}: cannot read the entry {entry[:80]!r} of a per-run line")
            scores.setdefault(found.group(1), []).append(float(found.group(2)))
    if not runs:
        raise SystemExit(f"{path}: no per-run lines ('<scene> seed <n>: ...'): not a select_variant.py output")
    return scores


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("outputs", nargs="+", type=Path)
    ap.add_argument("--paired", nargs=2, metavar=("CANDIDATE", "REFERENCE"))
    ap.add_argument("--by-scene", action="store_true", help="per-scene means and each scene's best candidate")
    args = ap.parse_args()
    scenes: list[str] = []  # each pooled run's scene, in the pooled order
    files = [per_run(p, scenes) for p in args.outputs]
    common = [name for name in files[0] if all(name in f for f in files[1:])]
    print("| variant | " + " | ".join(f"{p.name} ({len(next(iter(f.values())))} runs)" for p, f in
                                       zip(args.outputs, files)) + " | pooled mean | pooled min | runs |")
    print("|---|" + "---|" * (len(files) + 3))
    pooled = {name: [v for f in files for v in f[name]] for name in common}
    for name in sorted(common, key=lambda n: -statistics.fmean(pooled[n])):
        print(f"| {name} | " + " | ".join(f"{statistics.fmean(f[name]):.1f}" for f in files)
              + f" | {statistics.fmean(pooled[name]):.1f} | {min(pooled[name]):.1f} | {len(pooled[name])} |")
    if args.by_scene:
        scene_table(pooled, scenes)
    if args.paired:
        candidate, reference = args.paired
        missing = [n for n in args.paired if n not in pooled]
        if missing:
            raise SystemExit(f"--paired: {missing} not in every output; candidates: {common}")
        print(f"\n{candidate} minus {reference}, per run:")
        for path, f in zip(args.outputs + [Path("pooled")], files + [pooled]):
            diff = [a - b for a, b in zip(f[candidate], f[reference])]
            sd = statistics.stdev(diff) if len(diff) > 1 else float("nan")
            print(f"- {path.name}: mean {statistics.fmean(diff):+.1f}, sd {sd:.1f}, standard error "
                  f"{sd / len(diff) ** 0.5:.1f}; higher on {sum(d > 0 for d in diff)}, lower on "
                  f"{sum(d < 0 for d in diff)}, equal on {sum(d == 0 for d in diff)} of {len(diff)} runs")
        # what a development rule also reads: runs changed by 2 or more, and each scene's mean difference
        diff = [a - b for a, b in zip(pooled[candidate], pooled[reference])]
        print(f"- pooled, by 2 or more: higher on {sum(d >= 2 for d in diff)}, lower on {sum(d <= -2 for d in diff)}")
        by_scene: dict[str, list[float]] = {}
        for scene, d in zip(scenes, diff):
            by_scene.setdefault(scene, []).append(d)
        print("- pooled, mean difference per scene: "
              + ", ".join(f"{scene} {statistics.fmean(d):+.2f}" for scene, d in by_scene.items()))


def scene_table(pooled: dict[str, list[float]], scenes: list[str]) -> None:
    """Each candidate's mean per scene over its runs and their mean (the total), best total first; then each
    scene's best candidate."""
    order = list(dict.fromkeys(scenes))
    means = {name: [statistics.fmean(v for s, v in zip(scenes, values) if s == scene) for scene in order]
             for name, values in pooled.items()}
    print("\n| variant | " + " | ".join(order) + " | total |")
    print("|---|" + "---|" * (len(order) + 1))
    for name in sorted(means, key=lambda n: -statistics.fmean(means[n])):
        print(f"| {name} | " + " | ".join(f"{m:.1f}" for m in means[name]) + f" | {statistics.fmean(means[name]):.1f} |")
    print("\nBest per scene: " + "; ".join(
        f"{scene} {max(means, key=lambda n: means[n][i])} {max(m[i] for m in means.values()):.1f}"
        for i, scene in enumerate(order)))


if __name__ == "__main__":
    main()
