"""Score clustering variants on the latents of finished runs, without retraining (how ours_plus was chosen).

    .venv/bin/python bench/select_variant.py <run or multirun dir> [...] [--only NAME ...] [--set KEY=VALUE ...]

For every run below the given directories (each with checkpoints/representation.ckpt and .hydra/config.yaml of
an AudioVisualVAE experiment and its metrics.json), encodes the train split once and prints the NMI of each candidate in CANDIDATES,
per run and averaged, with each fit's sequence ceiling and true-run merge NMI (terrain.clustering: the best any
merge of its sequences can reach, and what its merge makes of the true runs). Use it on development scenes (e.g.
scene.synthetic.seed=1), not on the reported ones.
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np
import yaml

from terrain.callbacks.pseudo_labels import drive_kwargs
from terrain.clustering import (ConsensusClustering, FeatureSwitchingClustering, nmi, sequence_ceiling_nmi,
                                true_run_merge_nmi)
from terrain.report import _fmt as mean_sd

from finished_runs import finished_runs  # bench/

# The unstated choices of the paper's method (latent scaling before eq. 3, EM components per terrain type) and
# the additions of ours_plus (camera-wheel lag, outlier anchoring), scored on development scenes only.
CANDIDATES = {"paper literal": {}}
# (the shipped experiment=ours is "median x4", conf/clustering/ours.yaml, from a4c595c to c982de0 "rank x6";
# "none x1" is ours_unscaled)
# (5, 7, 10 and 12 since the bound of RESULTS "How far the paper's open choices can take `ours`": the extended grid)
for scale in ("none", "median", "rank", "zscore"):
    for per in (1, 2, 3, 4, 5, 6, 7, 8, 10, 12):
        CANDIDATES[f"{scale} x{per}"] = {"scale": scale, "components_per_cluster": per, "n_init": 1 if per == 1 else 3}
# eq. 3's minimum replaced by sqrt(Da^2 + Dv^2) (Table II's "w/o feature switching") at the chosen scale and K
CANDIDATES["rank x6 no-switch"] = {**CANDIDATES["rank x6"], "switching": False}
CANDIDATES["median x4 no-switch"] = {**CANDIDATES["median x4"], "switching": False}
for scale in ("median", "zscore"):
    base = {"scale": scale, "components_per_cluster": 3, "n_init": 3, "lag_frames": "auto"}
    CANDIDATES[f"{scale} x3 lag"] = base
    CANDIDATES[f"{scale} x3 lag joint"] = {**base, "proposal": "audio_visual"}
    CANDIDATES[f"{scale} x3 lag joint anchor30"] = {**base, "proposal": "audio_visual", "anchor_frames": 30}
CANDIDATES["median x3 lag anchor30"] = {"scale": "median", "components_per_cluster": 3, "n_init": 3,
                                        "lag_frames": "auto", "anchor_frames": 30}
# outliers do not take clusters: a cluster must hold a share of the frames (issue 8, point 3)
for per in (1, 3, 6):
    for share in (0.03, 0.05, 0.1):
        CANDIDATES[f"median x{per} share{share}"] = {"scale": "median", "components_per_cluster": per,
                                                    "n_init": 1 if per == 1 else 3, "min_cluster_share": share}
        CANDIDATES[f"median x{per} joint share{share}"] = {**CANDIDATES[f"median x{per} share{share}"],
                                                          "proposal": "audio_visual"}
# the single-fit ours_plus (before the consensus) with the camera-wheel lag estimated from the data (terrain.clustering.lag) and applied
CANDIDATES["median x6 joint share0.05 lag"] = {**CANDIDATES["median x6 joint share0.05"], "lag_frames": "auto"}
# ... with the frames' colour and texture statistics beside z_visual on eq. 3's visual side
CANDIDATES["median x6 joint share0.05 stats"] = {**CANDIDATES["median x6 joint share0.05"],
                                                 "visual_keys": ["visual", "image_stats"]}
# a consensus over nine fits with neighbouring settings (4/6/8 components per type x 3 seeds, one restart each;
# terrain.clustering.ConsensusClustering), of the member with and without the statistics: a "consensus" entry
# holds the consensus's own parameters, the rest the member's
_MEMBER = {"scale": "median", "proposal": "audio_visual", "n_init": 1, "min_cluster_share": 0.05}
_CONSENSUS = {"components_per_cluster": [4, 6, 8], "n_seeds": 3, "min_cluster_share": 0.05}
CANDIDATES["consensus x4,6,8 joint share0.05"] = {**_MEMBER, "consensus": _CONSENSUS}
CANDIDATES["consensus x4,6,8 joint share0.05 stats"] = {**_MEMBER, "visual_keys": ["visual", "image_stats"],
                                                        "consensus": _CONSENSUS}
# ... with the camera-wheel lag estimated by each member (terrain.clustering.lag, whose visual side then includes
# the statistics) and applied
CANDIDATES["consensus x4,6,8 joint share0.05 stats lag"] = {**CANDIDATES["consensus x4,6,8 joint share0.05 stats"],
                                                            "lag_frames": "auto"}
# ... where a modality with under 0.6x the other's cluster structure (terrain.clustering.structure) does not decide
# eq. 3
CANDIDATES["consensus x4,6,8 joint share0.05 stats lag deciders"] = {
    **CANDIDATES["consensus x4,6,8 joint share0.05 stats lag"], "deciders": "auto", "min_structure_ratio": 0.6,
    "structure_measure": "silhouette"}
# ... and only segments of 30+ frames in the consensus's agreement matrix (slivers join afterwards): the shipped
# ours_plus from 28c9194 to d0ece5d
CANDIDATES["consensus x4,6,8 joint share0.05 stats lag deciders anchor30"] = {
    **CANDIDATES["consensus x4,6,8 joint share0.05 stats lag deciders"],
    "consensus": {**_CONSENSUS, "anchor_frames": 30}}
# ... where the structure is the silhouette's gain over a Gaussian with the frames' covariance (meant to compare
# modalities of different widths) and a modality with under 0.45x the other's gain does not decide eq. 3
CANDIDATES["consensus x4,6,8 joint share0.05 stats lag gain-deciders anchor30"] = {
    **CANDIDATES["consensus x4,6,8 joint share0.05 stats lag deciders anchor30"], "min_structure_ratio": 0.45,
    "structure_measure": "gain"}
# ... the silhouette ratio again, but a modality with a silhouette of 0.25 or more always decides: the shipped
# ours_plus since d0ece5d (but for f6b55c0 to 8b9598b, which shipped the "selected" variant)
CANDIDATES["consensus x4,6,8 joint share0.05 stats lag deciders floor0.25 anchor30"] = {
    **CANDIDATES["consensus x4,6,8 joint share0.05 stats lag deciders anchor30"], "structure_floor": 0.25}
# ... with z_visual alone on eq. 3's visual side (the statistics nowhere)
CANDIDATES["consensus x4,6,8 joint share0.05 lag deciders floor0.25 anchor30"] = {
    **CANDIDATES["consensus x4,6,8 joint share0.05 stats lag deciders floor0.25 anchor30"], "visual_keys": ["visual"]}
# ... and the image statistics on eq. 3's visual side only where z_visual with them agrees better with the audio
# than z_visual alone (visual_selection="agreement"; docs/RESULTS.md, "Which visual descriptors decide": met
# its development rule by one run, lost on the first reported seed; not adopted)
CANDIDATES["consensus x4,6,8 joint share0.05 stats lag deciders floor0.25 anchor30 selected"] = {
    **CANDIDATES["consensus x4,6,8 joint share0.05 stats lag deciders floor0.25 anchor30"],
    "visual_selection": "agreement"}

# ... with the standardised MFCCs (the audio VAE's input) on eq. 3's audio side instead of z_audio, or beside it
# (audio_keys; docs/RESULTS.md, "The MFCCs on eq. 3's audio side": not adopted)
for name, keys in (("mfcc", ["mfcc"]), ("z_audio+mfcc", ["audio", "mfcc"])):
    CANDIDATES[f"consensus x4,6,8 joint share0.05 stats lag deciders floor0.25 anchor30 {name}"] = {
        **CANDIDATES["consensus x4,6,8 joint share0.05 stats lag deciders floor0.25 anchor30"], "audio_keys": keys}
# ... with the MFCCs as the audio side only where z_audio's K-means agrees with theirs under 50 NMI (the new
# ours_plus; docs/RESULTS.md, "When z_audio loses its input's groups")
CANDIDATES["consensus x4,6,8 joint share0.05 stats lag deciders floor0.25 anchor30 fallback50"] = {
    **CANDIDATES["consensus x4,6,8 joint share0.05 stats lag deciders floor0.25 anchor30"],
    "audio_fallback_keys": ["mfcc"], "min_audio_agreement": 50}

# Frame-weighted average linkage in eq. 3's agglomerative step (linkage="frame_average": each sequence counts by
# its frames; issue 8, point 3), for the shipped ours (median x4) and the shipped ours_plus's members (neither
# adopted; docs/RESULTS.md, "Frame-weighted linkage and heading-free image statistics")
CANDIDATES["median x4 frames"] = {**CANDIDATES["median x4"], "linkage": "frame_average"}
CANDIDATES["consensus x4,6,8 joint share0.05 stats lag deciders floor0.25 anchor30 fallback50 frames"] = {
    **CANDIDATES["consensus x4,6,8 joint share0.05 stats lag deciders floor0.25 anchor30 fallback50"],
    "linkage": "frame_average"}

# A weight on eq. 3's visual side for the shipped ours (min(da, w * dv) after the median scaling; the development
# rules in docs/RESULTS.md, "Not measured yet", were written before any fit: above 1, then below)
for weight in (1.5, 2, 3, 0.67, 0.5, 0.33):
    CANDIDATES[f"median x4 w{weight}"] = {**CANDIDATES["median x4"], "visual_weight": weight}

# ... with image statistics that do not change when the platform turns by 90 degrees: per channel the sum and the
# absolute difference of the vertical and horizontal neighbour differences instead of the two (planks, lines and
# tiles seen at another heading swap them). For a candidate entry "image_stats": "unoriented",
# candidate_features maps the run's statistics before the fit; after the clusterer's per-column standardisation
# this equals computing them from the pixels. Not adopted (same section)
CANDIDATES["consensus x4,6,8 joint share0.05 stats lag deciders floor0.25 anchor30 fallback50 unoriented"] = {
    **CANDIDATES["consensus x4,6,8 joint share0.05 stats lag deciders floor0.25 anchor30 fallback50"],
    "image_stats": "unoriented"}


# ... with z_visual turned heading-free: wherever a member reads z_visual (eq. 3's visual side beside the image
# statistics, the joint proposal, the lag estimate, the gate), the mean of the visual encoder's posterior means
# over the crop and its three quarter turns (FinishedRun.turned_visual). For a candidate entry "z_visual":
# "turned", candidate_features reads the run's "visual_turned" features (docs/RESULTS.md, the rule in "Not
# measured yet" written before any fit)
CANDIDATES["consensus x4,6,8 joint share0.05 stats lag deciders floor0.25 anchor30 fallback50 turned"] = {
    **CANDIDATES["consensus x4,6,8 joint share0.05 stats lag deciders floor0.25 anchor30 fallback50"],
    "z_visual": "turned"}
FEATURE_MAPPINGS = ("image_stats", "z_visual")  # candidate entries that map the features, not parameters


def unoriented(stats: np.ndarray) -> np.ndarray:
    """image_statistics' 12 columns (mean, std, vertical and horizontal neighbour differences, 3 channels each)
    with the last six as the sum and the absolute difference of the two directions.

    >>> unoriented(np.arange(12.0)[None]).tolist()
    [[0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 15.0, 17.0, 19.0, 3.0, 3.0, 3.0]]
    """
    vertical, horizontal = stats[:, 6:9], stats[:, 9:12]
    return np.hstack([stats[:, :6], vertical + horizontal, np.abs(vertical - horizontal)])


def candidate_features(params: dict, features: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The features a candidate is fitted on: the run's, with its "image_stats" and "z_visual" mappings applied
    ("turned": the run's "visual_turned" features as z_visual)."""
    if params.get("image_stats") == "unoriented":
        features = {**features, "image_stats": unoriented(features["image_stats"])}
    if params.get("z_visual") == "turned":
        if "visual_turned" not in features:
            raise ValueError("this candidate reads the run's turned z_visual: add features['visual_turned'] = "
                             "run.turned_visual() (bench/finished_runs.py), as bench/select_variant.py does")
        features = {**features, "visual": features["visual_turned"]}
    return features


