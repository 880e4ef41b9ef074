"""`python -m terrain.report DIR [DIR ...] [--out DIR]`: aggregate every metrics.json below one or more directories.

Tables (Markdown on stdout and in ``<out>/report.md``, CSV beside it), mean ± std over seeds:

* NMI per scene × method, with the mean over scenes ("total"), as the paper's Table I. A method is the run's
  ``experiment`` name; baselines scored on the same latents inside a run appear as ``<name>@<experiment>``.
* Feature × clustering (Table II): totals of audio / visual / audio-visual × K-means / EM / VaDE, beside the
  paper's numbers.
* Test accuracy and macro F1 per scene × method, and per-class precision / recall / F1 per scene and method
  (Table III), where runs have them.
* Each run's own diagnostics per scene (sequence and lag ceilings, a consensus's members, which modality decided,
  the lag), where the runs log them: whether the sequences, the merge or the lag lost.
* ``nmi.png``: a bar chart of the total NMI per method; ``runs.csv``: one row per run (NMI, baselines, test scores).

Runs that started but did not finish (run.json not ``done``: failed, killed or still running) are listed as not
finished, not dropped.
Several directories (sweeps run apart, e.g. the ``ours`` runs and the VaDE runs) make one report; a run of the same
experiment, scene and seed found twice is an error, since it would count twice in the mean.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from collections import defaultdict
from pathlib import Path

from terrain.io import atomic_path, atomic_write_csv, atomic_write_text
from terrain.runs import RUN_FILE, read_run

SCENE_ORDER = ["SH", "NSH", "WH", "GHC", "Garden", "Playground", "Parking"]
# The paper's totals (Kurobe et al.), NMI x 100: Table II (feature x clustering ablation) for every row, and
# Table I where it lists the method. The two tables disagree on audio-visual VaDE (50.6 in I, 45.2 in II).
PAPER_TABLE_II = {"ours": 81.0, "ours_no_switch": 50.6, "audio_em": 68.5, "visual_em": 24.6,
                  "audio_visual_em": 36.1, "audio_kmeans": 63.7, "visual_kmeans": 22.1, "audio_visual_kmeans": 33.3,
                  "audio_vade": 56.9, "visual_vade": 21.7, "audio_visual_vade": 45.2}
PAPER_TABLE_I = {**PAPER_TABLE_II, "audio_visual_vade": 50.6}
FEATURES = {"audio": "audio", "visual": "visual", "audio_visual": "audio-visual"}
CLUSTERINGS = {"kmeans": "K-means", "em": "EM", "vade": "VaDE"}
# What each run logs about where its own clustering loses (terrain.callbacks.pseudo_labels), in the order a reader
# asks: are the sequences pure, does the merge get pure sequences right, could an audio-led labelling reach the
# camera's labels, did every fit or the vote fail, which modality decided, was the lag right.
# Each is (label, scale): the scale shows a share logged as 0..1 in percent, as the scores are.
DIAGNOSTICS = {
    "sequence_ceiling_nmi": ("sequence ceiling (each sequence named by its majority terrain)", 1.0),
    "true_run_merge_nmi": ("true-run merge (the merge given the true terrain runs as its sequences)", 1.0),
    "lag_ceiling_nmi": ("lag ceiling (the floor under the wheel, scored against the camera's labels)", 1.0),
    "member_nmi_min": ("consensus members' NMI, lowest", 1.0),
    "member_nmi_mean": ("consensus members' NMI, mean", 1.0),
    "member_nmi_max": ("consensus members' NMI, highest", 1.0),
    "consensus_agreement": ("agreement between two members (NMI)", 1.0),
    "switch_visual_share": ("share of sequence pairs vision decides in eq. 3 (%)", 100.0),
    "lag_frames": ("camera-wheel lag applied (frames)", 1.0),
    "lag_at_search_bound": ("lag estimate refused at the search bound, lag 0 applied (% of runs)", 100.0),
    "audio_fallback": ("audio side replaced by audio_fallback_keys (% of runs)", 100.0),
    "true_lag_frames": ("true camera-wheel lag (frames)", 1.0),
    "mapped_accuracy": ("pseudo labels named by the Hungarian map, right (%)", 1.0),
}


def collect(root: Path) -> tuple[list[tuple[Path, dict]], list[Path]]:
    """(run directory, metrics) of every finished run below ``root``, and the runs that did not finish.

    Finished means run.json says ``done``: a metrics.json beside a failed or still running record was left by an
    earlier attempt in a reused directory and is not this run's result. Runs of a terrain before run.json existed
    (metrics.json, no run.json; those versions wrote metrics.json only on success) count, with a warning.
    """
    runs, failed, legacy = [], [], []
    dirs = [h.parent for h in sorted(root.rglob(".hydra"))] or ([root] if (root / "metrics.json").is_file() else [])
    for run in dirs:
        record = read_run(run)
        path = run / "metrics.json"
        if path.is_file() and (record is None and not (run / RUN_FILE).exists()):
            legacy.append(run)
        if path.is_file() and (run in legacy or (record or {}).get("status") == "done"):
            runs.append((run, json.loads(path.read_text())))
        else:
            failed.append(run)
    if legacy:
        print(f"warning: {len(legacy)} run(s) below {root} have no {RUN_FILE} (written before it existed); "
              "counted on their metrics.json", file=sys.stderr)
    return runs, failed


def check_unique(runs: list[tuple[Path, dict]]) -> None:
    seen: dict[tuple, Path] = {}
    for run, r in runs:
        key = (r["experiment"], r["scene"], r["seed"])
        if key in seen:
            raise SystemExit(f"{run}: experiment={key[0]} scene={key[1]} seed={key[2]} is also in {seen[key]}; "
                             "report those directories separately")
        seen[key] = run


def _fmt(values: list[float]) -> str:
    if not values:
        return "–"
    mean = statistics.fmean(values)
    return f"{mean:.1f} ± {statistics.stdev(values):.1f}" if len(values) > 1 else f"{mean:.1f}"


def _mean_of_scene_means(by_scene: dict[str, list[float]], scenes: list[str]) -> float | None:
    """The total of a row: the mean over ``scenes`` of each scene's mean over seeds; None unless every scene
    has a value (a total over fewer scenes would not compare with the others), and None for no scenes."""
    means = [statistics.fmean(by_scene[s]) for s in scenes if by_scene.get(s)]
    return statistics.fmean(means) if means and len(means) == len(scenes) else None


def nmi_table(runs: list[dict]) -> tuple[list[str], list[str], dict]:
    """values[method][scene] = list of NMI over seeds."""
    values: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    for r in runs:
        exp, scene, cluster = r["experiment"], r["scene"], r["cluster"]
        if "nmi" in cluster:
            values[exp][scene].append(cluster["nmi"])
        for key, v in cluster.items():
            # a baseline that is the run's own clustering (audio_em@audio_em) repeats the bare row: left out
            if key.startswith("nmi_") and not (key[4:] == exp and v == cluster.get("nmi")):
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
        if (total := _mean_of_scene_means(values[m], scenes)) is not None:
            totals[m] = total
        row.append(f"{totals[m]:.1f}" if m in totals else "–")
        paper = PAPER_TABLE_I.get(m.split("@")[0])
        row.append(f"{paper:.1f}" if paper is not None else "")
        table.append(row)
    lines += _markdown(table)
    lines += ["", "`name@experiment`: the baseline fitted on the latents of that experiment's run "
              "(same representation, same seed); a bare name is its own experiment. `paper total`: the paper's Table I "
              "where it lists the method, else its Table II (they differ for audio-visual VaDE: 50.6 and 45.2).", ""]
    lines += ["## Feature × clustering (total NMI; paper in parentheses)", ""]
    t2 = [["clustering", *FEATURES.values()]]
    for ck, cname in CLUSTERINGS.items():
        row = [cname]
        for fk in FEATURES:
            name = f"{fk}_{ck}"
            got = totals.get(name, totals.get(f"{name}@ours"))
            mark = "" if name in totals else "*" if got is not None else ""
            row.append(f"{got:.1f}{mark} ({PAPER_TABLE_II[name]:.1f})" if got is not None else f"– ({PAPER_TABLE_II[name]:.1f})")
        t2.append(row)
    for name, label in (("ours_no_switch", "ours w/o switching"), ("ours", "ours")):
        got = totals.get(name, totals.get(f"{name}@ours"))
        mark = "" if name in totals else "*" if got is not None else ""
        t2.append([label, (f"{got:.1f}{mark}" if got is not None else "–") + f" ({PAPER_TABLE_II[name]:.1f})", "", ""])
    lines += _markdown(t2) + ["", "\\* fitted on the latents of the `ours` runs (no run of its own)."]
    tables = {"nmi": table, "ablation": t2}
    diagnostics = _diagnostics_table(runs, scenes)
    if diagnostics:
        lines += ["", "## Where each run's own clustering loses (its logged diagnostics)", ""] + _markdown(diagnostics)
        tables["diagnostics"] = diagnostics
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
        for key, title in (("accuracy", "Test accuracy (%)"), ("macro_f1", "Test macro F1 (%)"),
                           ("accuracy_majority_map", "Test accuracy, each cluster named by its train-split majority "
                                                     "(%; a diagnostic, not the paper's one-to-one score)")):
            table = _per_scene_table(test_runs, scenes, key)
            if table:
                tables[f"test_{key}"] = table
                lines += [f"### {title}", ""] + _markdown(table) + [""]
        lines += ["### Per class", ""]
        t3 = [["method", "scene", "class", "precision", "recall", "F1", "accuracy"]]
        for (exp, scene, cls), s in sorted(per_class.items(), key=lambda kv: (kv[0][0], scenes.index(kv[0][1]))):
            t3.append([exp, scene, cls, _fmt(s["precision"]), _fmt(s["recall"]), _fmt(s["f1"]),
                       _fmt(acc[(exp, scene)])])
        lines += _markdown(t3)
        tables["test"] = t3
    if failed:
        lines += ["", "## Runs that did not finish (run.json not done)", ""] + [
            f"- `{p}`: {(read_run(p) or {}).get('status', 'no run.json')}" for p in failed]
    return "\n".join(lines) + "\n", tables


def _diagnostics_table(runs: list[dict], scenes: list[str]) -> list[list[str]]:
    """(experiment, diagnostic) x scene table of the runs' own DIAGNOSTICS (mean ± std over seeds); [] if none.
    Its columns are the scenes that have diagnostics (label-free ones exist where no NMI does), in ``scenes``'
    order first."""
    values: dict[tuple[str, str], dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    for r in runs:
        for key, (_, scale) in DIAGNOSTICS.items():
            if key in r["cluster"]:
                values[(r["experiment"], key)][r["scene"]].append(scale * float(r["cluster"][key]))
    found = {s for row in values.values() for s in row}
    scenes = [s for s in scenes if s in found] + sorted(found - set(scenes))
    table = [["experiment", "diagnostic", *scenes, "mean"]]
    for exp in sorted({e for e, _ in values}):
        for key, (label, _) in DIAGNOSTICS.items():
            if (exp, key) in values:
                row, total = values[(exp, key)], _mean_of_scene_means(values[(exp, key)], scenes)
                table.append([exp, label, *[_fmt(row.get(s, [])) for s in scenes],
                              "–" if total is None else f"{total:.1f}"])
    return table if len(table) > 1 else []


def _per_scene_table(runs: list[dict], scenes: list[str], key: str) -> list[list[str]]:
    """method × scene table of one test metric (mean ± std over seeds) with the mean over scenes; [] if none."""
    values: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    for r in runs:
        if key in r["test"]:
            values[r["experiment"]][r["scene"]].append(r["test"][key])
    if not values:
        return []
    cols = [s for s in scenes if any(s in v for v in values.values())]
    table = [["method", *cols, "mean"]]
    for m in sorted(values):
        total = _mean_of_scene_means(values[m], cols)
        table.append([m, *[_fmt(values[m].get(s, [])) for s in cols], "–" if total is None else f"{total:.1f}"])
    return table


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
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120)
    plt.close(fig)


def _markdown(table: list[list[str]]) -> list[str]:
    return ["| " + " | ".join(table[0]) + " |", "|" + "---|" * len(table[0])] + [
        "| " + " | ".join(row) + " |" for row in table[1:]]


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("roots", type=Path, nargs="+", help="run or multirun directories (searched recursively)")
    ap.add_argument("--out", type=Path, default=None,
                    help="where report.md, *.csv and nmi.png go (default: the directory, if only one is given)")
    args = ap.parse_args(argv)
    if args.out is None and len(args.roots) > 1:
        raise SystemExit("several directories given: say where the report goes with --out")
    runs, failed = [], []
    for root in args.roots:
        if not root.is_dir():
            raise SystemExit(f"{root}: not a directory")
        found, dead = collect(root)
        if not found:
            raise SystemExit(f"{root}: no finished run found" + (f" ({len(dead)} that did not finish)" if dead else " (no metrics.json)"))
        runs += found
        failed += dead
    check_unique(runs)
    out = args.out or args.roots[0]
    out.mkdir(parents=True, exist_ok=True)
    text, tables = render([r for _, r in runs], failed, out / "nmi.png")
    atomic_write_text(out / "report.md", text)
    for name, table in tables.items():
        atomic_write_csv(out / f"{name}.csv", table)
    atomic_write_csv(out / "runs.csv", _runs_rows(runs))
    print(text)


def _num(value: float | None) -> str:
    return "" if value is None else f"{value:.2f}"


def _runs_rows(runs: list[tuple[Path, dict]]) -> list[list]:
    """One row per run (the header first): what it was, its NMI and each same-latent baseline's, its test scores,
    where it lies."""
    baselines = sorted({k[4:] for _, r in runs for k in r["cluster"] if k.startswith("nmi_")})
    rows = [["experiment", "scene", "seed", "nmi", "n_sequences", *(f"nmi_{b}" for b in baselines),
             "test_accuracy", "test_macro_f1", "test_accuracy_majority_map", "run"]]
    for run, r in sorted(runs, key=lambda x: (x[1]["experiment"], x[1]["scene"], x[1]["seed"])):
        c, t = r["cluster"], r.get("test", {})
        rows.append([r["experiment"], r["scene"], r["seed"], _num(c.get("nmi")),
                     "" if c.get("n_sequences") is None else int(c["n_sequences"]),
                     *(_num(c.get(f"nmi_{b}")) for b in baselines), _num(t.get("accuracy")),
                     _num(t.get("macro_f1")), _num(t.get("accuracy_majority_map")), run])
    return rows


if __name__ == "__main__":
    main()
