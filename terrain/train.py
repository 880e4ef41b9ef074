"""`python -m terrain.train experiment=ours scene=GHC`: the method end to end.

1. features    generate the scene if synthetic, extract (or reuse cached) MFCCs and crops;
2. representation   fit the VAEs; PseudoLabelCallback clusters every train frame and installs pseudo labels;
3. classifier  fit a ResNet on images + pseudo labels;
4. test        camera-only predictions on the test split, mapped to class names by the Hungarian map fitted on the
               train split's ground truth, scored as the paper's Table III.
Everything lands in the Hydra run directory: metrics.json, pseudo_labels.csv, test_predictions.csv, checkpoints/,
tensorboard/.
"""

from __future__ import annotations

import os
import time
import zlib
from pathlib import Path
from typing import Any

import hydra
import lightning as L
import numpy as np
import torch
from hydra.utils import instantiate
from lightning.pytorch.utilities import rank_zero_only
from omegaconf import DictConfig, OmegaConf

from terrain.callbacks import PseudoLabelCallback, PseudoLabels
from terrain.callbacks.checkpoint import EpochCheckpoint
from terrain.callbacks.figures import confusion_figure
from terrain.checks import is_int
from terrain.io import atomic_write_csv, atomic_write_json
from terrain.log import RankedLogger
from terrain.runs import RUN_FILE, config_differences, peak_rss_mib, read_run, write_run

log = RankedLogger(__name__)


def make_trainer(cfg: DictConfig, stage: str, callbacks: list[L.Callback], fitting: bool = True) -> L.Trainer:
    """The Trainer of ``stage``'s fit, or (``fitting=False``) of its test loop, which runs in
    ``trainer.precision`` like ``terrain.predict``: Table III is what the deployed camera classifier computes."""
    loggers = [instantiate(c, version=stage) for c in (cfg.get("logger") or {}).values()]
    if cfg.save_checkpoints and fitting:  # every epoch: what a resumed run continues from; the last one is the result
        callbacks = [*callbacks, EpochCheckpoint(Path(cfg.paths.output_dir) / "checkpoints" / f"{stage}.ckpt")]
    precision = stage_precision(cfg.stages[stage].get("precision") if fitting else None, cfg.trainer)
    return instantiate(cfg.trainer, max_epochs=cfg.stages[stage].max_epochs, callbacks=callbacks,
                       logger=loggers or False, default_root_dir=cfg.paths.output_dir, precision=precision,
                       enable_checkpointing=False)  # Lightning's own ModelCheckpoint: EpochCheckpoint does it


def stage_precision(requested: str | None, trainer_cfg: DictConfig) -> str:
    """A stage's Lightning precision: ``null`` = ``trainer.precision``; ``auto`` = ``bf16-mixed`` where the
    trainer asks for full precision and the hardware computes bf16 natively (CPUs with AVX512-BF16 or AMX, CUDA
    devices with bf16), else ``trainer.precision``; anything else is passed to Lightning as given."""
    base = str(trainer_cfg.get("precision", "32-true"))
    if requested is None:
        return base
    if requested != "auto":
        return str(requested)
    if base not in ("32-true", "32"):
        return base  # a precision the trainer config chose on purpose (trainer=gpu: 16-mixed)
    return "bf16-mixed" if native_bf16(str(trainer_cfg.get("accelerator", "auto"))) else base


def native_bf16(accelerator: str) -> bool:
    """Whether bf16 runs on ``accelerator`` in hardware (emulated bf16 is slower than float32)."""
    if accelerator in ("gpu", "cuda") or (accelerator == "auto" and torch.cuda.is_available()):
        return torch.cuda.is_available() and torch.cuda.is_bf16_supported()
    if accelerator != "cpu" and accelerator != "auto":
        return False
    try:
        flags = Path("/proc/cpuinfo").read_text().split()
    except OSError:  # not Linux: no cheap, reliable test; stay in float32
        return False
    return "avx512_bf16" in flags or "amx_bf16" in flags