def run_features(run, candidates) -> dict[str, np.ndarray]:
    """A finished run's train features, with the turned z_visual ("visual_turned") where a candidate reads it."""
    features = run.train_features()
    if any(params.get("z_visual") == "turned" for params in candidates):
        features["visual_turned"] = run.turned_visual()
    return features


def make(params: dict, k: int, seed: int):
    """The candidate's clusterer for a scene of k classes and a run of that seed."""
    params = {key: value for key, value in params.items() if key not in FEATURE_MAPPINGS}  # candidate_features
    consensus = params.pop("consensus", None)
    if consensus is None:
        return FeatureSwitchingClustering(k, random_state=seed, **params)
    return ConsensusClustering(FeatureSwitchingClustering(**params), n_clusters=k, random_state=seed, **consensus)


def overrides(settings: list[str]) -> dict:
    """``["lag_frames=25", "visual_keys=[visual]"]`` -> ``{"lag_frames": 25, "visual_keys": ["visual"]}`` (values
    read as YAML).

    >>> overrides(["lag_frames=25", "visual_keys=[visual]"])
    {'lag_frames': 25, 'visual_keys': ['visual']}
    """
    parsed = {}
    for setting in settings:
        key, sep, value = setting.partition("=")
        if not sep or not key:
            raise SystemExit(f"--set takes key=value, got {setting!r}")
        parsed[key] = yaml.safe_load(value)
    return parsed


