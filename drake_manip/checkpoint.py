"""Checkpoints of nested training state (model, optimiser, counters, RNG states) without pickle.

Tensors and numpy arrays go into a safetensors file; everything else (numbers, strings, lists,
dicts) is JSON in its header, with each tensor replaced by a reference. Writes are atomic
(temporary file, then rename), so a run killed mid-write keeps its previous checkpoint.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

_REF = "__tensor__"
_ARRAY = "__ndarray__"


class CheckpointError(ValueError):
    """A checkpoint file that is missing, corrupt or not written by this module."""


def _flatten(obj, tensors: dict, prefix: str):
    if isinstance(obj, torch.Tensor):
        tensors[prefix] = obj.detach().cpu().contiguous()
        return {_REF: prefix}
    if isinstance(obj, np.ndarray):
        tensors[prefix] = torch.from_numpy(np.ascontiguousarray(obj))
        return {_ARRAY: prefix}
    if isinstance(obj, dict):
        return {"__dict__": [[_flatten(k, tensors, f"{prefix}/k{i}"), _flatten(v, tensors, f"{prefix}/{i}")]
                             for i, (k, v) in enumerate(obj.items())]}
    if isinstance(obj, (list, tuple)):
        return [_flatten(v, tensors, f"{prefix}/{i}") for i, v in enumerate(obj)]
    if isinstance(obj, (np.integer, np.floating)):
        return obj.item()
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    raise TypeError(f"cannot checkpoint a {type(obj).__name__} at {prefix!r}")


def _unflatten(tree, tensors: dict):
    if isinstance(tree, dict):
        if _REF in tree:
            return tensors[tree[_REF]]
        if _ARRAY in tree:
            return tensors[tree[_ARRAY]].numpy()
        return {_unflatten(k, tensors): _unflatten(v, tensors) for k, v in tree["__dict__"]}
    if isinstance(tree, list):
        return [_unflatten(v, tensors) for v in tree]
    return tree


def save_checkpoint(path: str | os.PathLike, state: dict) -> Path:
    """Write `state` (nested dicts/lists of tensors, arrays and plain values) atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tensors: dict[str, torch.Tensor] = {}
    tree = _flatten(state, tensors, "s")
    tmp = path.with_name(path.name + ".tmp")
    save_file(tensors, str(tmp), metadata={"format": "drake_manip.checkpoint", "tree": json.dumps(tree)})
    os.replace(tmp, path)
    return path


def load_checkpoint(path: str | os.PathLike) -> dict:
    """Read a checkpoint written by save_checkpoint; CheckpointError names the file and problem."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: checkpoint not found")
    try:
        tensors = load_file(str(path))
        from safetensors import safe_open

        with safe_open(str(path), framework="pt") as f:
            metadata = f.metadata() or {}
    except (SafetensorError, OSError, ValueError) as e:
        raise CheckpointError(f"{path}: not a readable safetensors checkpoint ({e})") from None
    if metadata.get("format") != "drake_manip.checkpoint":
        raise CheckpointError(f"{path}: not a drake_manip checkpoint (format {metadata.get('format')!r})")
    return _unflatten(json.loads(metadata["tree"]), tensors)
