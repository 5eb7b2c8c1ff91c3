"""Results files that long evaluations keep current as their runs finish, so a stopped one can be
read and resumed: atomic JSON writes, the weights' digest, the settings check before a resume, and
the guards of an output: no earlier results replaced unasked, one writer at a time."""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
from pathlib import Path
from typing import Callable, TypeVar

T = TypeVar("T")


def write_json(path: Path, data: dict) -> None:
    """Write through a temporary file, so a reader of the live results never sees half a file."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=2))
    os.replace(tmp, path)


def sha256(path: Path) -> str:
    """The hex SHA-256 of a file's bytes (which weights a results file was measured with)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def check_resumable(path: Path, old: dict, header: dict, keys) -> None:
    """Raise SystemExit naming every setting in `keys` on which the results `old` read from `path`
    differ from this invocation's `header`: their runs would not be the ones it would make."""
    differ = [f"{k} {old.get(k)!r} (now {header.get(k)!r})" for k in keys if old.get(k) != header.get(k)]
    if differ:
        raise SystemExit(f"{path}: cannot resume, it was run with other settings: " + "; ".join(differ))


def read_resumable(path: Path, header: dict, keys, parse: Callable[[dict], T], kind: str) -> T:
    """`parse` of the earlier results at `path` once `check_resumable` passes; SystemExit saying the
    file is not `kind` when it does not read as JSON or `parse` finds fields missing or malformed."""
    try:
        old = json.loads(Path(path).read_text())
        check_resumable(path, old, header, keys)
        return parse(old)
    except (json.JSONDecodeError, KeyError, TypeError, ValueError, AttributeError) as e:
        raise SystemExit(f"{path}: cannot resume from it, not {kind} ({type(e).__name__}: {e})") from None


def make_folder(path: Path) -> Path:
    """`path` created as a folder (with its parents), or SystemExit saying why it cannot be."""
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as e:  # a file where a folder should be (FileExistsError, NotADirectoryError), permissions
        raise SystemExit(f"{path}: cannot create the output folder ({e.strerror}: {e.filename})") from None
    return path


def check_fresh(path: Path, resume: bool, overwrite: bool) -> None:
    """SystemExit when `path` holds earlier results that this invocation would replace unasked:
    they are kept only with --resume and replaced only with --overwrite."""
    if path.exists() and not (resume or overwrite):
        raise SystemExit(f"{path} exists: pass --resume to keep its runs and run the rest, --overwrite to "
                         "replace it, or choose another --out")


@contextlib.contextmanager
def exclusive(path: Path):
    """Hold the lock `path`.lock for the block, or SystemExit if another process holds it: two runs
    writing `path` would overwrite each other's temporary and results files. The lock (flock) is
    released by the OS when its holder exits, kill -9 included; the lock file is left in place."""
    lock = path.with_name(path.name + ".lock")
    with open(lock, "a+") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            f.seek(0)
            holder = f.read().strip() or "another process"
            raise SystemExit(f"{path} is being written by {holder} (it holds {lock}): wait for it to end "
                             "or choose another --out") from None
        f.seek(0)
        f.truncate()
        f.write(f"process {os.getpid()}")
        f.flush()
        yield