def check_config(cfg: DictConfig) -> None:
    """The keys whose wrong values would otherwise fail deep inside a library (or mean something nobody asked)."""
    def whole(key: str, minimum: int, none_ok: bool = False) -> None:
        value = OmegaConf.select(cfg, key)
        if none_ok and value is None:
            return
        if not is_int(value) or value < minimum:
            raise ValueError(f"{key} must be a whole number >= {minimum}{' or null' if none_ok else ''}, "
                             f"got {value!r}")

    whole("seed", 0)
    whole("threads", 1, none_ok=True)
    whole("stages.representation.max_epochs", 1)  # the pseudo labels come from the trained representation
    whole("stages.classifier.max_epochs", 0)  # 0: pseudo labels only


def start_run(cfg: DictConfig, out: Path) -> dict:
    """The run record to continue: a fresh one, or (``resume``) the interrupted run's, if its config matches."""
    config, written = (OmegaConf.to_container(cfg, resolve=resolve) for resolve in (True, False))
    for c in (config, written):
        c.pop("resume", None)
    if not cfg.get("resume"):
        if rank_zero_only.rank == 0:  # an earlier attempt in a reused directory: nothing of it may be taken as ours
            (out / "metrics.json").unlink(missing_ok=True)
            for old in (out / "checkpoints").glob("*") if (out / "checkpoints").is_dir() else []:
                if old.is_file():
                    old.unlink(missing_ok=True)
        return {"status": "running", "stages": {}, "config": config, "config_as_written": written,
                "overrides": task_overrides()}
    if Path(cfg.resume).resolve() != out.resolve():
        raise ValueError(f"resume={cfg.resume}: a run resumes in its own directory, but paths.output_dir is {out}")
    record = read_run(out)
    if record is None:
        raise ValueError(f"resume={cfg.resume}: {out / RUN_FILE} missing or unreadable; only runs started by this "
                         "version of terrain.train can be resumed")
    if record.get("status") == "done":
        raise ValueError(f"resume={cfg.resume}: that run finished already (its metrics.json is final)")
    # as written first: "seed: 0 -> 3", not every key that interpolates the seed
    changed = (config_differences(record.get("config_as_written"), written)
               or config_differences(record.get("config"), config))
    if changed:
        raise ValueError(f"resume={cfg.resume}: the configuration differs from the run's own ({'; '.join(changed[:8])}"
                         f"{'; ...' if len(changed) > 8 else ''}); `resume=<run dir>` alone takes the run's own "
                         "overrides; run it from the directory the run was started in")
    if rank_zero_only.rank == 0:  # a checkpoint the kill interrupted while it was written
        for partial in (out / "checkpoints").glob(".*.partial"):
            partial.unlink(missing_ok=True)
    log.info("resuming %s: finished stages %s", out, sorted(record.get("stages", {})) or "none")
    return {**record, "status": "running", "error": None}


def stage_seed(seed: int, stage: str) -> int:
    """A seed per (run seed, stage), unrelated to other runs' seeds (seed + 1 would be seed 1's)."""
    return int(np.random.SeedSequence([seed, zlib.crc32(stage.encode())]).generate_state(1)[0])


def task_overrides() -> list[str] | None:
    """The command line's overrides of this Hydra run (what ``resume=<run dir>`` repeats), None outside Hydra."""
    from hydra.core.hydra_config import HydraConfig

    return list(HydraConfig.get().overrides.task) if HydraConfig.initialized() else None


