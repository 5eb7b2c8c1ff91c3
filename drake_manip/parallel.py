"""Run independent episodes in parallel: in-process, in local processes, or as Ray tasks.

An episode is `fn(seed)`, where the seed (an int, or any hashable, picklable key such as
`("baseline", 7)`) alone determines its result. Workers build their own Drake diagrams from the
seed, so nothing but seeds and results crosses a process boundary, and the merged results equal a
sequential run, seed for seed. A worker that dies has its unfinished seeds re-run (and `rerun` is
told); since a result comes back only for a whole episode and each seed is re-run only when its try
returned nothing, every seed is counted exactly once. At most TASKS_PER_WORKER episodes run in any
one process, so memory stays bounded however many there are.

    results = run_episodes(fn, seeds, workers=2)                      # local processes
    results = run_episodes(fn, seeds, ray_address="auto")             # an existing Ray cluster
"""

from __future__ import annotations

import argparse
import contextlib
import multiprocessing
import os
from collections import Counter, deque
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Callable, Hashable, Iterable, TypeVar

from drake_manip.cli import positive_int

T = TypeVar("T")
Progress = Callable[[Hashable, object], None]
Rerun = Callable[[Hashable, int], None]  # (seed, deaths so far): its worker died, it runs again

CRASH_KEY = "DRAKE_MANIP_TEST_CRASH_KEY"
CRASH_MARKER = "DRAKE_MANIP_TEST_CRASH_MARKER"
RAY_HINT = "install the extra: pip install 'drake-manip[ray]' (or pip install ray)"
LOCAL_OBJECT_STORE_BYTES = 256 * 2**20  # episodes return small lists; don't reserve GBs of /dev/shm


class WorkerDied(RuntimeError):
    """An episode lost its worker on every try: a crash that its seed reproduces, a dying machine, or
    (local processes) a pool that another episode's crash took down each time, all being re-run."""


