"""Atomic file writing: a reader never sees a half-written file or scene directory.

Files and folders end up with the permissions of the user's umask, as ``open`` and ``mkdir`` would give them
(``tempfile`` creates them private, 0600 / 0700, which would make a shared ``data/`` unreadable to colleagues).
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import shutil
import socket
import tempfile
import time
from pathlib import Path
from typing import Iterable, Iterator, Sequence


def current_umask() -> int:
    try:  # Linux: read it without changing it (setting it, even briefly, races with other threads)
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)  # elsewhere the only way to read it is to set it
    os.umask(mask)
    return mask


def _public(path: Path, directory: bool) -> None:
    os.chmod(path, (0o777 if directory else 0o666) & ~current_umask())


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path`` (same suffix); it is renamed onto ``path`` only on success."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        _public(tmp_path, directory=False)
        os.replace(tmp_path, path)
    finally:
        tmp_path.unlink(missing_ok=True)


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def atomic_write_csv(path: str | os.PathLike, rows: Iterable[Sequence]) -> None:
    """``rows`` (the header first) as CSV, written atomically."""
    buf = io.StringIO()
    csv.writer(buf).writerows(rows)
    atomic_write_text(path, buf.getvalue())


def atomic_write_json(path: str | os.PathLike, obj) -> None:
    atomic_write_text(path, json.dumps(obj, indent=2, sort_keys=True) + "\n")


@contextlib.contextmanager
def atomic_directory(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary directory that becomes ``path`` on success.

    If another process created ``path`` meanwhile (parallel sweeps), its copy wins and ours is discarded:
    both were built from the same inputs.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}{PARTIAL}", dir=path.parent))
    owner = tmp / OWNER_FILE
    owner.write_text(json.dumps(_identity()))
    try:
        yield tmp
        owner.unlink()
        _public(tmp, directory=True)
        try:
            os.rename(tmp, path)
        except OSError:
            if not path.is_dir():
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


OWNER_FILE = ".owner"  # in an unfinished atomic_directory: which process is writing it
PARTIAL = ".partial-"  # in the name of every unfinished atomic_directory (and of nothing else)


def _identity() -> dict:
    """Who is writing: host, boot and PID namespace (a pid means something only within both), pid."""
    ident = {"host": socket.gethostname(), "pid": os.getpid()}
    try:
        ident["boot"] = Path("/proc/sys/kernel/random/boot_id").read_text().strip()
        ident["pid_ns"] = os.stat("/proc/self/ns/pid").st_ino
    except OSError:
        pass
    return ident


def remove_stale_temporaries(parent: str | os.PathLike, max_age_s: float = 24 * 3600,
                             min_age_s: float = 60.0) -> list[Path]:
    """Delete the unfinished :func:`atomic_directory` folders in ``parent`` that a killed process left behind.

    Only folders named as atomic_directory names them are considered. One is stale when its writer, judged on the
    same host, boot and PID namespace, is no longer alive (and the folder is over ``min_age_s`` old), or, when
    its writer cannot be judged from here (another machine or container, no owner file), when it has not changed
    for ``max_age_s``. A run writing one right now is never disturbed. Returns what was removed.
    """
    removed = []
    here = _identity()
    for tmp in Path(parent).glob(f".*{PARTIAL}*"):
        if not tmp.is_dir():
            continue
        try:
            age = time.time() - tmp.stat().st_mtime
        except OSError:
            continue
        try:
            owner = json.loads((tmp / OWNER_FILE).read_text())
            judged = all(owner.get(k) == here.get(k) for k in ("host", "boot", "pid_ns"))
            dead = judged and not _pid_alive(int(owner["pid"]))
        except (OSError, ValueError, KeyError, TypeError):
            judged = dead = False
        if (dead and age > min_age_s) or (not judged and age > max_age_s):
            shutil.rmtree(tmp, ignore_errors=True)
            removed.append(tmp)
    return removed


def discard_directory(path: str | os.PathLike) -> bool:
    """Remove a folder others may be reading or about to replace: renamed away first (atomic), then deleted.
    False when it could not be moved (it stays as it was)."""
    path = Path(path)
    doomed = path.with_name(f".{path.name}{PARTIAL}discard-{os.getpid()}-{time.monotonic_ns()}")
    try:
        os.rename(path, doomed)
    except FileNotFoundError:
        return True  # someone else discarded it already
    except OSError:
        return False
    shutil.rmtree(doomed, ignore_errors=True)
    return True


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, someone else's
        return True
    return True
