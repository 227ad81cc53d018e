"""The labeller's candidates of urdfs objects, each tried under several simulator settings (for benchmarks).

Per object the candidates come from one reference setting's image; every setting then tries exactly those
candidates with the paper's 3 seeded trials (seed 0) on one thread, so settings differ only by their physics.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Hashable, Iterator, Mapping
from dataclasses import dataclass

from grasprefine.evaluation import label_simulator_image
from grasprefine.sim import Engine, SimConfig, make_engine
from grasprefine.types import GraspRect, GraspRefineError, GraspResult


@dataclass(frozen=True)
class Swept:
    """One object's candidates and, per setting key, their results and the seconds the trials took."""

    spec: str
    rects: list[GraspRect]
    results: dict[Hashable, list[GraspResult]]
    seconds: dict[Hashable, float]


def candidate_sweep(
    objects: int,
    reference: SimConfig,
    settings: Mapping[Hashable, SimConfig],
    prepare: Callable[[Hashable, Engine], None] | None = None,
) -> Iterator[Swept]:
    """Each of urdfs 0 … ``objects``-1 that fits the gripper and loads, swept over ``settings``; ``prepare`` may
    change each setting's engine before its trials. An object that cannot be loaded is printed and skipped."""
    for index in range(objects):
        spec = f"urdfs:{index}"
        try:
            labelled = make_engine(spec, reference)
            if labelled.exceeds_gripper:
                continue
            rects = [c.rect for c in label_simulator_image(labelled).candidates]
            labelled.close()
            engines = {key: make_engine(spec, config) for key, config in settings.items()}
        except GraspRefineError as error:
            print(f"{spec}: {error}")
            continue
        results, seconds = {}, {}
        for key, engine in engines.items():
            if prepare is not None:
                prepare(key, engine)
            started = time.perf_counter()
            results[key] = engine.evaluate_many(rects, trials=3, seed=0, workers=1, force=True)
            seconds[key] = time.perf_counter() - started
            engine.close()
        yield Swept(spec, rects, results, seconds)
