"""The project's file cache (converted robot meshes, generated object meshes, textures): one root,
`$DRAKE_MANIP_CACHE`, defaulting to ~/.cache/drake_manip, outside the source tree."""

from __future__ import annotations

import os
from pathlib import Path


def cache_dir(kind: str) -> Path:
    """The cache folder for one kind of generated file, e.g. "robots", "objects", "textures"."""
    root = os.environ.get("DRAKE_MANIP_CACHE") or Path.home() / ".cache" / "drake_manip"
    return Path(root).expanduser() / kind
