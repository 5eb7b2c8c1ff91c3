"""Image-wise and object-wise folds: coverage, disjointness, determinism."""

import numpy as np
import pytest

from drake_manip.datasets.base import GraspDataset, GraspSample, empty_rectangles
from drake_manip.datasets.splits import image_wise_folds, kfold, object_wise_folds


class ListDataset(GraspDataset):
    """A dataset of blank samples with given object ids (no files)."""

    def __init__(self, object_ids):
        self._object_ids = list(object_ids)
        self._image_ids = [f"img{i}" for i in range(len(object_ids))]

    def load(self, index):
        return GraspSample(np.zeros((2, 2, 3), np.uint8), np.zeros((2, 2), np.float32), empty_rectangles(),
                           self._object_ids[index], self._image_ids[index])


def assert_partition(folds, n):
    tests = np.concatenate([fold.test for fold in folds])
    assert sorted(tests.tolist()) == list(range(n))  # every index in exactly one test fold
    for fold in folds:
        assert sorted(fold.train + fold.test) == list(range(n)) and not set(fold.train) & set(fold.test)


def test_image_wise_folds_partition_and_balance():
    folds = image_wise_folds(23, k=5, seed=1)
    assert len(folds) == 5
    assert_partition(folds, 23)
    assert {len(fold.test) for fold in folds} == {4, 5}
    assert folds == image_wise_folds(23, k=5, seed=1)
    assert folds != image_wise_folds(23, k=5, seed=2)


def test_object_wise_folds_never_share_an_object():
    rng = np.random.default_rng(0)
    object_ids = [f"obj{int(i)}" for i in rng.integers(0, 40, size=300)]
    folds = object_wise_folds(object_ids, k=5, seed=7)
    assert_partition(folds, 300)
    for fold in folds:
        assert not {object_ids[i] for i in fold.train} & {object_ids[i] for i in fold.test}
    sizes = [len(fold.test) for fold in folds]
    assert max(sizes) - min(sizes) <= max(object_ids.count(o) for o in set(object_ids))
    assert folds == object_wise_folds(object_ids, k=5, seed=7)


def test_kfold_on_a_dataset_and_bad_arguments():
    dataset = ListDataset(["a", "a", "b", "c", "c", "c", "d"])
    assert dataset[-1].object_id == "d" and len(dataset) == 7
    folds = kfold(dataset, k=2, mode="object", seed=0)
    assert_partition(folds, 7)
    assert kfold(dataset, k=3, mode="image", seed=0) == image_wise_folds(7, k=3, seed=0)
    with pytest.raises(ValueError, match="distinct objects"):
        kfold(dataset, k=5, mode="object")
    with pytest.raises(ValueError, match="mode"):
        kfold(dataset, mode="scene")
    with pytest.raises(ValueError, match="k must be"):
        image_wise_folds(10, k=1)
