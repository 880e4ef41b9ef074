"""`python -m terrain.report <run or multirun dir> [--out DIR]`: aggregate every metrics.json below a directory.

Tables (Markdown on stdout and in ``<out>/report.md``, CSV beside it), mean ± std over seeds:

* NMI per scene × method, with the mean over scenes ("total"), as the paper's Table I. A method is the run's
  ``experiment`` name; baselines scored on the same latents inside a run appear as ``<name>@<experiment>``.
* Test accuracy and per-class precision / recall / F1 per scene and method (Table III), where runs have them.

Runs that started but wrote no metrics.json (a ``.hydra`` folder without it) are listed as failed, not dropped.
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
from collections import defaultdict
from pathlib import Path

SCENE_ORDER = ["SH", "NSH", "WH", "GHC", "Garden", "Playground", "Parking"]


def collect(root: Path) -> tuple[list[dict], list[Path]]:
    runs, failed = [], []
    for hydra_dir in sorted(root.rglob(".hydra")):
        run = hydra_dir.parent
        path = run / "metrics.json"
        if path.is_file():
            runs.append(json.loads(path.read_text()))
        else:
            failed.append(run)
    if not runs and (root / "metrics.json").is_file():
        runs.append(json.loads((root / "metrics.json").read_text()))
    return runs, failed


def _fmt(values: list[float]) -> str:
    if not values:
        return "–"
    mean = statistics.fmean(values)
    return f"{mean:.1f} ± {statistics.stdev(values):.1f}" if len(values) > 1 else f"{mean:.1f}"


def nmi_table(runs: list[dict]) -> tuple[list[str], list[str], dict]:
    """values[method][scene] = list of NMI over seeds."""
    values: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    for r in runs:
        exp, scene, cluster = r["experiment"], r["scene"], r["cluster"]
        if "nmi" in cluster:
            values[exp][scene].append(cluster["nmi"])
        for key, v in cluster.items():
            if key.startswith("nmi_"):
                values[f"{key[4:]}@{exp}"][scene].append(v)
    scenes = sorted({s for m in values.values() for s in m},
                    key=lambda s: (SCENE_ORDER.index(s) if s in SCENE_ORDER else len(SCENE_ORDER), s))
    methods = sorted(values, key=lambda m: ("@" in m, m))
    return methods, scenes, values


def render(runs: list[dict], failed: list[Path]) -> tuple[str, dict[str, list[list[str]]]]:
    methods, scenes, values = nmi_table(runs)
    seeds = sorted({r["seed"] for r in runs})
    lines = [f"{len(runs)} runs, seeds {seeds}; NMI x 100, mean ± std over seeds.", "",
             "## NMI of the pseudo labels (train split)", ""]
    header = ["method", *scenes, "total"]
    table = [header]
    for m in methods:
        row = [m] + [_fmt(values[m].get(s, [])) for s in scenes]
        means = [statistics.fmean(values[m][s]) for s in scenes if values[m].get(s)]
        row.append(f"{statistics.fmean(means):.1f}" if len(means) == len(scenes) else "–")  # mean of scene means
        table.append(row)
    lines += _markdown(table)
    tables = {"nmi": table}
    test_runs = [r for r in runs if "accuracy" in r.get("test", {})]
    if test_runs:
        lines += ["", "## Camera-only classifier on the test split", ""]
        acc: dict[tuple[str, str], list[float]] = defaultdict(list)
        per_class: dict[tuple[str, str, str], dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
        for r in test_runs:
            acc[(r["experiment"], r["scene"])].append(r["test"]["accuracy"])
            for cls, s in r["test"]["per_class"].items():
                for k in ("precision", "recall", "f1"):
                    per_class[(r["experiment"], r["scene"], cls)][k].append(s[k])
        t3 = [["method", "scene", "class", "precision", "recall", "F1", "accuracy"]]
        for (exp, scene, cls), s in sorted(per_class.items(), key=lambda kv: (kv[0][0], scenes.index(kv[0][1]))):
            t3.append([exp, scene, cls, _fmt(s["precision"]), _fmt(s["recall"]), _fmt(s["f1"]),
                       _fmt(acc[(exp, scene)])])
        lines += _markdown(t3)
        tables["test"] = t3
    if failed:
        lines += ["", "## Failed runs (no metrics.json)", ""] + [f"- `{p}`" for p in failed]
    return "\n".join(lines) + "\n", tables


def _markdown(table: list[list[str]]) -> list[str]:
    return ["| " + " | ".join(table[0]) + " |", "|" + "---|" * len(table[0])] + [
        "| " + " | ".join(row) + " |" for row in table[1:]]


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("root", type=Path, help="a run or multirun directory (searched recursively)")
    ap.add_argument("--out", type=Path, default=None, help="where report.md and *.csv go (default: root)")
    args = ap.parse_args(argv)
    if not args.root.is_dir():
        raise SystemExit(f"{args.root}: not a directory")
    runs, failed = collect(args.root)
    if not runs:
        raise SystemExit(f"{args.root}: no metrics.json found" + (f" ({len(failed)} failed runs)" if failed else ""))
    text, tables = render(runs, failed)
    out = args.out or args.root
    out.mkdir(parents=True, exist_ok=True)
    (out / "report.md").write_text(text)
    for name, table in tables.items():
        with (out / f"{name}.csv").open("w", newline="") as f:
            csv.writer(f).writerows(table)
    print(text)


if __name__ == "__main__":
    main()
