"""Where the per-object tasks run: a local process pool (default) or a Ray cluster.

Both yield records as objects finish, in any order; the caller stores each at once. Each local worker is a
fresh process (``spawn``), with its own MuJoCo models and GL context.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed

from grasprefine.pipeline.config import RunConfig
from grasprefine.pipeline.tasks import process_object
from grasprefine.store import ObjectRecord

Job = tuple[int, str]
"""(position in the run's object list, object name)."""


class LocalExecutor:
    """One worker process per core (or ``workers``); ``workers=1`` runs in this process."""

    def __init__(self, workers: int | None = None) -> None:
        self.workers = max(1, workers or os.cpu_count() or 1)

    def run(self, jobs: Sequence[Job], config: RunConfig) -> Iterator[ObjectRecord]:
        """Records of ``jobs`` as they finish."""
        if self.workers == 1 or len(jobs) <= 1:
            for position, name in jobs:
                yield process_object(position, name, config)
            return
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(min(self.workers, len(jobs)), mp_context=context) as pool:
            futures = [pool.submit(process_object, position, name, config) for position, name in jobs]
            for future in as_completed(futures):
                yield future.result()


class RayExecutor:
    """The same tasks on a Ray cluster (``address``; None starts a local Ray)."""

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
        self._task = ray.remote(num_cpus=1)(process_object)

    def run(self, jobs: Sequence[Job], config: RunConfig) -> Iterator[ObjectRecord]:
        """Records of ``jobs`` as they finish on the cluster."""
        ray = self._ray
        config_ref = ray.put(config)
        pending = [self._task.remote(position, name, config_ref) for position, name in jobs]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            yield ray.get(done[0])

    def shutdown(self) -> None:
        """Disconnect from (or stop the local) Ray."""
        self._ray.shutdown()