def train(cfg: DictConfig) -> float:
    """Run all stages; returns ``cfg.optimized_metric`` from metrics.json (for sweepers)."""
    check_config(cfg)
    out = Path(cfg.paths.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    record = start_run(cfg, out)
    if rank_zero_only.rank == 0:
        write_run(out, record)
    try:
        return run_stages(cfg, out, record)
    except BaseException as err:
        if rank_zero_only.rank == 0:
            write_run(out, {**record, "status": "failed", "error": f"{type(err).__name__}: {err}"[:2000]})
        raise


def fit_stage(cfg: DictConfig, stage: str, module: L.LightningModule, dm, callbacks: list[L.Callback]) -> L.Trainer:
    """``Trainer.fit`` for one stage, continued from its epoch checkpoint when resuming."""
    trainer = make_trainer(cfg, stage, callbacks)
    ckpt = Path(cfg.paths.output_dir) / "checkpoints" / f"{stage}.ckpt"
    resume_from = str(ckpt) if cfg.get("resume") and ckpt.is_file() else None
    if resume_from:
        log.info("%s: continuing from %s", stage, ckpt)
    trainer.fit(module, datamodule=dm, ckpt_path=resume_from, weights_only=True)  # tensors and containers only
    return trainer


def run_stages(cfg: DictConfig, out: Path, record: dict) -> float:
    L.seed_everything(cfg.seed, workers=True)
    log.info("experiment %s, scene %s, seed %d: pid %d, %d torch threads -> %s", cfg.experiment_name,
             cfg.data.scene.name, cfg.seed, os.getpid(), torch.get_num_threads(), out)
    timings: dict[str, float] = {}
    wall = time.perf_counter()

    t = time.perf_counter()
    dm = instantiate(cfg.data)
    dm.prepare_data()
    dm.setup()
    timings["features_s"] = time.perf_counter() - t
    peak_mib = {"features": peak_rss_mib()}  # the process's peak so far, at the end of each stage

    # -- stage 1: representation -> pseudo labels ----------------------------------------------------------
    labels_file = out / "checkpoints" / "pseudo_labels.npz"
    if "representation" in record["stages"]:
        result = PseudoLabels.load(labels_file)
        timings.update(record["stages"]["representation"])
        log.info("representation: finished before; pseudo labels from %s", labels_file)
    else:
        t = time.perf_counter()
        callbacks = {name: instantiate(c, _convert_="all") for name, c in cfg.callbacks.items()}
        pseudo_cb = callbacks["pseudo_labels"]
        if not isinstance(pseudo_cb, PseudoLabelCallback):
            raise TypeError(f"callbacks.pseudo_labels must be a PseudoLabelCallback, got {type(pseudo_cb).__name__}")
        rep_cfg = cfg.model.representation
        # a representation that clusters by itself (VaDE) has a mixture size; null = the scene's class count
        sized = {"n_clusters": dm.num_classes} if "n_clusters" in rep_cfg and rep_cfg.n_clusters is None else {}
        representation = instantiate(rep_cfg, _convert_="all", **sized)
        trainer = fit_stage(cfg, "representation", representation, dm, list(callbacks.values()))
        if pseudo_cb.result is None:  # resumed after its last epoch: fit had nothing left to train, and tore down
            representation.to(trainer.strategy.root_device)
            pseudo_cb.on_train_end(trainer, representation)
            for logger in trainer.loggers:
                logger.finalize("success")
        result: PseudoLabels = pseudo_cb.result
        timings["representation_s"] = time.perf_counter() - t - result.seconds
        timings["clustering_s"] = result.seconds
        if rank_zero_only.rank == 0:
            result.save(labels_file)
            record["stages"]["representation"] = {k: timings[k] for k in ("representation_s", "clustering_s")}
            write_run(out, record)
    metrics: dict[str, Any] = {
        "experiment": cfg.experiment_name, "scene": dm.scene.name, "seed": int(cfg.seed),
        "classes": list(dm.classes), "n_train_frames": dm.n_frames("train"), "n_test_frames": dm.n_frames("test"),
        "cluster": dict(result.metrics), "skipped_baselines": list(result.skipped_baselines),
        "resumed": bool(cfg.get("resume")),
        "peak_rss_mib": peak_mib,
    }
    peak_mib["representation"] = peak_rss_mib()  # with encoding and clustering (if this process ran them)
    if result.class_map is not None:
        metrics["cluster_to_class"] = [dm.classes[c] for c in result.cluster_to_class()]

    if cfg.stages.classifier.max_epochs <= 0:  # pseudo labels only (NMI sweeps)
        return finish(cfg, out, metrics, timings, wall, record)

    # -- stage 2: camera-only classifier on pseudo labels --------------------------------------------------
    t = time.perf_counter()
    # Seeded afresh from (seed, stage): stage 2 then draws the same numbers whether stage 1 ran in this process,
    # was resumed (Lightning's restart creates data iterators, which draw, in other places) or was skipped.
    L.seed_everything(stage_seed(cfg.seed, "classifier"), workers=True, verbose=False)
    dm.install_pseudo_labels(result.labels)
    classifier = instantiate(cfg.model.classifier, _convert_="all", num_classes=result.n_clusters,
                             class_names=list(dm.classes), cluster_to_class=result.cluster_to_class(),
                             cluster_to_majority_class=result.cluster_to_majority_class(),
                             preprocessing=dm.preprocessing.to_dict())
    fit_stage(cfg, "classifier", classifier, dm, [])
    timings["classifier_s"] = time.perf_counter() - t
    peak_mib["classifier"] = peak_rss_mib()

    # -- test: camera only, the paper's Table III -----------------------------------------------------------
    if dm.labels("test") is not None and result.class_map is not None:
        t = time.perf_counter()
        trainer = make_trainer(cfg, "classifier", [], fitting=False)
        trainer.test(classifier, datamodule=dm, verbose=False)
        timings["test_s"] = time.perf_counter() - t
        peak_mib["test"] = peak_rss_mib()
        tested = len(classifier.test_predictions["index"])  # the split's, unless the loop was cut short
        metrics["test"] = {**classifier.test_scores, "frames_per_s": tested / timings["test_s"]}
        if trainer.is_global_zero:
            write_test_predictions(out / "test_predictions.csv", dm, classifier.test_predictions)
        tb = next((lg for lg in trainer.loggers if isinstance(lg, L.pytorch.loggers.TensorBoardLogger)), None)
        if tb is not None and trainer.is_global_zero:
            tb.experiment.add_figure("test/confusion", confusion_figure(metrics["test"]["confusion"], dm.classes,
                                                                        f"test split of {dm.scene.name}"))
            tb.experiment.flush()  # logged after the loop: Lightning no longer flushes this writer
    elif dm.labels("test") is not None:
        log.warning("no test scores: the train split has no labels.csv, so no map from clusters to class names "
                    "could be fitted (add train/labels.csv, or use predict's cluster ids)")
    return finish(cfg, out, metrics, timings, wall, record)


def write_test_predictions(path: Path, dm, predictions: dict[str, np.ndarray]) -> None:
    """``frame,label,predicted,recording`` for each test frame the test loop named (the true class, the class the
    camera-only classifier named), in frame order, atomically: which frames Table III's scores count wrong. A
    frame named twice, an index outside the split, or a gap (one DDP rank's share) is refused: the rows would
    not be the split's frames. A test loop cut short (``limit_test_batches``) names the first frames only; they
    are written, with a warning."""
    truth, n = dm.labels("test"), dm.n_frames("test")
    index = np.asarray(predictions["index"])
    if len(index) and (index.min() < 0 or index.max() >= n):
        raise RuntimeError(f"the test loop named test frame {int(index.max() if index.max() >= n else index.min())}, "
                           f"outside the test split's {n} frames")
    repeated = index[1:][np.diff(index) <= 0]
    if len(repeated):
        raise RuntimeError(f"the test loop named test frame {int(repeated[0])} twice or out of frame order")
    if not np.array_equal(index, np.arange(len(index))):
        missing = int(np.setdiff1d(np.arange(index.max()), index)[0])
        raise RuntimeError(f"the test loop named {len(index)} of the test split's {n} frames, not the first "
                           f"{len(index)}: test frame {missing} is missing")
    if len(index) < n:
        log.warning("test_predictions.csv holds %d of the test split's %d frames: the test loop was cut short "
                    "(limit_test_batches?)", len(index), n)
    test = dm.splits["test"]
    atomic_write_csv(path, [["frame", "label", "predicted", "recording"],
                            *([int(i), dm.classes[truth[i]], dm.classes[c], test.recordings[test.recording_ids[i]]]
                              for i, c in zip(index, predictions["class"]))])


def finish(cfg: DictConfig, out: Path, metrics: dict, timings: dict, wall: float, record: dict) -> float:
    """Write metrics.json and mark the run done (rank 0); return the metric a sweeper optimises."""
    timings["total_s"] = time.perf_counter() - wall
    metrics["timings"] = timings
    if rank_zero_only.rank == 0:
        metrics["config"] = OmegaConf.to_container(cfg, resolve=True)
        atomic_write_json(out / "metrics.json", metrics)
        write_run(out, {**record, "status": "done"})
        log.info("NMI %.1f, test %s; wrote %s", metrics["cluster"].get("nmi", float("nan")),
                 {k: round(v, 1) for k, v in metrics.get("test", {}).items() if isinstance(v, float)},
                 out / "metrics.json")
        try:
            return lookup_metric(metrics, cfg.get("optimized_metric"))
        except KeyError:
            if "nmi" in metrics["cluster"]:  # a labelled run without that key: a typo in optimized_metric
                raise
            log.warning("optimized_metric %s is not in metrics.json: the train split has no labels, so nothing is "
                        "scored; returning NaN", cfg.get("optimized_metric"))
            return float("nan")
    return float("nan")  # other DDP ranks: the sweeper reads rank 0's value


def lookup_metric(metrics: dict, name: str | None) -> float:
    """``"cluster/nmi"`` -> metrics["cluster"]["nmi"]."""
    if not name:
        return float("nan")
    node: Any = metrics
    for part in name.split("/"):
        if not isinstance(node, dict) or part not in node:
            raise KeyError(f"optimized_metric {name!r} is not in metrics.json (top-level keys: {sorted(metrics)})")
        node = node[part]
    return float(node)


# An absolute path, so that Hydra finds conf/ also when main is imported from terrain.train (see below).
CONF_DIR = str(Path(__file__).resolve().parents[1] / "conf")


@hydra.main(version_base="1.3", config_path=CONF_DIR, config_name="train")
def main(cfg: DictConfig) -> float:
    torch.set_float32_matmul_precision("high")
    check_config(cfg)
    if cfg.get("threads"):
        torch.set_num_threads(int(cfg.threads))
    return train(cfg)


def with_run_overrides(argv: list[str]) -> list[str]:
    """``resume=<run dir>`` alone means the run's own overrides: those in ``<run dir>/.hydra/overrides.yaml`` that
    the command line does not give are put before it (a changed value is then refused by :func:`start_run`)."""
    resume = [a.split("=", 1)[1] for a in argv if a.startswith("resume=")]
    if not resume or resume[-1] in ("", "null"):
        return argv
    run_dir = Path(resume[-1])
    record = read_run(run_dir)
    if record is None:
        raise SystemExit(f"resume={resume[-1]}: {run_dir / RUN_FILE} missing or unreadable; give the directory of "
                         "a terrain.train run")
    overrides = record.get("overrides")
    if not isinstance(overrides, list) or not all(isinstance(o, str) for o in overrides):
        raise SystemExit(f"{run_dir / RUN_FILE}: holds no list of the run's overrides; resume it with them given")

    def key(override: str) -> str:
        return override.split("=", 1)[0].lstrip("+~")

    given = {key(a) for a in argv if "=" in a}
    # one run, whatever the original launched (an Optuna trial's overrides select a sweeper); Hydra's record of
    # the resuming command goes beside the run's own .hydra files, which stay as they were
    hydra = ["hydra.mode=RUN", "hydra.output_subdir=.hydra/resume"]
    return [o for o in overrides if key(o) not in given] + argv + hydra


if __name__ == "__main__":
    # Run the importable terrain.train.main, not this __main__ copy: process launchers (joblib, submitit) then
    # pickle the task by reference, not by value with every global it touches (some torch objects do not pickle).
    import sys

    from terrain.train import main as task

    sys.argv = sys.argv[:1] + with_run_overrides(sys.argv[1:])
    task()
