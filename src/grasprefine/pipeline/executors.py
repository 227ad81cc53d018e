"""Where the per-object tasks run: a local process pool (default) or a Ray cluster.

Both yield records as objects finish, in any order; the caller stores each at once. Each local worker is a
fresh process (``spawn``), with its own MuJoCo models and GL context; its log records (MuJoCo's warnings) are
logged in the run's process, above its progress bars. Ray's workers keep theirs (``log_to_driver=False``).
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Generator, Iterator, Sequence
from concurrent.futures import as_completed
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from grasprefine.evaluation import ObjectClass
from grasprefine.logs import spawn_pool
from grasprefine.pipeline.config import RunConfig
from grasprefine.pipeline.tasks import process_object
from grasprefine.store import ObjectRecord

Job = tuple[int, str]
"""(position in the run's object list, object name)."""


Task = Callable[[int, str, RunConfig], ObjectRecord]
"""The per-object task: (position, name, configuration) → record."""

_started: Any = None
"""In a worker process: the queue that announces each job as it starts (see :class:`LocalExecutor`)."""


def _announce_to(queue: Any) -> None:
    global _started
    _started = queue


def _announced(task: Task, position: int, name: str, config: RunConfig) -> ObjectRecord:
    _started.put(position)
    return task(position, name, config)


def crash_record(position: int, name: str) -> ObjectRecord:
    """The record of an object whose worker process died (a crash in native code such as the physics)."""
    return ObjectRecord(name, position, ObjectClass.ERROR, "worker process died on this object (native crash)")


class LocalExecutor:
    """One worker process per core (or ``workers``); ``workers=1`` runs in this process.

    A worker that dies hard (a segfault in native code) breaks the pool; the objects that had started then are
    re-run one at a time in a fresh single-worker pool, so the one that kills its worker is recorded as an error
    and every other object still runs.
    """

    def __init__(self, workers: int | None = None, task: Task = process_object) -> None:
        self.workers = max(1, workers or os.cpu_count() or 1)
        self.task = task

    def run(self, jobs: Sequence[Job], config: RunConfig) -> Iterator[ObjectRecord]:
        """Records of ``jobs`` as they finish."""
        if self.workers == 1 or len(jobs) <= 1:
            for position, name in jobs:
                yield self.task(position, name, config)
            return
        pending = list(jobs)
        while pending:
            suspects, rest = yield from self._pool(pending, config, self.workers)
            if rest and not suspects and len(rest) == len(pending):
                raise RuntimeError("the worker processes died before starting any object")
            pending = rest
            for job in suspects:  # alone, so a crash names its object
                crashed, unstarted = yield from self._pool([job], config, 1)
                if crashed or unstarted:
                    yield crash_record(*job)

    def _pool(
        self, jobs: list[Job], config: RunConfig, workers: int
    ) -> Generator[ObjectRecord, None, tuple[list[Job], list[Job]]]:
        """Run ``jobs`` in a fresh pool; returns (jobs started when the pool broke, jobs never started)."""
        started = multiprocessing.get_context("spawn").SimpleQueue()
        by_position = dict(jobs)
        unfinished = set(by_position)
        began: set[int] = set()

        def drain() -> None:  # read the announcements as they come, so the pipe never fills
            while not started.empty():
                began.add(started.get())

        with spawn_pool(min(workers, len(jobs)), _announce_to, (started,)) as pool:
            futures = {pool.submit(_announced, self.task, p, n, config): p for p, n in jobs}
            try:
                for future in as_completed(futures):
                    record = future.result()
                    unfinished.discard(futures[future])
                    drain()
                    yield record
            except BrokenProcessPool:
                drain()
                suspects = [(p, by_position[p]) for p in sorted(unfinished & began)]
                return suspects, [(p, by_position[p]) for p in sorted(unfinished - began)]
        return [], []


class RayExecutor:
    """The same tasks on a Ray cluster (``address``; None starts a local Ray).

    Ray runs each task in a worker process and does not retry it; a task whose worker dies is recorded as an
    error of its object (:func:`crash_record`), and the run goes on.
    """

    def __init__(self, address: str | None = None, workers: int | None = None) -> None:
        try:
            import ray
        except ImportError as error:
            raise RuntimeError(
                "the Ray executor needs Ray: pip install 'grasprefine[ray]' (or pip install ray)"
            ) from error
        self._ray = ray
        if not ray.is_initialized():
            kwargs = {"address": address} if address else {"num_cpus": workers or os.cpu_count()}
            ray.init(include_dashboard=False, log_to_driver=False, **kwargs)
        self._task = ray.remote(num_cpus=1, max_retries=0)(process_object)

    def run(self, jobs: Sequence[Job], config: RunConfig) -> Iterator[ObjectRecord]:
        """Records of ``jobs`` as they finish on the cluster."""
        ray = self._ray
        config_ref = ray.put(config)
        jobs_of = {self._task.remote(position, name, config_ref): (position, name) for position, name in jobs}
        pending = list(jobs_of)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            try:
                yield ray.get(done[0])
            except ray.exceptions.WorkerCrashedError:
                yield crash_record(*jobs_of[done[0]])

    def shutdown(self) -> None:
        """Disconnect from (or stop the local) Ray."""
        self._ray.shutdown()


EXECUTORS = {"local": "a process pool on this machine", "ray": "a Ray cluster (--ray-address, or a local Ray)"}
"""The executors by name, with what they run on."""


def make_executor(name: str, workers: int | None = None, address: str | None = None) -> LocalExecutor | RayExecutor:
    """The executor ``name`` (see :data:`EXECUTORS`) with ``workers`` processes."""
    if name == "local":
        return LocalExecutor(workers)
    if name == "ray":
        return RayExecutor(address, workers)
    raise ValueError(f"unknown executor {name!r}; choose one of {', '.join(EXECUTORS)}")
