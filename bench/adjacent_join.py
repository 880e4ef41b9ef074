"""Adjacent sequences joined before eq. 3: do `ours_plus`'s members merge better on sequences closer to the true runs?

    .venv/bin/python bench/adjacent_join.py <run or multirun dir> [...]

Eq. 3 merges the true runs of the development scenes better than a member's own, finer sequences (docs/RESULTS.md,
"What the merge makes of pure sequences"). A terrain changes rarely along a drive, so two sequences in a row that
both modalities call alike are likely one stretch. For every run below the given directories (as
bench/select_variant.py reads them) this fits the shipped `ours_plus`'s member (bench/select_variant.py's
candidate of that name, without the consensus) at 4, 6 and 8 EM components per type, seeded by the run's seed,
then fits it again on its own sequences with each pair of neighbours (within a drive) joined where both scaled
distances of eq. 3 are below tau (the member's median scaling: 1 is a typical pair), for tau in TAUS. Where the
gate keeps a modality from deciding, its distances are infinite and nothing is joined (the semi-real scenes).
Per run it prints the means over the three counts of the NMI, the sequence ceiling
(terrain.clustering.sequence_ceiling_nmi) and the number of sequences; then the means over the runs. Ground truth
only scores: a development tool.
"""

from __future__ import annotations

import argparse
import statistics
import warnings

import numpy as np

from terrain.callbacks.pseudo_labels import drive_kwargs
from terrain.clustering import nmi, sequence_ceiling_nmi

from finished_runs import finished_runs  # bench/
from select_variant import CANDIDATES, candidate_features, make, run_features

MEMBER = "consensus x4,6,8 joint share0.05 stats lag deciders floor0.25 anchor30 fallback50"  # the shipped ours_plus
COMPONENTS = (4, 6, 8)
TAUS = (0.3, 0.5, 0.7)


def join_adjacent(sequence_ids: np.ndarray, recording_ids: np.ndarray | None, da: np.ndarray, dv: np.ndarray,
                  tau: float) -> np.ndarray:
    """Per frame, a group id: sequences s - 1 and s (in time order) share a group where both lie in one drive and
    max(da[s - 1, s], dv[s - 1, s]) < tau; groups are contiguous, so their maximal runs are the joined sequences.

    >>> d = np.array([[0, .2, .9], [.2, 0, .1], [.9, .1, 0]])
    >>> join_adjacent(np.array([0, 0, 1, 2]), None, d, d, 0.5).tolist()
    [0, 0, 0, 0]
    >>> join_adjacent(np.array([0, 0, 1, 2]), np.array([0, 0, 0, 1]), d, d, 0.15).tolist()  # a drive starts at 2
    [0, 0, 1, 2]
    """
    ids = np.asarray(sequence_ids)
    first = np.searchsorted(ids, np.arange(int(ids.max()) + 1))  # each sequence's first frame
    drive = np.zeros(len(ids), dtype=np.int64) if recording_ids is None else np.asarray(recording_ids)
    s = np.arange(1, len(first))
    joined = (drive[first[s]] == drive[first[s - 1]]) & (np.maximum(da[s - 1, s], dv[s - 1, s]) < tau)
    group = np.concatenate([[0], np.cumsum(~joined)])
    return group[ids]


def main(roots: list[str]) -> None:
    params = {k: v for k, v in CANDIDATES[MEMBER].items() if k != "consensus"}
    totals: dict[str, list[float]] = {}
    for run in finished_runs(roots):
        dm = run.datamodule
        truth, recordings, k = dm.labels("train"), dm.splits["train"].recording_ids, dm.num_classes
        drives = drive_kwargs(recordings)
        features = candidate_features(params, run_features(run, [params]))
        scores: dict[str, list[float]] = {}
        for components in COMPONENTS:
            member = {**params, "components_per_cluster": components}
            fitted = make(member, k, int(run.cfg.seed)).fit(features, **drives)
            rows, da, dv = fitted.reference_distances()
            if len(rows) != fitted.n_sequences_:
                raise SystemExit(f"{run.path}: {fitted.n_sequences_} sequences exceed max_sequences")
            fits = {"own": fitted}
            for tau in TAUS:
                groups = join_adjacent(fitted.sequence_ids_, recordings, da, dv, tau)
                with warnings.catch_warnings():  # a joined run with few sequences warns; the counts are printed
                    warnings.simplefilter("ignore")
                    fits[f"tau {tau:g}"] = make(member, k, int(run.cfg.seed)).fit(features, sequences=groups, **drives)
            for name, f in fits.items():
                scores.setdefault(f"{name} nmi", []).append(nmi(truth, f.labels_))
                scores.setdefault(f"{name} ceiling", []).append(sequence_ceiling_nmi(truth, f.sequence_ids_))
                scores.setdefault(f"{name} sequences", []).append(f.n_sequences_)
        means = {name: statistics.fmean(v) for name, v in scores.items()}
        if not totals:
            print("| run | " + " | ".join(means) + " |\n|---|" + "---|" * len(means))
        for name, v in means.items():
            totals.setdefault(name, []).append(v)
        print(f"| {run.label} | " + " | ".join(f"{v:.1f}" for v in means.values()) + " |", flush=True)
    print("| **mean** | " + " | ".join(f"{statistics.fmean(v):.1f}" for v in totals.values()) + " |")


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("roots", nargs="+")
    main(ap.parse_args().roots)
