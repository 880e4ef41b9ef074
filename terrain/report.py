"""`python -m terrain.report <run or multirun dir> [--out DIR]`: aggregate every metrics.json below a directory.

Tables (Markdown on stdout and in ``<out>/report.md``, CSV beside it), mean ± std over seeds:

* NMI per scene × method, with the mean over scenes ("total"), as the paper's Table I. A method is the run's
  ``experiment`` name; baselines scored on the same latents inside a run appear as ``<name>@<experiment>``.
* Feature × clustering (Table II): totals of audio / visual / audio-visual × K-means / EM / VaDE, beside the
  paper's numbers.
* Test accuracy and per-class precision / recall / F1 per scene and method (Table III), where runs have them.
* ``nmi.png``: a bar chart of the total NMI per method.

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
# The paper's totals (Kurobe et al., Tables I and II), NMI x 100.
PAPER_TOTAL = {"ours": 81.0, "ours_no_switch": 50.6, "audio_em": 68.5, "visual_em": 24.6, "audio_visual_em": 36.1,
               "audio_kmeans": 63.7, "visual_kmeans": 22.1, "audio_visual_kmeans": 33.3, "audio_vade": 56.9,
               "visual_vade": 21.7, "audio_visual_vade": 45.2}
FEATURES = {"audio": "audio", "visual": "visual", "audio_visual": "audio-visual"}
CLUSTERINGS = {"kmeans": "K-means", "em": "EM", "vade": "VaDE"}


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


def render(runs: list[dict], failed: list[Path], out_png: Path) -> tuple[str, dict[str, list[list[str]]]]:
    methods, scenes, values = nmi_table(runs)
    seeds = sorted({r["seed"] for r in runs})
    lines = [f"{len(runs)} runs, seeds {seeds}; NMI x 100, mean ± std over seeds.", "",
             "## NMI of the pseudo labels (train split)", ""]
    header = ["method", *scenes, "total", "paper total"]
    table = [header]
    totals: dict[str, float] = {}
    for m in methods:
        row = [m] + [_fmt(values[m].get(s, [])) for s in scenes]
        means = [statistics.fmean(values[m][s]) for s in scenes if values[m].get(s)]
        if len(means) == len(scenes):
            totals[m] = statistics.fmean(means)  # mean of scene means
        row.append(f"{totals[m]:.1f}" if m in totals else "–")
        paper = PAPER_TOTAL.get(m.split("@")[0])
        row.append(f"{paper:.1f}" if paper is not None else "")
        table.append(row)
    lines += _markdown(table)
    lines += ["", "`name@experiment`: the baseline fitted on the latents of that experiment's run "
              "(same representation, same seed); a bare name is its own experiment.", ""]
    lines += ["## Feature × clustering (total NMI; paper in parentheses)", ""]
    t2 = [["clustering", *FEATURES.values()]]
    for ck, cname in CLUSTERINGS.items():
        row = [cname]
        for fk in FEATURES:
            name = f"{fk}_{ck}"
            got = totals.get(name, totals.get(f"{name}@ours"))
            mark = "" if name in totals else "*" if got is not None else ""
            row.append(f"{got:.1f}{mark} ({PAPER_TOTAL[name]:.1f})" if got is not None else f"– ({PAPER_TOTAL[name]:.1f})")
        t2.append(row)
    for name, label in (("ours_no_switch", "ours w/o switching"), ("ours", "ours")):
        got = totals.get(name, totals.get(f"{name}@ours"))
        mark = "" if name in totals else "*" if got is not None else ""
        t2.append([label, (f"{got:.1f}{mark}" if got is not None else "–") + f" ({PAPER_TOTAL[name]:.1f})", "", ""])
    lines += _markdown(t2) + ["", "\\* fitted on the latents of the `ours` runs (no run of its own)."]
    tables = {"nmi": table, "ablation": t2}
    if totals:
        _bar_chart(totals, out_png)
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


def _bar_chart(totals: dict[str, float], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = sorted(totals, key=totals.get)
    fig, ax = plt.subplots(figsize=(7, 0.35 * len(names) + 1))
    ax.barh(names, [totals[n] for n in names], color=["tab:red" if n == "ours" else "tab:blue" for n in names])
    ax.set_xlabel("NMI x 100 (mean over scenes and seeds)")
    ax.set_xlim(0, 100)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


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
    out = args.out or args.root
    out.mkdir(parents=True, exist_ok=True)
    text, tables = render(runs, failed, out / "nmi.png")
    (out / "report.md").write_text(text)
    for name, table in tables.items():
        with (out / f"{name}.csv").open("w", newline="") as f:
            csv.writer(f).writerows(table)
    print(text)


if __name__ == "__main__":
    main()
