"""A run directory's record of itself, ``run.json``: what state the run is in and with which configuration.

    status      running | failed | done  (terrain.report counts only "done")
    stages      the stages finished so far, each with its wall time: a resumed run skips them
    config      the resolved configuration the run started with (a resume must match it)
    error       the exception, when failed

Written atomically at the start, after each stage, at the end and on failure, so that a metrics.json left in a
reused directory by an earlier attempt is never mistaken for this run's result.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Any

from terrain.io import atomic_write_json

RUN_FILE = "run.json"


def peak_rss_mib() -> float:
    """This process's peak resident memory so far, in MiB (pages of memory-mapped caches it touched count too).

    Linux: VmHWM of /proc/self/status, which starts afresh with the program; getrusage's ru_maxrss would carry
    over the peak of a parent it was forked from (a launcher that had generated a scene, say)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024  # kB
    except (OSError, ValueError, IndexError):
        pass
    try:
        import resource
    except ImportError:  # not a Unix
        return float("nan")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / 2**20 if sys.platform == "darwin" else peak / 1024  # bytes on macOS, KiB elsewhere


def read_run(run_dir: str | Path) -> dict | None:
    """The run record, or None when the directory has none (or an unreadable one)."""
    try:
        record = json.loads((Path(run_dir) / RUN_FILE).read_text())
    except (OSError, ValueError):
        return None
    return record if isinstance(record, dict) else None


def write_run(run_dir: str | Path, record: dict[str, Any]) -> None:
    atomic_write_json(Path(run_dir) / RUN_FILE, {**record, "updated": time.strftime("%Y-%m-%dT%H:%M:%S%z")})


def config_differences(old: Any, new: Any, prefix: str = "") -> list[str]:
    """Keys (dotted) whose values differ between two plain configs."""
    if isinstance(old, dict) and isinstance(new, dict):
        out = []
        for key in sorted(set(old) | set(new), key=str):
            path = f"{prefix}.{key}" if prefix else str(key)
            if key not in old or key not in new:
                out.append(f"{path} ({'added' if key not in old else 'removed'})")
            else:
                out.extend(config_differences(old[key], new[key], path))
        return out
    return [] if old == new else [f"{prefix}: {old!r} -> {new!r}"]
