"""Image-wise and object-wise k-fold splits (the Cornell / Jacquard protocols, 5 folds).

Folds are index lists into a dataset, drawn from ``numpy.random.default_rng(seed)``, so the same
seed always gives the same folds. Every index is in exactly one test fold; in an object-wise
split no object id appears on both sides of any fold.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from drake_manip.datasets.base import GraspDataset

MODES = ("image", "object")


class Fold(NamedTuple):
    """Sorted train and test indices of one fold."""

    train: list[int]
    test: list[int]


def image_wise_folds(n: int, k: int = 5, seed: int = 0) -> list[Fold]:
    """Shuffle ``n`` indices and cut them into ``k`` test folds of near-equal size."""
    _check_k(k, n, "samples")
    order = np.random.default_rng(seed).permutation(n)
    fold_of_index = np.empty(n, dtype=np.int64)
    fold_of_index[order] = np.arange(n) % k  # dealt in turn: fold sizes differ by at most one
    return _folds_from_assignment(fold_of_index, k)


def object_wise_folds(object_ids: Sequence[str], k: int = 5, seed: int = 0) -> list[Fold]:
    """Shuffle the distinct objects, then give each to the fold with the fewest images so far
    (ties: lowest fold), keeping fold sizes close while no object is split."""
    objects, inverse, counts = np.unique(
        np.asarray(object_ids, dtype=str), return_inverse=True, return_counts=True
    )
    _check_k(k, len(objects), "distinct objects")
    load = np.zeros(k, dtype=np.int64)
    fold_of_object = np.empty(len(objects), dtype=np.int64)
    for obj in np.random.default_rng(seed).permutation(len(objects)):
        fold = int(np.argmin(load))
        fold_of_object[obj] = fold
        load[fold] += counts[obj]
    return _folds_from_assignment(fold_of_object[inverse], k)


def kfold(dataset: GraspDataset, k: int = 5, mode: str = "image", seed: int = 0) -> list[Fold]:
    """k folds of any GraspDataset, image-wise (random) or object-wise (via ``object_ids``)."""
    if mode == "image":
        return image_wise_folds(len(dataset), k, seed)
    if mode == "object":
        return object_wise_folds(dataset.object_ids, k, seed)
    raise ValueError(f"mode must be one of {MODES}, got {mode!r}")


def _check_k(k: int, available: int, what: str) -> None:
    if not 2 <= k <= available:
        raise ValueError(f"k must be between 2 and the number of {what} ({available}), got {k}")


def _folds_from_assignment(fold_of_index: np.ndarray, k: int) -> list[Fold]:
    """Folds from the test-fold number of each index."""
    indices = np.arange(len(fold_of_index))
    return [
        Fold(train=indices[fold_of_index != f].tolist(), test=indices[fold_of_index == f].tolist())
        for f in range(k)
    ]