# Each Drake station a process builds keeps about 80 MB after it is dropped (benchmarks/station_memory.py; pydrake
# 1.51.1: build_station in a loop grows the process by that much per build, gc notwithstanding).
# Worker processes are therefore replaced after this many episodes, which bounds the growth; and
# a longer sequential run (workers 1 or unset) runs in one such recycled worker rather than in-process.
TASKS_PER_WORKER = 10


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The flags `--workers` and `--ray-address` of every evaluation command, as `run_episodes` reads them."""
    parser.add_argument("--workers", type=positive_int, default=None,
                        help="episodes at once: local processes, or Ray tasks with --ray-address "
                             "(default 1; with --ray-address, the cluster's CPUs)")
    parser.add_argument("--ray-address", default=None,
                        help="run on Ray: 'local' starts a cluster of --workers CPUs here; 'auto' or "
                             "HOST:6379 joins one started with `ray start` (needs the [ray] extra)")


def check_backend(workers: int | None, ray_address: str | None) -> None:
    """Fail early, with how to fix it, on a worker count below 1 or a Ray address without Ray."""
    if workers is not None and workers < 1:
        raise ValueError(f"workers must be at least 1, got {workers}")
    if ray_address is not None:
        _import_ray()


def run_episodes(fn: Callable[[Hashable], T], seeds: Iterable[Hashable], workers: int | None = None,
                 ray_address: str | None = None, progress: Progress | None = None,
                 max_retries: int = 3, lost: Callable[[Hashable, WorkerDied], T] | None = None,
                 rerun: Rerun | None = None) -> list[T]:
    """`[fn(s) for s in seeds]`, computed `workers` at a time; `progress(seed, result)` is called in
    this process once per seed as each finishes (completion order), the list comes back in seed order.

    Backends: no `ray_address` and `workers` 1 or unset: up to TASKS_PER_WORKER seeds in this
    process (fn need not be picklable), more in one recycled worker process (fn must be picklable).
    No `ray_address` and `workers` > 1: that many "spawn" processes (Drake and fork do not mix).
    `ray_address`: Ray tasks, "local" starting a private cluster of `workers` CPUs (default all
    of this machine's), anything else passed to `ray.init(address=...)` ("auto", "host:6379");
    `workers` then caps the episodes in flight (default: the cluster's CPUs). A Ray connection already
    made by the caller is used as it is. A seed whose worker dies is re-run up to `max_retries` times,
    each announced by `rerun(seed, deaths)`, then its result is `lost(seed, WorkerDied(...))` and the
    other seeds go on (without `lost`, WorkerDied is raised); an exception raised by fn itself is not
    retried and propagates.
    """
    seeds = list(seeds)
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds must be unique, got {seeds}")
    check_backend(workers, ray_address)
    results: dict[Hashable, T] = {}

    def deliver(seed, result) -> None:
        results[seed] = result
        if progress is not None:
            progress(seed, result)

    retry = _Retries(max_retries, deliver, lost, rerun)
    if ray_address is not None:
        _run_ray(fn, seeds, workers, ray_address, retry, deliver)
    elif (workers or 1) > 1 or len(seeds) > TASKS_PER_WORKER:
        _run_processes(fn, seeds, workers or 1, retry, deliver, results)
    else:
        for seed in seeds:
            deliver(seed, fn(seed))
    return [results[seed] for seed in seeds]


def _call(fn: Callable[[Hashable], T], seed: Hashable) -> T:
    """Run one episode in a worker process; see `_crash_once_for_tests`."""
    result = fn(seed)
    _crash_once_for_tests(seed)
    return result


def _crash_once_for_tests(seed: Hashable) -> None:
    """Test hook: the worker whose seed's repr equals $DRAKE_MANIP_TEST_CRASH_KEY dies after running
    the episode, before returning it, on the first try only (the marker file $DRAKE_MANIP_TEST_CRASH_MARKER
    records that try), which is the worst case for losing or double-counting an episode."""
    marker = os.environ.get(CRASH_MARKER)
    if not marker or os.environ.get(CRASH_KEY) != repr(seed):
        return
    try:
        os.close(os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
    except FileExistsError:
        return
    os._exit(1)


def _init_process(workers: int) -> None:
    """Share the CPUs between the pool's processes (as Ray does for its workers) so that torch and
    BLAS, imported later by the episodes, do not each start one thread per core."""
    threads = str(max(1, (os.cpu_count() or 1) // workers))
    for name in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ.setdefault(name, threads)


class _Retries:
    """Counts each seed's worker deaths: announces a re-run (`rerun`), or after `max_retries` of
    them delivers `lost`'s stand-in result (or raises WorkerDied without `lost`)."""

    def __init__(self, max_retries: int, deliver, lost, rerun: Rerun | None):
        self.max_retries, self.deliver, self.lost, self.rerun = max_retries, deliver, lost, rerun
        self.deaths: Counter = Counter()

    def died(self, seeds) -> list:
        """Record that `seeds` lost their worker; return those to run again."""
        self.deaths.update(seeds)
        hopeless = [s for s in seeds if self.deaths[s] > self.max_retries]
        if hopeless:
            error = WorkerDied(f"episode(s) {hopeless} lost their worker on each of {self.max_retries + 1} tries")
            if self.lost is None:
                raise error
            for seed in hopeless:
                self.deliver(seed, self.lost(seed, error))
        again = [s for s in seeds if s not in hopeless]
        if self.rerun is not None:
            for seed in again:
                self.rerun(seed, self.deaths[seed])
        return again


def _run_processes(fn, seeds, workers: int, retry: _Retries, deliver, results: dict) -> None:
    """Keep `workers` spawned processes busy; when one dies (BrokenProcessPool takes the whole pool
    down, and with it every episode in flight), start a new pool for the seeds without a result."""
    context = multiprocessing.get_context("spawn")
    while pending := [s for s in seeds if s not in results]:
        broken = []
        with ProcessPoolExecutor(min(workers, len(pending)), mp_context=context,
                                 initializer=_init_process, initargs=(workers,),
                                 max_tasks_per_child=TASKS_PER_WORKER) as pool:
            queue, in_flight = deque(pending), {}
            while (queue or in_flight) and not broken:
                while queue and len(in_flight) < workers:
                    seed = queue.popleft()
                    in_flight[pool.submit(_call, fn, seed)] = seed
                done, _ = wait(in_flight, return_when=FIRST_COMPLETED)
                for future in done:
                    seed = in_flight.pop(future)
                    if not _harvest(future, seed, deliver):
                        broken.append(seed)
        # the pool has shut down, so every future left in flight has finished, one way or the other
        broken += [seed for future, seed in in_flight.items() if not _harvest(future, seed, deliver)]
        retry.died(broken)


def _harvest(future, seed, deliver) -> bool:
    """Deliver a finished future's result (re-raising an exception of fn itself); False when its
    worker died instead."""
    if isinstance(future.exception(), BrokenProcessPool):
        return False
    deliver(seed, future.result())
    return True


def _import_ray():
    try:
        import ray
    except ImportError as e:
        raise ImportError(f"a Ray address was given but Ray is not installed; {RAY_HINT}") from e
    return ray


@contextlib.contextmanager
def ray_session(address: str, cpus: int | None = None):
    """Ray, connected to `address` for the block: "local" starts a private cluster of `cpus` CPUs
    (default all of this machine's), anything else goes to `ray.init(address=...)`. A connection
    the caller already made is used as it is; only one made here is shut down at the end."""
    ray = _import_ray()
    started = not ray.is_initialized()
    if started and address == "local":
        ray.init(address="local", num_cpus=cpus or os.cpu_count(), include_dashboard=False,
                 object_store_memory=LOCAL_OBJECT_STORE_BYTES)
    elif started:
        ray.init(address=address)
    try:
        yield ray
    finally:
        if started:
            ray.shutdown()


def _run_ray(fn, seeds, workers: int | None, address: str, retry: _Retries, deliver) -> None:
    """Submit one Ray task per seed, at most `workers` in flight; a task whose worker died is
    submitted again (`retry`), and the task's single result is what counts."""
    with ray_session(address, workers) as ray:
        task = ray.remote(num_cpus=1, max_retries=0)(_call)
        limit = workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
        queue, in_flight = deque(seeds), {}
        try:
            while queue or in_flight:
                while queue and len(in_flight) < limit:
                    seed = queue.popleft()
                    in_flight[task.remote(fn, seed)] = seed
                ready, _ = ray.wait(list(in_flight), num_returns=1)
                seed = in_flight.pop(ready[0])
                try:
                    result = ray.get(ready[0])
                except (ray.exceptions.WorkerCrashedError, ray.exceptions.NodeDiedError):  # its worker or node died
                    queue.extendleft(retry.died([seed]))
                    continue
                deliver(seed, result)
        finally:
            for ref in in_flight:
                ray.cancel(ref)
