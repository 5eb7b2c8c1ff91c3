"""Results files that long evaluations keep current as their runs finish, so a stopped one can be
read and resumed: atomic JSON writes, the weights' digest, and the settings check before a resume."""

from __future__ import annotations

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
