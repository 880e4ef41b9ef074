"""The hostile-input pass of docs/RELIABILITY.md, through the command lines a user runs.

    .venv/bin/python bench/hostile_pass.py [--out DIR] [--only NAME ...]

Each case builds a small bad input (or fault) in a fresh temporary directory, runs ``python -m terrain.train`` /
``terrain.predict`` / ``terrain.report`` on it as a user would, and classifies the outcome:

    error     exit code != 0 and the message names the file or key (the expected text is found)
    warned    exit code 0 and the expected warning is in the output
    correct   exit code 0 and the result checks out (what is checked is in the case)
    FAIL      anything else: a bare traceback, a silently wrong result, code that ran, a write outside the data,
              cache and run directories

Prints a Markdown table (one row per case) and exits 1 if any case FAILs. Takes ~7 minutes on 2 cores.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import torch
import yaml

from terrain.datamodules.scene import write_scene_info, write_split
from terrain.io import _identity

ROOT = Path(__file__).resolve().parents[1]
FAST = ["debug=fast", "threads=1", "logger=tensorboard", "stages.classifier.max_epochs=0"]


class Case:
    def __init__(self, tmp: Path):
        self.tmp = tmp
        self.data = tmp / "data"
        self.out = tmp / "out"

    def scene(self, name: str = "s", n_frames: int = 90, rate: int = 22050, audio=None, classes=("A", "B"),
              frames_folder: bool = True, size=(160, 160)) -> Path:
        """A small recorded scene: noise audio whose level depends on the class, grey frames, 2 classes."""
        rng = np.random.default_rng(0)
        root = self.data / name
        root.mkdir(parents=True, exist_ok=True)
        write_scene_info(root, name, 30.0, classes)
        labels = [classes[(i * len(classes)) // n_frames] for i in range(n_frames)]
        if audio is None:
            n = int(round(n_frames / 30.0 * rate)) + rate // 10
            gain = np.repeat([0.05, 0.3], n // 2 + 1)[:n]
            audio = (gain * rng.standard_normal(n)).astype(np.float32)[:, None]
        frames = [np.full((size[1], size[0], 3), 60 if labels[i] == classes[0] else 180, dtype=np.uint8)
                  + rng.integers(0, 20, (size[1], size[0], 3), dtype=np.uint8) for i in range(n_frames)]
        for split in ("train", "test"):
            write_split(root / split, frames, audio, rate, 30.0, labels=labels, as_frames_folder=frames_folder)
        return root

    def train(self, *overrides: str, run: str = "run", scene: str = "s", env=None) -> subprocess.CompletedProcess:
        return self.cli("terrain.train", *FAST, "scene=recorded", f"scene.name={scene}",
                        f"paths.data_dir={self.data}", f"paths.log_dir={self.out}", f"hydra.run.dir={self.out / run}",
                        *overrides, env=env)

    def cli(self, module: str, *args: str, env=None) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", module, *args], cwd=self.tmp, capture_output=True, text=True,
                              timeout=900, env={**os.environ, **(env or {})})

    def metrics(self, run: str = "run") -> dict:
        return json.loads((self.out / run / "metrics.json").read_text())


def error(result: subprocess.CompletedProcess, pattern: str) -> tuple[str, str]:
    text = result.stdout + result.stderr
    if result.returncode != 0 and re.search(pattern, text):
        return "error", re.search(pattern, text).group(0)
    return "FAIL", f"rc {result.returncode}: {text.strip().splitlines()[-1][:160] if text.strip() else ''}"


def warned(result: subprocess.CompletedProcess, pattern: str) -> tuple[str, str]:
    text = result.stdout + result.stderr
    if result.returncode == 0 and re.search(pattern, text):
        return "warned", re.search(pattern, text).group(0)
    return "FAIL", f"rc {result.returncode}: {text.strip().splitlines()[-1][:160] if text.strip() else ''}"


def _relabel(root: Path, fn) -> None:
    meta = yaml.safe_load((root / "scene.yaml").read_text())
    fn(meta)
    (root / "scene.yaml").write_text(yaml.safe_dump(meta))


# ---------------------------------------------------------------------------------------------------- cases
# each returns (outcome, evidence)


def evil_checkpoint(c: Case):
    marker = c.tmp / "code_ran"

    class RunsCode:
        def __reduce__(self):
            return (os.system, (f"touch {marker}",))

    torch.save({"state_dict": {}, "hyper_parameters": RunsCode()}, c.tmp / "evil.ckpt")
    c.scene()
    r = c.cli("terrain.predict", f"ckpt_path={c.tmp / 'evil.ckpt'}", f"input={c.data / 's' / 'test'}",
              f"output={c.tmp / 'p.csv'}", f"hydra.run.dir={c.out / 'predict'}")
    outcome = error(r, r"evil.ckpt: refused")
    return ("FAIL", "the pickle's code ran") if marker.exists() else outcome


def scene_name_escapes(c: Case):
    c.scene()
    _relabel(c.data / "s", lambda m: m.update(name="../../escaped"))
    r = c.train()
    outside = [p for p in (c.tmp.parent / "escaped", c.tmp / "escaped", c.data.parent / "escaped") if p.exists()]
    if r.returncode != 0 or outside:
        return "FAIL", f"rc {r.returncode}, written outside: {outside}"
    entries = sorted(p.name for p in (c.data / "cache").iterdir())
    return "correct", f"cache entries {entries} inside cache_dir; nothing outside"


def umask_respected(c: Case):
    c.scene()
    r = subprocess.run(["sh", "-c", f"umask 022 && {sys.executable} -m terrain.train " + " ".join(
        [*FAST, "scene=recorded", "scene.name=s", f"paths.data_dir={c.data}", f"paths.log_dir={c.out}",
         f"hydra.run.dir={c.out / 'run'}"])], cwd=c.tmp, capture_output=True, text=True, timeout=900)
    modes = {p: oct((c.out / "run" / p).stat().st_mode & 0o777) for p in ("metrics.json", "pseudo_labels.csv",
                                                                          "run.json")}
    entry = next((c.data / "cache").iterdir())
    modes["cache entry"] = oct(entry.stat().st_mode & 0o777)
    ok = r.returncode == 0 and all(m in ("0o644", "0o755") for m in modes.values())
    return ("correct" if ok else "FAIL"), str(modes)


def frames_named_without_padding(c: Case):
    c.scene("padded")
    root = c.scene("plain")
    for split in ("train", "test"):
        for i, p in enumerate(sorted((root / split / "frames").iterdir())):
            p.rename(p.with_name(f"{i}.png"))
    a, b = c.train(scene="padded", run="padded"), c.train(scene="plain", run="plain")
    if a.returncode or b.returncode:
        return "FAIL", f"rc {a.returncode}/{b.returncode}"
    na, nb = c.metrics("padded")["cluster"]["nmi"], c.metrics("plain")["cluster"]["nmi"]
    return ("correct" if na == nb else "FAIL"), f"NMI {nb:.1f} with 0.png..89.png = {na:.1f} with 000000.png.. "


def frames_numbered_twice(c: Case):
    root = c.scene()
    frames = root / "train" / "frames"
    (frames / "000007.png").rename(frames / "7.png")
    (frames / "000008.png").rename(frames / "007.png")
    return error(c.train(), r"007.png and 7.png number the same frame")


def frames_of_mixed_sizes(c: Case):
    root = c.scene()
    cv2.imwrite(str(root / "train" / "frames" / "000005.png"), np.zeros((100, 150, 3), np.uint8))
    return error(c.train(), r"000005.png: 150x100 pixels, but 000000.png is 160x160")


def two_video_sources(c: Case):
    root = c.scene(frames_folder=False)
    (root / "train" / "frames").mkdir()
    cv2.imwrite(str(root / "train" / "frames" / "0.png"), np.zeros((160, 160, 3), np.uint8))
    return error(c.train(), r"train: holds video.mp4 and frames; a split has one video source")


def stray_image_beside_video_in_predict(c: Case):
    root = c.scene(frames_folder=False)
    r = c.train("stages.classifier.max_epochs=1")
    if r.returncode:
        return "FAIL", f"train rc {r.returncode}"
    cv2.imwrite(str(root / "test" / "snapshot.png"), np.zeros((160, 160, 3), np.uint8))
    p = c.cli("terrain.predict", f"ckpt_path={c.out / 'run' / 'checkpoints' / 'classifier.ckpt'}",
              f"input={root / 'test'}", f"output={c.tmp / 'p.csv'}", f"hydra.run.dir={c.out / 'predict'}")
    outcome, evidence = warned(p, r"ignoring 1 image\(s\) beside video.mp4")
    rows = list(csv.DictReader((c.tmp / "p.csv").open())) if (c.tmp / "p.csv").exists() else []
    if outcome != "FAIL" and len(rows) != 90:
        return "FAIL", f"{len(rows)} predictions for 90 frames"
    return outcome, f"{evidence}; {len(rows)} predictions for the 90 video frames"


def class_name_with_spaces(c: Case):
    c.scene()
    _relabel(c.data / "s", lambda m: m.update(classes=["A ", "B"]))
    return error(c.train(), r"class names must not start or end with spaces: \['A '\]")


def anti_phase_stereo(c: Case):
    noise = (0.1 * np.random.default_rng(0).standard_normal(3 * 22050 + 2205)).astype(np.float32)
    c.scene(audio=np.stack([noise, -noise], axis=1))
    return error(c.train(), r"audio.wav: the 2 channels cancel to silence when mixed to mono")


def constant_audio(c: Case):
    c.scene(audio=np.full((3 * 22050 + 2205, 1), 0.25, np.float32))
    return error(c.train(), r"audio.wav: the audio is one constant value")


def one_hertz_audio(c: Case):
    c.scene(rate=1, audio=np.random.default_rng(0).standard_normal((4, 1)).astype(np.float32))
    return error(c.train(), r"audio.wav: recorded at 1 Hz, so it holds nothing above 0.5 Hz")


def more_clusters_than_frames(c: Case):
    c.scene()
    return error(c.train("clustering.n_clusters=1000"), r"n_clusters=1000 exceeds the \d+ frames to cluster")


def crop_size_zero(c: Case):
    c.scene()
    return error(c.train("data.features.crop_size=0"), r"data.features.crop_size must be a whole number >= 1 or null")


def threads_zero(c: Case):
    c.scene()
    return error(c.train("threads=0"), r"threads must be a whole number >= 1 or null, got 0")


def predict_other_resolution(c: Case):
    c.scene()
    r = c.train("stages.classifier.max_epochs=1")
    if r.returncode:
        return "FAIL", f"train rc {r.returncode}"
    big = c.scene("big", size=(320, 240))
    p = c.cli("terrain.predict", f"ckpt_path={c.out / 'run' / 'checkpoints' / 'classifier.ckpt'}",
              f"input={big / 'test'}", f"output={c.tmp / 'p.csv'}", f"hydra.run.dir={c.out / 'predict'}")
    return warned(p, r"frames are 320x240 but the classifier was trained on 160x160 frames")


def _damaged_cache(c: Case, damage) -> tuple[str, str]:
    c.scene()
    first = c.train(run="clean")
    if first.returncode:
        return "FAIL", f"rc {first.returncode}"
    entry = next(p for p in (c.data / "cache").iterdir() if "-train-" in p.name)
    damage(entry / "mfcc.npy")
    r = c.train(run="damaged")
    outcome, evidence = warned(r, r"mfcc.npy (differs from what was written \([a-z0-9, ]+\)|is unreadable \([^)]*\)); discarding")
    if outcome != "FAIL" and c.metrics("damaged")["cluster"] != c.metrics("clean")["cluster"]:
        return "FAIL", "the rerun's cluster metrics differ from the clean run's"
    return outcome, f"{evidence}; rerun's metrics equal the clean run's"


def cache_zeroed(c: Case):
    return _damaged_cache(c, lambda p: np.save(p, np.zeros_like(np.load(p))))


def cache_truncated(c: Case):
    return _damaged_cache(c, lambda p: p.write_bytes(p.read_bytes()[:300]))


def cache_shortened(c: Case):
    return _damaged_cache(c, lambda p: np.save(p, np.load(p)[:50]))


def killed_extraction_leftover(c: Case):
    c.scene()
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    left = c.data / "cache" / ".s-train-0123456789.partial-abcd"
    left.mkdir(parents=True)
    (left / ".owner").write_text(json.dumps({**_identity(), "pid": dead.pid}))
    os.utime(left, (time.time() - 600,) * 2)  # killed ten minutes ago
    r = c.train()
    if r.returncode or left.exists():
        return "FAIL", f"rc {r.returncode}, leftover still there: {left.exists()}"
    return "correct", "the dead writer's hidden entry was removed by the next run"


def failed_rerun_in_reused_directory(c: Case):
    c.scene()
    if c.train().returncode:
        return "FAIL", "first run failed"
    c.train("clustering.n_clusters=1000")  # fails after it started: the old metrics.json must not count
    r = c.cli("terrain.report", str(c.out / "run"))
    record = json.loads((c.out / "run" / "run.json").read_text())
    if r.returncode != 0 and "no finished run found (1 that did not finish)" in r.stderr + r.stdout and record["status"] == "failed":
        return "correct", f"run.json status failed; report: {(r.stderr + r.stdout).strip().splitlines()[-1][:100]}"
    return "FAIL", f"report rc {r.returncode}, status {record['status']}"


def scene_yaml_random_bytes(c: Case):
    root = c.scene()
    (root / "scene.yaml").write_bytes(np.random.default_rng(0).bytes(300))
    return error(c.train(), r"scene.yaml: not (UTF-8 text|valid YAML)")


def labels_latin1(c: Case):
    root = c.scene(classes=("Béton", "B"))
    path = root / "train" / "labels.csv"
    path.write_bytes(path.read_text().encode("latin-1"))
    return error(c.train(), r"labels.csv: not UTF-8 text")


def image_size_zero(c: Case):
    c.scene()
    return error(c.train("data.features.image_size=0"), r"data.features.image_size must be a whole number >= 1")


def seed_not_a_number(c: Case):
    c.scene()
    return error(c.train("seed=abc"), r"seed must be a whole number >= 0, got 'abc'")


def representation_zero_epochs(c: Case):
    c.scene()
    return error(c.train("stages.representation.max_epochs=0"),
                 r"stages.representation.max_epochs must be a whole number >= 1, got 0")


def random_bytes_checkpoint(c: Case):
    c.scene()
    (c.tmp / "noise.ckpt").write_bytes(np.random.default_rng(0).bytes(4096))
    r = c.cli("terrain.predict", f"ckpt_path={c.tmp / 'noise.ckpt'}", f"input={c.data / 's' / 'test'}",
              f"output={c.tmp / 'p.csv'}", f"hydra.run.dir={c.out / 'predict'}")
    return error(r, r"noise.ckpt: refused: not a checkpoint of plain tensors")


def representation_checkpoint_to_predict(c: Case):
    c.scene()
    if c.train().returncode:
        return "FAIL", "train failed"
    r = c.cli("terrain.predict", f"ckpt_path={c.out / 'run' / 'checkpoints' / 'representation.ckpt'}",
              f"input={c.data / 's' / 'test'}", f"output={c.tmp / 'p.csv'}", f"hydra.run.dir={c.out / 'predict'}")
    return error(r, r"representation.ckpt: not a classifier checkpoint")


def sigkill_then_resume(c: Case):
    c.scene()
    longer = ["stages.representation.max_epochs=8", "data.frame_stride.representation=1"]
    if c.train(*longer, run="whole").returncode:
        return "FAIL", "uninterrupted run failed"
    cmd = [sys.executable, "-m", "terrain.train", *FAST, "scene=recorded", "scene.name=s", f"paths.data_dir={c.data}",
           f"paths.log_dir={c.out}", f"hydra.run.dir={c.out / 'killed'}", *longer]
    proc = subprocess.Popen(cmd, cwd=c.tmp, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ckpt = c.out / "killed" / "checkpoints" / "representation.ckpt"
    while not ckpt.exists() and proc.poll() is None:
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    stages = json.loads((c.out / "killed" / "run.json").read_text())["stages"]
    r = c.cli("terrain.train", f"resume={c.out / 'killed'}")
    if r.returncode:
        return "FAIL", f"resume rc {r.returncode}: {r.stderr.strip().splitlines()[-1][:160]}"
    same = ((c.out / "killed" / "pseudo_labels.csv").read_text() == (c.out / "whole" / "pseudo_labels.csv").read_text())
    where = "during the representation stage" if not stages else f"after {sorted(stages)}"
    return ("correct" if same else "FAIL"), f"killed {where}; resumed pseudo labels identical: {same}"


def unwritable_cache(c: Case):
    c.scene()
    (c.tmp / "a_file").write_text("x")
    r = c.train(f"paths.cache_dir={c.tmp / 'a_file' / 'cache'}")
    return warned(r, r"the cache directory is not writable; extracting s/train in memory")


CASES = [evil_checkpoint, scene_name_escapes, umask_respected, frames_named_without_padding, frames_numbered_twice,
         frames_of_mixed_sizes, two_video_sources, stray_image_beside_video_in_predict, class_name_with_spaces,
         anti_phase_stereo, constant_audio, one_hertz_audio, more_clusters_than_frames, crop_size_zero,
         threads_zero, predict_other_resolution, cache_zeroed, cache_truncated, cache_shortened,
         killed_extraction_leftover, failed_rerun_in_reused_directory, scene_yaml_random_bytes, labels_latin1,
         image_size_zero, seed_not_a_number, representation_zero_epochs, random_bytes_checkpoint,
         representation_checkpoint_to_predict, sigkill_then_resume, unwritable_cache]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", nargs="*", default=None, help="case names to run (default: all)")
    args = ap.parse_args(argv)
    cases = [c for c in CASES if not args.only or c.__name__ in args.only]
    rows, failed = [], 0
    for case in cases:
        start = time.perf_counter()
        with tempfile.TemporaryDirectory(prefix=f"hostile_{case.__name__}_") as tmp:
            try:
                outcome, evidence = case(Case(Path(tmp)))
            except Exception as err:  # the pass itself broke: counts as a failure, with the reason
                outcome, evidence = "FAIL", f"{type(err).__name__}: {err}"
        failed += outcome == "FAIL"
        rows.append(f"| {case.__name__} | {outcome} | {evidence.replace('|', '/')} | {time.perf_counter() - start:.0f} |")
        print(rows[-1], flush=True)
    print("\n| case | outcome | evidence | s |\n|---|---|---|---|\n" + "\n".join(rows))
    print(f"\n{len(rows) - failed} of {len(rows)} cases hold; {failed} FAIL")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
