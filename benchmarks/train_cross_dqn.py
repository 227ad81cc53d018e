"""The recipe of the shipped cross-object DQN: Algorithm 1 over episodes on urdfs training objects.

    python benchmarks/train_cross_dqn.py --world realistic --objects 150 --episodes 300 --workers 2 \\
        --out out/cross-dqn --install

Trains :func:`~grasprefine.agents.cross_dqn_training.train_cross_dqn` on urdfs FIRST…FIRST+N−1 (``--first``,
``--objects``; within the training split: no validation or test object), continuing ``--init``'s training
where one is given, in ``--world``'s default settings, on the encoder of the grasp-quality model shipped
for that world under the robust objective (``--quality`` for another file), seed ``--seed``. Writes to
``--out``: ``model.pt``, ``training.json`` (the record, one line per episode) and ``curves.png`` (episode
return, simulated trials or samples per episode, TD loss, ε, each over 50 episodes).
``--install`` copies the model into the package (:data:`~grasprefine.agents.q_model.SHIPPED_Q_MODELS`).
"""

from __future__ import annotations

import argparse
import json
import shutil
import time
from pathlib import Path

import numpy as np

from grasprefine.agents.cross_dqn_training import CrossDQNTrainConfig, train_cross_dqn
from grasprefine.agents.q_model import SHIPPED_Q_MODELS, load_q_model, save_q_model, shipped_q_model_path
from grasprefine.learning.dataset import SPLITS
from grasprefine.learning.model import ModelError, shipped_model_path
from grasprefine.sim import SimConfig
from grasprefine.sim.worlds import WORLDS

WINDOW = 50
"""Episodes per point of the curves."""


def write_curves(path: Path, history: list[dict]) -> None:
    """The training curves of ``history`` (one dict per episode) as a 2×2 figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def rolling(key: str) -> tuple[np.ndarray, np.ndarray]:
        values = np.array([np.nan if e[key] is None else float(e[key]) for e in history])
        ends = np.arange(WINDOW, len(values) + 1)
        return ends, np.array([np.nanmean(values[end - WINDOW : end]) for end in ends])

    panels = [
        ("mean_reward", "mean reward of an episode (paper eq. 1)"),
        ("trials", "trials or samples per episode"),
        ("td_loss", "TD loss (mean of the last 50 steps)"),
        ("epsilon", "ε at the episode's start"),
    ]
    figure, axes = plt.subplots(2, 2, figsize=(10, 6.5), layout="constrained")
    for axis, (key, label) in zip(axes.flat, panels, strict=True):
        x, y = rolling(key)
        axis.plot(x, y, color="C0")
        axis.set_xlabel("episode")
        axis.set_ylabel(label, fontsize=9)
        axis.grid(alpha=0.3)
    figure.suptitle(f"cross-object DQN training, {len(history)} episodes (means over {WINDOW} episodes)")
    figure.savefig(path, dpi=110)
    plt.close(figure)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, required=True, help="folder for model.pt, training.json, curves.png")
    parser.add_argument("--world", default="realistic", choices=sorted(WORLDS), help="physics world")
    parser.add_argument("--objects", type=int, default=len(SPLITS["train"]), help="training objects: this many")
    parser.add_argument("--first", type=int, default=0, help="the first training object, urdfs:FIRST")
    parser.add_argument("--init", type=Path, help="a cross-object DQN file whose training to continue")
    parser.add_argument("--episodes", type=int, default=CrossDQNTrainConfig().episodes)
    parser.add_argument("--quality", type=Path, help="grasp-quality model whose encoder is used")
    parser.add_argument("--workers", type=int, default=2, help="processes playing episodes")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--install", action="store_true", help="also copy the model into the package")
    args = parser.parse_args()
    if not (args.objects > 0 and args.first >= 0 and args.first + args.objects <= len(SPLITS["train"])):
        parser.error(f"--first and --objects must stay within the training split, urdfs 0–{len(SPLITS['train']) - 1}")
    if args.install and args.world not in SHIPPED_Q_MODELS:
        parser.error(f"--install: no cross-object DQN file is registered for the {args.world} world; use model_path")
    quality = args.quality or shipped_model_path(args.world, "robust")
    if quality is None or not quality.is_file():
        parser.error(f"no grasp-quality model for the {args.world} world: give --quality (see docs/learned.md)")
    objects = [f"urdfs:{i}" for i in SPLITS["train"][args.first : args.first + args.objects]]
    init = None
    if args.init is not None:
        try:
            init = load_q_model(args.init)
        except ModelError as error:
            parser.error(f"--init {args.init}: {error}")
    config = CrossDQNTrainConfig(episodes=args.episodes)
    began = time.perf_counter()
    model = train_cross_dqn(
        objects, quality, SimConfig(world=args.world), config, seed=args.seed, workers=args.workers, init=init
    )
    seconds = time.perf_counter() - began
    model.training["seconds"] = round(seconds, 1)
    args.out.mkdir(parents=True, exist_ok=True)
    save_q_model(args.out / "model.pt", model)
    (args.out / "training.json").write_text(json.dumps(model.training, indent=1) + "\n")
    write_curves(args.out / "curves.png", model.training["history"])
    history = model.training["history"]
    last = history[-WINDOW:]
    print(
        f"{len(history)} episodes on {model.training['objects']} objects, {model.training['transitions']} transitions "
        f"in {seconds / 60:.1f} min; last {len(last)}: mean reward {np.mean([e['mean_reward'] for e in last]):+.2f}, "
        f"{sum(e['terminated'] for e in last)} ended at the stop rule"
    )
    if args.install:
        target = shipped_q_model_path(args.world, present=False)
        shutil.copyfile(args.out / "model.pt", target)
        print(f"installed as {target}")


if __name__ == "__main__":
    main()
