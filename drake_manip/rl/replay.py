"""Prioritized experience replay with stochastic rank-based sampling (Schaul et al. 2016), as
RoManNet's learner uses it (dissertation, chapter 6).

Priority is |TD error|; an item of rank r (1 = largest priority) is drawn with probability
``P(r) = r^−α / Σ_k k^−α``. A batch of n is drawn stratified: the cumulative distribution is split
into n equal segments and one item is drawn in each, so a batch covers the whole ranking. New
items get the largest priority seen so far, so each is replayed soon. Importance weights
``w = (N·P)^−β`` are divided by the largest possible one (the last rank's), so they lie in (0, 1].

Storage is compact and preallocated (numpy zeros, so untouched capacity costs no memory until
written): colour heightmaps uint8, depth heightmaps float16 metres (2 bytes like uint16 mm, but
finer: below 0.25 mm error up to 0.5 m), PAC's previous Q map float16, the next state's candidate
actions as packed bits (19 kB per 224×224 transition). ``state_dict()`` holds only
numpy arrays, so :meth:`RankBasedReplay.save` writes a plain ``.npz`` loaded with
``allow_pickle=False``, deflate-compressed: heightmaps of a table with a few blocks shrink about
30-fold (ClutterRemoval heightmaps, measured before the candidates were stored: 502 kB per
transition raw, 17.6 kB compressed, 2.4 ms per transition to write), so a 2,450-transition
checkpoint is tens of MB, not 1.2 GB. Writing it all takes seconds, though, so a checkpoint may
write only the slots filled since the one before (``save(since=...)``, a *part*); the parts in
order, read by :meth:`RankBasedReplay.load`, make the buffer again.
"""

from __future__ import annotations

import os
import zipfile
import zlib
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from drake_manip.models.romannet import INPUT_SIZE, PRIMITIVES


class ReplayFileError(ValueError):
    """A replay file that is missing, truncated, corrupt or not written by :meth:`RankBasedReplay.save`."""

#: Rank-based prioritization exponents from Schaul et al. (α for sampling, β for importance weights).
DEFAULT_ALPHA = 0.7
DEFAULT_BETA = 0.5


@dataclass
class Transition:
    """One step: heightmaps before (color H×W×3 uint8, depth H×W metres), the executed action
    (primitive name, pixel, θ), its reward R(s_t+1, a_t), the heightmaps after, whether the episode
    ended there, for PAC-RoManNet the previous action's Q map that was fed with ``color/depth``, and
    the actions the learner may bootstrap over in the next state (3×H×W bool, PRIMITIVES order;
    None: every action)."""

    color: np.ndarray
    depth: np.ndarray
    primitive: str
    row: int
    col: int
    theta: float
    reward: float
    next_color: np.ndarray
    next_depth: np.ndarray
    done: bool
    prev_q: np.ndarray | None = None
    next_candidates: np.ndarray | None = None


@dataclass
class Batch:
    """Sampled transitions as stacked arrays (``primitive`` as indices into PRIMITIVES), with their
    buffer ``indices`` (for :meth:`RankBasedReplay.update_priorities`) and importance ``weights``."""

    color: np.ndarray
    depth: np.ndarray
    primitive: np.ndarray
    row: np.ndarray
    col: np.ndarray
    theta: np.ndarray
    reward: np.ndarray
    next_color: np.ndarray
    next_depth: np.ndarray
    done: np.ndarray
    prev_q: np.ndarray | None
    next_candidates: np.ndarray
    indices: np.ndarray
    weights: np.ndarray


def _layout(shape: tuple[int, int], with_prev_q: bool) -> dict[str, tuple[tuple[int, ...], type]]:
    """Per-transition shape and dtype of every stored field."""
    layout = {
        "color": ((*shape, 3), np.uint8), "depth": (shape, np.float16),
        "primitive": ((), np.int8), "row": ((), np.int16), "col": ((), np.int16),
        "theta": ((), np.float32), "reward": ((), np.float32),
        "next_color": ((*shape, 3), np.uint8), "next_depth": (shape, np.float16), "done": ((), np.bool_),
    }
    if with_prev_q:
        layout["prev_q"] = (shape, np.float16)
    layout["next_candidates"] = ((_packed_size(shape),), np.uint8)
    return layout


