"""The library's log records beside progress bars: written above the bars rather than through them, and handed
from worker processes (:func:`spawn_pool`) to the process that draws the bars.

The library logs under the ``grasprefine`` logger (MuJoCo's warnings under ``grasprefine.mujoco``) and
configures no handler of its own outside these blocks: an application's logging configuration decides the rest.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import sys
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from logging.handlers import QueueHandler
from queue import Empty
from typing import Any, TextIO

LOGGER = "grasprefine"
"""The logger the library's records go to, and its children's."""


class _AboveBars(logging.Handler):
    """Writes each record with ``tqdm.write`` on ``stream``: the bars drawn there are cleared, the line written,
    the bars drawn again below it."""

    def __init__(self, stream: TextIO, level: int = logging.NOTSET) -> None:
        super().__init__(level)
        self.stream = stream

    def emit(self, record: logging.LogRecord) -> None:
        from tqdm import tqdm

        try:
            tqdm.write(self.format(record), file=self.stream)
        except Exception:  # as logging.StreamHandler: a broken stream never stops the work
            self.handleError(record)


def _is_console(handler: logging.Handler) -> bool:
    return isinstance(handler, logging.StreamHandler) and handler.stream in (sys.stdout, sys.stderr)


def _above_bars_like(handler: logging.StreamHandler) -> _AboveBars:
    """A handler that writes what ``handler`` would (its level, format and filters) above the bars."""
    swapped = _AboveBars(handler.stream, handler.level)
    swapped.setFormatter(handler.formatter)
    for record_filter in handler.filters:
        swapped.addFilter(record_filter)
    return swapped


@contextlib.contextmanager
def above_bars() -> Iterator[None]:
    """While the block draws progress bars, write the log records that would reach the terminal above them.

    With no handler configured, where Python's last resort writes WARNING and above to stderr, a handler does so
    in its place on the ``grasprefine`` logger; where the root logger has console handlers (an application's
    ``logging.basicConfig``), each is swapped for one with its level, format and filters. Other handlers (a log
    file) are left as they are. Everything is put back when the block ends.
    """
    library, root = logging.getLogger(LOGGER), logging.getLogger()
    if not root.handlers and not library.handlers:
        handler = _AboveBars(sys.stderr, logging.WARNING)  # the last resort's stream and level
        library.addHandler(handler)
        try:
            yield
        finally:
            library.removeHandler(handler)
        return
    original = root.handlers
    root.handlers = [_above_bars_like(h) if _is_console(h) else h for h in original]
    try:
        yield
    finally:
        root.handlers = original


def forward_to(queue: Any) -> None:
    """In a worker process: hand every record of the ``grasprefine`` loggers to ``queue`` (a multiprocessing
    queue the parent reads with :func:`received_from`) instead of writing it here, where it would cross the
    parent's bars. Records below WARNING are not made (the worker's logging is not configured)."""
    library = logging.getLogger(LOGGER)
    library.handlers = [QueueHandler(queue)]
    library.propagate = False


RELAY_POLL_S = 0.1
"""How often the relay of :func:`received_from` looks whether its block has ended, seconds."""
RELAY_JOIN_S = 5.0
"""How long the end of the block waits for the relay to hand on the last records, seconds (it stops sooner
when the queue is empty; the wait is bounded so that a worker killed mid-write cannot hang the caller)."""


@contextlib.contextmanager
def received_from(queue: Any) -> Iterator[None]:
    """While the block runs, log the records that workers hand to ``queue`` (:func:`forward_to`) as if they
    were logged in this process: under their loggers, through this process's handlers (so above its bars).

    A thread relays them; it only reads the queue (no sentinel is written to stop it), so a worker that died
    holding the queue's write lock cannot block the end of the block, which waits at most
    :data:`RELAY_JOIN_S` for it (records still on their way then are written after the block, or lost at exit).
    """
    ended = threading.Event()

    def relay() -> None:
        while True:
            try:
                record = queue.get(timeout=RELAY_POLL_S)
            except Empty:
                if ended.is_set():
                    return
                continue
            except Exception:  # the queue closed or broke under it (a worker killed mid-write): stop relaying
                return
            try:
                logging.getLogger(record.name).handle(record)
            except Exception:  # a handler's failure loses that record, never the relay
                continue

    thread = threading.Thread(target=relay, name="grasprefine-log-relay", daemon=True)
    thread.start()
    try:
        yield
    finally:
        ended.set()
        thread.join(RELAY_JOIN_S)


def _start_worker(queue: Any, initializer: Callable[..., None] | None, initargs: tuple[Any, ...]) -> None:
    forward_to(queue)
    if initializer is not None:
        initializer(*initargs)


@contextlib.contextmanager
def spawn_pool(
    workers: int, initializer: Callable[..., None] | None = None, initargs: tuple[Any, ...] = ()
) -> Iterator[ProcessPoolExecutor]:
    """A pool of ``workers`` fresh processes (``spawn``, not ``fork``: this process may hold a GL context, which
    forked children can deadlock on) whose log records are logged in this process (:func:`received_from`);
    ``initializer(*initargs)`` runs in each worker after that is arranged (a module-level function: it is
    pickled). Where the block ends early (an error, a closed generator, Ctrl-C), the jobs not yet started are
    cancelled rather than run."""
    context = multiprocessing.get_context("spawn")
    queue = context.Queue()
    with (
        received_from(queue),
        ProcessPoolExecutor(
            workers, mp_context=context, initializer=_start_worker, initargs=(queue, initializer, initargs)
        ) as pool,
    ):
        try:
            yield pool
        except BaseException:
            pool.shutdown(wait=True, cancel_futures=True)
            raise


__all__ = ["LOGGER", "above_bars", "forward_to", "received_from", "spawn_pool"]