def with_settings(params: dict, settings: dict | None, name: str = "the candidate") -> dict:
    """Candidate ``name``'s parameters with ``--set``'s: a key ``consensus.<name>`` sets a consensus candidate's
    own parameter (and is refused for a single fit), any other key its member's (or the single fit's).

    >>> with_settings({"scale": "median", "consensus": {"n_seeds": 3}}, {"consensus.n_seeds": 1, "lag_frames": 0})
    {'scale': 'median', 'consensus': {'n_seeds': 1}, 'lag_frames': 0}
    """
    params = dict(params)
    for key, value in (settings or {}).items():
        if key.startswith("consensus."):
            if "consensus" not in params:
                raise SystemExit(f"--set {key}: {name!r} is not a consensus (choose consensus candidates with "
                                 "--only)")
            params["consensus"] = {**params["consensus"], key.removeprefix("consensus."): value}
        else:
            params[key] = value
    return params


def main(roots: list[str], only: list[str] | None = None, settings: dict | None = None) -> None:
    unknown = sorted(set(only or ()) - set(CANDIDATES))
    if unknown:
        raise SystemExit(f"unknown candidates {unknown}; known: {list(CANDIDATES)}")
    # --set: the same member parameters for every candidate (e.g. a fixed lag, to separate it from a choice)
    candidates = {n: with_settings(p, settings, n) for n, p in CANDIDATES.items() if not only or n in only}
    scores: dict[str, list[float]] = {name: [] for name in candidates}
    # per scene, over the runs' seeds: each candidate and the run's own logged baselines ("name@run")
    per_scene: dict[str, dict[str, list[float]]] = {}
    for run in finished_runs(roots):
        metrics, cfg, dm = run.metrics, run.cfg, run.datamodule
        features = run_features(run, candidates.values())
        k = dm.num_classes
        drives = drive_kwargs(dm.splits["train"].recording_ids)  # as the run itself fits
        row = []
        logged = metrics["cluster"]
        scene = per_scene.setdefault(dm.scene.name, {})
        for key, value in logged.items():
            if key.startswith("nmi_") or key in ("nmi", "lag_ceiling_nmi"):
                scene.setdefault(f"{key.removeprefix('nmi_')}@run", []).append(value)
        for name, params in candidates.items():
            fitted = make(params, k, int(cfg.seed)).fit(candidate_features(params, features), **drives)
            scores[name].append(nmi(dm.labels("train"), fitted.labels_))
            scene.setdefault(name, []).append(scores[name][-1])
            ceiling = sequence_ceiling_nmi(dm.labels("train"), fitted.sequence_ids_)
            true_run_merge = true_run_merge_nmi(fitted, candidate_features(params, features), dm.labels("train"),
                                              **drives)
            lags = sorted({m.lag_frames_ for m in getattr(fitted, "members_", [fitted])})  # a consensus: its members'
            structure = getattr(fitted, "structure_", {})
            decided = (f", structure a {structure['audio']:.2f} v {structure['visual']:.2f}: "
                       f"{fitted.deciders_}" if params.get("deciders") == "auto" else "")
            chosen = (f", visual side {'+'.join(fitted.visual_keys_)} (agreement "
                      + ", ".join(f"{k} {v:.1f}" for k, v in fitted.visual_agreement_.items()) + ")"
                      if params.get("visual_selection") == "agreement" else "")
            audio = (f", audio side {'+'.join(fitted.audio_keys_)} (agreement {fitted.audio_agreement_:.1f})"
                     if params.get("audio_fallback_keys") else "")
            largest = np.bincount(fitted.labels_).max() / len(fitted.labels_)  # a collapse shows here
            row.append(f"{scores[name][-1]:.1f} (ceiling {ceiling:.1f}, true-run merge {true_run_merge:.1f}, "
                       f"largest {largest:.2f}, "
                       f"visual {fitted.visual_share_:.2f}"
                       f"{f', lag {lags}' if params.get('lag_frames') == 'auto' else ''}{decided}"
                       f"{chosen}{audio})")
        print(f"{dm.scene.name} seed {cfg.seed}: " + "; ".join(f"{n} {v}" for n, v in zip(candidates, row)),
              flush=True)
    print("\n| variant | mean NMI | min | runs |\n|---|---|---|---|")
    for name, values in scores.items():
        print(f"| {name} | {statistics.fmean(values):.1f} | {min(values):.1f} | {len(values)} |")
    scenes = list(per_scene)
    rows = sorted({r for s in per_scene.values() for r in s}, key=lambda r: (r not in candidates, r))
    print("\nPer scene, mean ± sd (n-1) over the runs' seeds (`nmi@run` is the run's own clustering, `name@run` its "
          "logged baselines); total = the mean of the scene means (nan where a scene lacks the row):\n\n| method | " + " | ".join(scenes) + " | total |\n|---|" + "---|" * (len(scenes) + 1))
    for r in rows:
        values = [per_scene[sc].get(r, []) for sc in scenes]
        total = statistics.fmean(statistics.fmean(v) if v else float("nan") for v in values)
        print(f"| {r} | " + " | ".join(mean_sd(v) for v in values) + f" | {total:.1f} |")


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("roots", nargs="+")
    ap.add_argument("--only", nargs="+", default=None, help="candidate names (default: all)")
    ap.add_argument("--set", nargs="+", default=[], metavar="KEY=VALUE",
                    help="member parameters set in every candidate (values read as YAML), e.g. lag_frames=25; "
                         "consensus.<name>=VALUE sets a consensus's own")
    args = ap.parse_args()
    main(args.roots, args.only, overrides(args.set))
