"""PyTorch's CPU threads for the span of a refiner's search."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator


@contextlib.contextmanager
def torch_threads(count: int) -> Iterator[None]:
    """Run the block with ``count`` PyTorch CPU threads, then restore the previous setting.

    A refiner's network is small: one thread per process is fastest once parallel workers fill the cores
    (``docs/benchmarks.md``), and the results do not depend on the machine's core count.
    """
    import torch

    if count < 1:
        raise ValueError(f"torch threads must be at least 1, got {count}")
    previous = torch.get_num_threads()
    torch.set_num_threads(count)
    try:
        yield
    finally:
        torch.set_num_threads(previous)