def _packed_size(shape: tuple[int, int]) -> int:
    """Bytes of a 3×H×W bool mask packed 8 cells to a byte."""
    return -(-len(PRIMITIVES) * shape[0] * shape[1] // 8)


class RankBasedReplay:
    """A ring buffer of ``capacity`` transitions of ``shape`` heightmaps with rank-based priorities."""

    def __init__(self, capacity: int, *, shape: tuple[int, int] = (INPUT_SIZE, INPUT_SIZE), with_prev_q: bool = False,
                 alpha: float = DEFAULT_ALPHA, beta: float = DEFAULT_BETA):
        if not (isinstance(capacity, int) and capacity >= 1):
            raise ValueError(f"capacity must be a positive int, got {capacity!r}")
        if alpha < 0 or beta < 0:
            raise ValueError(f"alpha and beta must be >= 0, got alpha={alpha}, beta={beta}")
        self.capacity, self.shape, self.with_prev_q = capacity, tuple(shape), with_prev_q
        self.alpha, self.beta = alpha, beta
        self._layout = _layout(self.shape, with_prev_q)
        self._data = {name: np.zeros((capacity, *s), dtype) for name, (s, dtype) in self._layout.items()}
        self._priority = np.zeros(capacity, np.float64)
        self._max_priority = 1.0
        self._position = 0
        self._size = 0
        self._added = 0

    def __len__(self) -> int:
        return self._size

    @property
    def nbytes(self) -> int:
        """Bytes of all preallocated storage (capacity × :attr:`bytes_per_transition`)."""
        return sum(a.nbytes for a in self._data.values()) + self._priority.nbytes

    @property
    def added(self) -> int:
        """Transitions added since the buffer was new (the k-th went to slot k mod capacity)."""
        return self._added

    @property
    def bytes_per_transition(self) -> int:
        """Bytes one transition occupies, its priority included."""
        return self.nbytes // self.capacity

    def add(self, transition: Transition) -> int:
        """Store ``transition`` (overwriting the oldest when full) at the largest priority so far; return its index."""
        values = {f.name: getattr(transition, f.name) for f in fields(Transition)}
        if (values["prev_q"] is None) == self.with_prev_q:
            raise ValueError(f"this buffer has with_prev_q={self.with_prev_q}, but the transition "
                             f"{'lacks' if self.with_prev_q else 'has'} prev_q")
        if transition.primitive not in PRIMITIVES:
            raise ValueError(f"unknown primitive {transition.primitive!r}; expected one of {PRIMITIVES}")
        values["primitive"] = PRIMITIVES.index(transition.primitive)
        candidates = transition.next_candidates
        mask_shape = (len(PRIMITIVES), *self.shape)
        if candidates is None:
            candidates = np.ones(mask_shape, bool)
        elif np.shape(candidates) != mask_shape or np.asarray(candidates).dtype != np.bool_:
            raise ValueError(f"next_candidates: expected bool {mask_shape}, got {np.asarray(candidates).dtype} "
                             f"{np.shape(candidates)}")
        values["next_candidates"] = np.packbits(candidates, axis=None)
        if not (0 <= transition.row < self.shape[0] and 0 <= transition.col < self.shape[1]):
            raise ValueError(f"action pixel ({transition.row}, {transition.col}) lies outside the {self.shape} heightmap")
        checked = {}
        for name, (shape, dtype) in self._layout.items():  # check everything before overwriting a slot
            value = np.asarray(values[name])
            if value.shape != shape:
                raise ValueError(f"{name}: expected shape {shape}, got {value.shape}")
            if dtype == np.uint8 and value.dtype != np.uint8:
                raise ValueError(f"{name}: expected dtype uint8, got {value.dtype}")
            if dtype == np.float16 and not (np.issubdtype(value.dtype, np.floating) and np.isfinite(value).all()):
                raise ValueError(f"{name}: expected finite floats, got dtype {value.dtype} (or non-finite values)")
            checked[name] = value
        i = self._position
        for name, value in checked.items():
            self._data[name][i] = value
        self._priority[i] = self._max_priority
        self._position = (i + 1) % self.capacity
        self._size = min(self._size + 1, self.capacity)
        self._added += 1
        return i

    def _rank_distribution(self) -> np.ndarray:
        """P(rank) for ranks 1..N of the N stored items."""
        p = np.arange(1, self._size + 1, dtype=np.float64) ** -self.alpha
        return p / p.sum()

    def sample(self, batch_size: int, rng: np.random.Generator, *, beta: float | None = None) -> Batch:
        """Draw ``batch_size`` transitions by stratified rank-based sampling, with importance weights
        for ``beta`` (the buffer's β when None; anneal it towards 1 from the caller)."""
        if self._size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        if batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        beta = self.beta if beta is None else beta
        order = np.argsort(-self._priority[: self._size], kind="stable")
        probability = self._rank_distribution()
        cdf = np.cumsum(probability)
        u = (np.arange(batch_size) + rng.random(batch_size)) / batch_size * cdf[-1]
        ranks = np.minimum(np.searchsorted(cdf, u, side="right"), self._size - 1)
        indices = order[ranks]
        weights = (self._size * probability[ranks]) ** -beta / (self._size * probability[-1]) ** -beta
        arrays = {name: a[indices] for name, a in self._data.items()}
        arrays.setdefault("prev_q", None)
        cells = len(PRIMITIVES) * self.shape[0] * self.shape[1]
        arrays["next_candidates"] = np.unpackbits(arrays["next_candidates"], axis=1, count=cells).astype(bool).reshape(
            len(indices), len(PRIMITIVES), *self.shape)
        return Batch(**arrays, indices=indices.astype(np.int64), weights=weights.astype(np.float32))

    def update_priorities(self, indices: np.ndarray, td_errors: np.ndarray) -> None:
        """Set the priorities of sampled items to |TD error|."""
        indices, td_errors = np.asarray(indices), np.asarray(td_errors, dtype=np.float64)
        if indices.shape != td_errors.shape or indices.ndim != 1:
            raise ValueError(f"indices and td_errors must be 1-D of one length, got {indices.shape} and {td_errors.shape}")
        if indices.size and (indices.min() < 0 or indices.max() >= self._size):
            raise ValueError(f"indices must lie in [0, {self._size}), got range [{indices.min()}, {indices.max()}]")
        if not np.isfinite(td_errors).all():
            raise ValueError("td_errors must be finite")
        self._priority[indices] = np.abs(td_errors)
        if td_errors.size:
            self._max_priority = max(self._max_priority, float(np.abs(td_errors).max()))

    def state_dict(self, since: int | None = None) -> dict[str, np.ndarray]:
        """The buffer as numpy arrays only: the filled part of storage, or with `since` (an earlier
        :attr:`added`) only the slots written after it, listed in ``slots`` (all of storage once
        it has been written round since), plus the priorities, counters and settings."""
        if since is not None and not 0 <= since <= self._added:
            raise ValueError(f"since must lie in [0, {self._added}] (transitions added so far), got {since}")
        if since is None or self._added - since >= self.capacity:
            state = {f"data/{name}": a[: self._size] for name, a in self._data.items()}
        else:
            slots = np.arange(since, self._added, dtype=np.int64) % self.capacity
            state = {f"data/{name}": a[slots] for name, a in self._data.items()}
            state["slots"] = slots
        state.update(
            priority=self._priority[: self._size], max_priority=np.float64(self._max_priority),
            position=np.int64(self._position), size=np.int64(self._size), capacity=np.int64(self.capacity),
            shape=np.array(self.shape, np.int64), with_prev_q=np.bool_(self.with_prev_q),
            alpha=np.float64(self.alpha), beta=np.float64(self.beta), added=np.int64(self._added),
        )
        return state

    def load_state_dict(self, state) -> np.ndarray:
        """Restore a :meth:`state_dict` of a buffer with the same capacity, shape and prev_q setting,
        a part (``slots``) on top of what the buffer holds; return the slots it wrote. A state saved
        before next_candidates were stored gets every action as a candidate."""
        mine = (self.capacity, self.shape, self.with_prev_q)
        theirs = (int(state["capacity"]), tuple(int(v) for v in state["shape"]), bool(state["with_prev_q"]))
        if mine != theirs:
            raise ValueError(f"state is of a buffer with (capacity, shape, with_prev_q) = {theirs}, this one is {mine}")
        size = int(state["size"])
        slots = np.asarray(state["slots"]) if "slots" in state else np.arange(size)
        if slots.size and (slots.min() < 0 or slots.max() >= size):
            raise ValueError(f"slots must lie in [0, {size}), got range [{slots.min()}, {slots.max()}]")
        for name, array in self._data.items():
            if name == "next_candidates" and f"data/{name}" not in state:
                array[slots] = 255
                continue
            stored = state[f"data/{name}"]
            if stored.shape != (len(slots), *array.shape[1:]) or stored.dtype != array.dtype:
                expected = (len(slots), *array.shape[1:])
                raise ValueError(f"data/{name}: expected {array.dtype} {expected}, got {stored.dtype} {stored.shape}")
            array[slots] = stored
        self._priority[:size] = state["priority"]
        self._max_priority, self._position, self._size = float(state["max_priority"]), int(state["position"]), size
        # Files from before `added` was stored: any count with the right slot for the next one.
        self._added = int(state["added"]) if "added" in state else size if size < self.capacity else size + self._position
        self.alpha, self.beta = float(state["alpha"]), float(state["beta"])
        return slots

    def save(self, path: str | os.PathLike, *, since: int | None = None) -> Path:
        """Write :meth:`state_dict` (with `since`: a part) to ``path`` as a compressed ``.npz`` (no
        pickle), atomically (temporary file, then rename), and return the path."""
        path = Path(path)
        tmp = path.with_name(path.name + ".tmp")
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **self.state_dict(since))
        os.replace(tmp, path)
        return path

    @classmethod
    def load(cls, paths: str | os.PathLike | list) -> RankBasedReplay:
        """A buffer rebuilt from a file written by :meth:`save`, or from a list of them: a first
        file and the parts saved after it, in order (read with ``allow_pickle=False``).
        ReplayFileError naming the file when one is missing or does not read as one, or when the
        files leave slots unwritten."""
        paths = [paths] if isinstance(paths, (str, os.PathLike)) else list(paths)
        if not paths:
            raise ValueError("no replay file given")
        buffer, written = None, None
        for path in paths:
            if not Path(path).is_file():
                raise ReplayFileError(f"{path}: replay file not found")
            try:
                with np.load(path, allow_pickle=False) as state:
                    state = dict(state)
                if buffer is None:
                    buffer = cls(int(state["capacity"]), shape=tuple(int(v) for v in state["shape"]),
                                 with_prev_q=bool(state["with_prev_q"]), alpha=float(state["alpha"]),
                                 beta=float(state["beta"]))
                    written = np.zeros(buffer.capacity, bool)
                written[buffer.load_state_dict(state)] = True
            except (OSError, EOFError, KeyError, ValueError, zipfile.BadZipFile, zlib.error) as e:
                raise ReplayFileError(f"{path}: not a readable replay file (truncated or corrupt?): "
                                      f"{type(e).__name__}: {e}") from None
        if not written[: len(buffer)].all():
            raise ReplayFileError(f"{paths[-1]}: the replay files {[Path(p).name for p in paths]} leave "
                                  f"{int((~written[: len(buffer)]).sum())} of {len(buffer)} slots unwritten "
                                  f"(a part missing?)")
        return buffer
