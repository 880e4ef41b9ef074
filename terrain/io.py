"""Atomic file writing: a reader never sees a half-written file or scene directory.

Files and folders end up with the permissions of the user's umask, as ``open`` and ``mkdir`` would give them
(``tempfile`` creates them private, 0600 / 0700, which would make a shared ``data/`` unreadable to colleagues).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import socket
import tempfile
import time
from pathlib import Path
from typing import Iterator


def _umask() -> int:
    mask = os.umask(0)  # the only portable way to read it is to set it
    os.umask(mask)
    return mask


def _public(path: Path, directory: bool) -> None:
    os.chmod(path, (0o777 if directory else 0o666) & ~_umask())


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
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
    owner = tmp / OWNER_FILE
    owner.write_text(json.dumps({"host": socket.gethostname(), "pid": os.getpid()}))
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


def remove_stale_temporaries(parent: str | os.PathLike, max_age_s: float = 24 * 3600) -> list[Path]:
    """Delete the unfinished :func:`atomic_directory` folders in ``parent`` that a killed process left behind.

    A folder is stale when its writer, on this host, is no longer alive, or (another host, or no owner file) when
    it has not changed for ``max_age_s``; a run writing one right now is never disturbed. Returns what was removed.
    """
    removed = []
    for tmp in Path(parent).glob(".*.*"):
        if not tmp.is_dir():
            continue
        try:
            owner = json.loads((tmp / OWNER_FILE).read_text())
            mine = owner.get("host") == socket.gethostname()
            alive = _pid_alive(int(owner["pid"])) if mine else None
        except (OSError, ValueError, KeyError, TypeError):
            mine, alive = False, None
        try:
            age = time.time() - tmp.stat().st_mtime
        except OSError:
            continue
        if (mine and not alive) or (not mine and age > max_age_s):
            shutil.rmtree(tmp, ignore_errors=True)
            removed.append(tmp)
    return removed


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, someone else's
        return True
    return True
