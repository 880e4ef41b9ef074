"""Run the benchmark suite and write its tables into docs/BENCHMARKS.md.

    .venv/bin/pip install -e '.[bench]'          # the peers: python_speech_features, librosa, PyAV
    .venv/bin/python bench/run_all.py            # everything (~1 h on the 2-core machine)
    .venv/bin/python bench/run_all.py mfcc images --dry-run   # some, printed instead of written

Each benchmark's output (its Markdown table with the peer columns and ratios) replaces the block between
``<!-- bench:NAME -->`` and ``<!-- /bench:NAME -->`` in docs/BENCHMARKS.md, under the command that made it, the
date, the commit and the machine; the text around the blocks is left alone. Benchmarks run one after another,
each in its own process: run the suite on an otherwise idle machine (two torch jobs on two cores slow each
other down several times).
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "BENCHMARKS.md"

# name -> the commands whose output forms the block (run from the repository root with this interpreter)
SUITE: dict[str, list[list[str]]] = {
    "mfcc": [["bench/mfcc_speed.py"]],
    "images": [["bench/image_speed.py"]],
    "image_memory": [["bench/image_memory.py"]],
    "training": [["bench/training_speed.py"]],
    "clustering": [["bench/clustering_scale.py"], ["bench/clustering_scale.py", "--frames", "100000", "--methods",
                                                   "stage", "--repeats", "3"]],
    "predict": [["bench/predict_speed.py", "--repeats", "5"]],
    "hour": [["bench/hour_run.py"]],
    "main_job": [["bench/main_job.py", "--seeds", "0", "1", "2"]],
}


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        cpu = next(line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                   if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    import torch

    return (f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, torch {torch.__version__} "
            f"({torch.get_num_threads()} threads)")


def commit() -> str:
    sha = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout
    dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", ".",
                            f":!{DOC.relative_to(ROOT)}"],  # the page this suite writes is not the code measured
                           cwd=ROOT, capture_output=True, text=True).stdout.strip()
    return sha.strip() + (" with uncommitted changes" if dirty else "")


def as_markdown(stdout: str) -> str:
    """A benchmark's output with a blank line before each table (Markdown renders a table only after one)."""
    lines: list[str] = []
    for line in stdout.strip().splitlines():
        if line.startswith("|") and lines and lines[-1] and not lines[-1].startswith("|"):
            lines.append("")
        lines.append(line)
    return "\n".join(lines)


def run_block(name: str) -> str:
    parts = []
    for cmd in SUITE[name]:
        start = time.perf_counter()
        out = subprocess.run([sys.executable, *cmd], cwd=ROOT, capture_output=True, text=True)
        if out.returncode:
            raise SystemExit(f"{' '.join(cmd)} failed ({out.returncode}):\n{out.stderr[-3000:]}")
        parts.append(f"```bash\n.venv/bin/python {' '.join(cmd)}\n```\n\n{as_markdown(out.stdout)}\n\n"
                     f"({time.perf_counter() - start:.0f} s)")
        print(f"{name}: {' '.join(cmd)} done", file=sys.stderr, flush=True)
    stamp = f"{time.strftime('%Y-%m-%d')}, commit {commit()}; {machine()}; nothing else running."
    return f"<!-- bench:{name} -->\n{stamp}\n\n" + "\n\n".join(parts) + f"\n<!-- /bench:{name} -->"


def write_block(text: str, name: str, block: str) -> str:
    pattern = re.compile(rf"<!-- bench:{name} -->.*?<!-- /bench:{name} -->", re.S)
    if not pattern.search(text):
        raise SystemExit(f"{DOC}: no <!-- bench:{name} --> ... <!-- /bench:{name} --> block to write into")
    return pattern.sub(lambda _: block, text)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("names", nargs="*", help=f"benchmarks to run, of {', '.join(SUITE)} (default: all)")
    ap.add_argument("--dry-run", action="store_true", help="print the blocks instead of writing BENCHMARKS.md")
    args = ap.parse_args()
    unknown = [n for n in args.names if n not in SUITE]
    if unknown:
        ap.error(f"unknown benchmark(s) {unknown}; choose from {', '.join(SUITE)}")
    names = args.names or list(SUITE)
    if not args.dry_run:  # every block must exist before an hour of benchmarks is spent
        for name in names:
            write_block(DOC.read_text(), name, "")
    for name in names:
        block = run_block(name)
        if args.dry_run:
            print(block)
            continue
        # written after each benchmark, atomically: an interrupted suite keeps what it measured
        text = write_block(DOC.read_text(), name, block)
        tmp = DOC.with_name(f".{DOC.name}.partial")
        tmp.write_text(text)
        tmp.replace(DOC)


if __name__ == "__main__":
    main()
