"""Labeller time per 640×480 overhead image, alone in one process (no simulation beside it).

    python benchmarks/labeler_speed.py --objects 20 --repeats 5

Labels the images of urdfs:0, 2, 4, … (``--objects`` of them) ``--repeats`` times each; prints the median and
the maximum, in milliseconds.
"""

from __future__ import annotations

import argparse
import statistics
import time

from grasprefine.evaluation import label_simulator_image
from grasprefine.sim import GraspSimulator


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--objects", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    times = []
    for index in range(0, 2 * args.objects, 2):
        sim = GraspSimulator(f"urdfs:{index}")
        for _ in range(args.repeats):
            started = time.perf_counter()
            label_simulator_image(sim)
            times.append(time.perf_counter() - started)
    print(f"{len(times)} labellings: median {1000 * statistics.median(times):.1f} ms, max {1000 * max(times):.1f} ms")


if __name__ == "__main__":
    main()
