"""terrain.report turns a multirun directory into known tables."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from terrain.report import main


def write_run(root: Path, num: int, experiment: str, scene: str, seed: int, nmi: float, baselines: dict,
              accuracy: float | None = None) -> None:
    run = root / str(num)
    (run / ".hydra").mkdir(parents=True)
    metrics = {"experiment": experiment, "scene": scene, "seed": seed,
               "cluster": {"nmi": nmi, **{f"nmi_{k}": v for k, v in baselines.items()}}}
    if accuracy is not None:
        metrics["test"] = {"accuracy": accuracy, "macro_f1": accuracy - 10, "accuracy_majority_map": accuracy + 5,
                           "per_class": {
            "Tile": {"precision": 90.0, "recall": 80.0, "f1": 84.0, "support": 10}}}
    (run / "metrics.json").write_text(json.dumps(metrics))


def test_report_tables(tmp_path, capsys):
    root = tmp_path / "multirun"
    write_run(root, 0, "ours", "GHC", 0, 60.0, {"audio_em": 50.0}, accuracy=70.0)
    write_run(root, 1, "ours", "GHC", 1, 70.0, {"audio_em": 40.0}, accuracy=80.0)
    write_run(root, 2, "ours", "SH", 0, 90.0, {"audio_em": 80.0})
    (root / "3" / ".hydra").mkdir(parents=True)  # a run that died before writing metrics.json
    main([str(root)])
    text = (root / "report.md").read_text()
    assert capsys.readouterr().out.strip() == text.strip()
    assert "| method | SH | GHC | total | paper total |" in text
    assert "| ours | 90.0 | 65.0 ± 7.1 | 77.5 | 81.0 |" in text
    assert "| audio_em@ours | 80.0 | 45.0 ± 7.1 | 62.5 | 68.5 |" in text
    assert "| EM | 62.5* (68.5) | – (24.6) | – (36.1) |" in text
    assert "| ours | 77.5 (81.0) |  |  |" in text
    assert (root / "nmi.png").stat().st_size > 1000
    assert "| ours | GHC | Tile | 90.0 ± 0.0 | 80.0 ± 0.0 | 84.0 ± 0.0 | 75.0 ± 7.1 |" in text
    assert "| method | GHC | mean |" in text and "| ours | 75.0 ± 7.1 | 75.0 |" in text  # test accuracy
    assert "| ours | 65.0 ± 7.1 | 65.0 |" in text  # macro F1
    assert (root / "test_accuracy.csv").read_text().splitlines()[1] == "ours,75.0 ± 7.1,75.0"
    # the diagnostic many-to-one naming has its own table, never mixed into the paper's score
    assert "### Test accuracy, each cluster named by its train-split majority" in text
    assert (root / "test_accuracy_majority_map.csv").read_text().splitlines()[1] == "ours,80.0 ± 7.1,80.0"
    assert "## Runs that did not finish (run.json not done)" in text and str(root / "3") in text
    assert (root / "nmi.csv").read_text().splitlines()[0] == "method,SH,GHC,total,paper total"
    rows = (root / "runs.csv").read_text().splitlines()
    assert rows[0] == ("experiment,scene,seed,nmi,n_sequences,nmi_audio_em,test_accuracy,test_macro_f1,"
                       "test_accuracy_majority_map,run")
    assert rows[1] == f"ours,GHC,0,60.00,,50.00,70.00,60.00,75.00,{root / '0'}" and len(rows) == 4


def test_report_tabulates_each_runs_own_diagnostics(tmp_path):
    """The ceilings and the consensus members' scores are averaged per scene over seeds like the NMI, under the run's
    own experiment, and a diagnostic no run logged gets no row."""
    root = tmp_path / "multirun"
    for num, (seed, ceiling, members) in enumerate([(0, 80.0, 50.0), (1, 90.0, 70.0)]):
        write_run(root, num, "ours_plus", "GHC", seed, 60.0, {})
        path = root / str(num) / "metrics.json"
        metrics = json.loads(path.read_text())
        metrics["cluster"].update(sequence_ceiling_nmi=ceiling, member_nmi_mean=members, switch_visual_share=0.25)
        path.write_text(json.dumps(metrics))
    main([str(root)])
    text = (root / "report.md").read_text()
    assert "## Where each run's own clustering loses (its logged diagnostics)" in text
    assert "| ours_plus | sequence ceiling (each sequence named by its majority terrain) | 85.0 ± 7.1 | 85.0 |" in text
    assert "| ours_plus | consensus members' NMI, mean | 60.0 ± 14.1 | 60.0 |" in text
    assert "| ours_plus | share of sequence pairs vision decides in eq. 3 (%) | 25.0 ± 0.0 | 25.0 |" in text
    assert "lag ceiling" not in text
    assert (root / "diagnostics.csv").read_text().splitlines()[0] == "experiment,diagnostic,GHC,mean"


def test_report_tabulates_the_label_free_diagnostics_of_runs_without_labels(tmp_path):
    """Runs on the user's own recordings have no NMI but still log their lag and members' agreement: the table
    keeps their scenes (a report of them once crashed on an empty scene list) and a refusal counts in percent."""
    root = tmp_path / "multirun"
    for num, (refused, lag) in enumerate([(1.0, 0.0), (0.0, 20.0)]):
        run = root / str(num)
        (run / ".hydra").mkdir(parents=True)
        (run / "metrics.json").write_text(json.dumps({
            "experiment": "ours_plus", "scene": "Hallway", "seed": num,
            "cluster": {"lag_frames": lag, "lag_at_search_bound": refused, "consensus_agreement": 70.0}}))
    main([str(root)])
    text = (root / "report.md").read_text()
    assert "| experiment | diagnostic | Hallway | mean |" in text
    assert "| ours_plus | lag estimate refused at the search bound, lag 0 applied (% of runs) | 50.0 ± 70.7 | 50.0 |" in text
    assert "| ours_plus | camera-wheel lag applied (frames) | 10.0 ± 14.1 | 10.0 |" in text


def test_report_on_empty_dir(tmp_path):
    with pytest.raises(SystemExit, match=r"no finished run found \(no metrics.json\)"):
        main([str(tmp_path)])


def test_report_merges_directories(tmp_path):
    write_run(tmp_path / "ours_sweep", 0, "ours", "GHC", 0, 60.0, {"audio_em": 50.0})
    write_run(tmp_path / "vade_sweep", 0, "audio_visual_vade", "GHC", 0, 40.0, {"audio_visual_vade": 40.0})
    with pytest.raises(SystemExit, match="several directories given: say where the report goes with --out"):
        main([str(tmp_path / "ours_sweep"), str(tmp_path / "vade_sweep")])
    out = tmp_path / "tables"
    main([str(tmp_path / "ours_sweep"), str(tmp_path / "vade_sweep"), "--out", str(out)])
    text = (out / "report.md").read_text()
    assert "| audio_visual_vade | 40.0 | 40.0 | 50.6 |" in text  # the paper's Table I; its Table II says 45.2
    assert "| VaDE | – (56.9) | – (21.7) | 40.0 (45.2) |" in text
    assert "| ours | 60.0 | 60.0 | 81.0 |" in text
    assert "audio_visual_vade@audio_visual_vade" not in text  # the run's own clustering, already the bare row


def test_report_refuses_a_run_counted_twice(tmp_path):
    write_run(tmp_path / "a", 0, "ours", "GHC", 0, 60.0, {})
    write_run(tmp_path / "b", 0, "ours", "GHC", 0, 61.0, {})
    with pytest.raises(SystemExit, match=r"experiment=ours scene=GHC seed=0 is also in .*a[/\\]0; report those"):
        main([str(tmp_path / "a"), str(tmp_path / "b"), "--out", str(tmp_path / "out")])


def test_report_on_missing_dir(tmp_path):
    with pytest.raises(SystemExit, match="nowhere: not a directory"):
        main([str(tmp_path / "nowhere")])
