"""Shared test helpers; no test may reach the network (set before any test imports pydrake)."""

import importlib.util
import os
from pathlib import Path

import pytest

os.environ["DRAKE_ALLOW_NETWORK"] = "none"

ROOT = Path(__file__).resolve().parents[1]


def load_script(relative: str):
    """A CLI script of the repo (training/, benchmarks/ are scripts, not packages) as a module."""
    path = ROOT / relative
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def script():
    return load_script


@pytest.fixture(scope="module")
def one_torch_thread():
    """One intra-op torch thread: on busy shared cores it is several times faster than two for
    small models (no thread waits on a descheduled sibling), and results do not depend on it."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)
