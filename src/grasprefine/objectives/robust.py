"""The robust objective: a grasp succeeds when it holds in ``p* = 0.9`` of the :class:`UncertaintyModel`'s samples.

``p(g)`` is the fraction of uncertainty samples in which grasp ``g`` succeeds, reported with its Wilson
interval and the mean trial score over the samples. :func:`estimate_robust` draws samples in batches and stops
as soon as the interval lies wholly on one side of the target ``p*`` (or ``max_samples`` is reached), so a
clearly good or clearly bad grasp costs few trials; the grasp is a robust success when the point estimate
reaches ``p*``. Sample ``i`` of ``seed`` is the same for every grasp and every call, so a sequential estimate
over ``n`` samples equals the fixed-size estimate over the first ``n``, and samples are cached one by one
(:class:`SampleCache`). :func:`verify_robust` draws fresh samples from :data:`VERIFICATION_FIRST_SAMPLE` on,
never used by a search. :class:`RobustObjective` judges, rewards (the mean score over the samples), stops (a
confident robust success, confirmed on fresh samples), centres (:mod:`grasprefine.objectives.centre`) and verifies
by it. ``docs/robust.md`` explains the rule and its costs.

>>> engine = make_engine("box:0.04x0.04x0.04")                  # doctest: +SKIP
>>> estimate_robust(engine, GraspRect(320, 240, 0, 70)).to_dict()  # doctest: +SKIP
{'samples': 35, 'successes': 35, 'p': 1.0, 'ci': [0.901, 1.0], 'mean_score': 0.99, 'decision': 'accept', ...}
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any, ClassVar

import numpy as np

from grasprefine.keyed_cache import KeyedCache
from grasprefine.lattice import GraspLattice
from grasprefine.objectives.base import Finish, Judged, Judgement, TrialContext
from grasprefine.objectives.centre import centre
from grasprefine.objectives.paper import cache_key
from grasprefine.sim.config import UncertaintyModel
from grasprefine.sim.engine import Engine
from grasprefine.sim.trial import Perturbation
from grasprefine.stats import wilson_interval, z_score
from grasprefine.types import GraspRect, Outcome, TrialResult, WorldGrasp

VERIFICATION_FIRST_SAMPLE = 1_000_000
"""Verification samples are numbered from here on; a search uses samples ``0 … max_samples - 1``."""
CHECK_FIRST_SAMPLE = 2_000_000
"""The ``robustness`` check of a ``robust`` run numbers its samples from here on, so that it never scores a
grasp on the samples its search or its verification chose it on."""
CONFIRMATION_FIRST_SAMPLE = 3_000_000
"""Confirmations (:attr:`RobustConfig.confirm`) number their samples from here on: a grasp's own block of
``max_samples`` (:func:`confirmation_first_sample`)."""
CONFIRMATION_BLOCKS = 2**32
"""Confirmation blocks a grasp's key is hashed into."""


class Decision(StrEnum):
    """What the samples so far say about ``p(g) ≥ p*``."""

    ACCEPT = "accept"
    """The interval's lower bound reaches ``p*``."""
    REJECT = "reject"
    """The interval's upper bound is below ``p*``."""
    UNDECIDED = "undecided"
    """The interval contains ``p*`` (or fewer than ``min_samples`` samples were drawn)."""


@dataclass(frozen=True)
class RobustConfig:
    """How robust success is estimated and decided.

    The decision rule: after at least ``min_samples`` samples, and then after every ``batch`` more, stop with
    ``accept`` when the Wilson lower bound is at least ``target_p``, with ``reject`` when the upper bound is
    below it, and otherwise go on up to ``max_samples`` (``undecided``). Whatever the stop, the grasp is a
    robust success when the point estimate ``successes / samples`` is at least ``target_p``; an early stop
    never contradicts that (the interval contains the estimate). With the defaults, a grasp of true ``p``
    0.8 is judged a robust success 4.6 % of the time, 0.9: 60 %, 0.95: 95 %, 0.98: 99.9 %; a miss costs 10
    samples, a perfect grasp 35 (``benchmarks/robust_cost.py``). An ``accept`` (what a refinement's stop rule
    asks) needs no failure in at least 35 samples: probability ``p**35`` (0.95: 17 %, 0.98: 49 %).

    Attributes:
        target_p: ``p*``, the robust success a grasp must reach (0.9: nine in ten uncertain executions hold).
        max_samples: ``K``, the most samples of one estimate. Below 35 (at the default ``target_p`` and
            ``confidence``) no estimate can end in ``accept``, so a refinement never meets its stop rule and
            spends its whole budget.
        min_samples: no decision before this many samples (a single unlucky first batch of 5 would reject a
            grasp of p = 0.95 2 % of the time).
        batch: samples drawn between two looks at the interval (they run in parallel threads).
        confidence: two-sided confidence of the Wilson interval.
        verify_samples: ``K_v``, fresh samples of a verification (:func:`verify_robust`).
        centre_budget: simulated samples a refinement may spend after its stop rule fires, centring the best
            grasp (``docs/refinement.md``; after a refiner that ``finishes``: not the learned refiner's search
            by default); 0 turns the centre phase off.
        centre_samples: the fixed number of samples (the first ones, so mostly cached) of each estimate of the
            centre phase, so that its estimates are comparable.
        confirm: in a refinement, a grasp that is a robust success on the search's samples is estimated again on
            its own block of fresh samples (:func:`confirmation_first_sample`), and that estimate is the one the
            search sees (success, reward, stop rule); the grasp the centre phase ends on is confirmed the same
            way. A search compares hundreds of grasps on the same samples and would otherwise stop on one that
            was lucky on them (``docs/refinement.md``).
        uncertainty: what a sample perturbs.
    """

    target_p: float = 0.9
    max_samples: int = 50
    min_samples: int = 10
    batch: int = 5
    confidence: float = 0.95
    verify_samples: int = 50
    centre_budget: int = 600
    centre_samples: int = 20
    confirm: bool = True
    uncertainty: UncertaintyModel = field(default_factory=UncertaintyModel)

    def __post_init__(self) -> None:
        if not 0.0 < self.target_p <= 1.0:
            raise ValueError(f"target_p must be in (0, 1], got {self.target_p}")
        if not 1 <= self.min_samples <= self.max_samples:
            raise ValueError(f"need 1 <= min_samples <= max_samples, got {self.min_samples}, {self.max_samples}")
        if self.max_samples > VERIFICATION_FIRST_SAMPLE:
            raise ValueError(f"max_samples must not reach the verification samples ({VERIFICATION_FIRST_SAMPLE})")
        if self.batch < 1 or self.verify_samples < 1:
            raise ValueError(f"batch and verify_samples must be at least 1, got {self.batch}, {self.verify_samples}")
        if self.centre_budget < 0 or not 1 <= self.centre_samples <= VERIFICATION_FIRST_SAMPLE:
            raise ValueError(
                f"need centre_budget >= 0 and 1 <= centre_samples below the verification samples, got "
                f"{self.centre_budget}, {self.centre_samples}"
            )
        z_score(self.confidence)  # validates the confidence

    @property
    def max_evaluation_samples(self) -> int:
        """The most samples one refinement evaluation can simulate: an estimate and, with ``confirm``, its
        confirmation."""
        return self.max_samples * (2 if self.confirm else 1)

    @property
    def z(self) -> float:
        """The normal quantile of ``confidence``."""
        return z_score(self.confidence)

    def decide(self, successes: int, samples: int) -> Decision:
        """The decision after ``successes`` of ``samples``."""
        if samples < self.min_samples:
            return Decision.UNDECIDED
        low, high = wilson_interval(successes, samples, self.z)
        if low >= self.target_p:
            return Decision.ACCEPT
        if high < self.target_p:
            return Decision.REJECT
        return Decision.UNDECIDED


@dataclass(frozen=True)
class RobustEstimate:
    """The robust success of one grasp over samples ``first_sample … first_sample + samples - 1``.

    Attributes:
        rect: the grasp.
        world: the world grasp it maps to.
        first_sample: index of the first sample.
        trials: one result per sample, in sample order.
        config: the settings of the estimate.
        simulated: samples this estimate simulated, the others coming from the cache (what a trial budget
            counts); not part of the estimate's value, so a cached estimate equals a fresh one.
    """

    rect: GraspRect
    world: WorldGrasp
    first_sample: int
    trials: tuple[TrialResult, ...]
    config: RobustConfig
    simulated: int = field(default=0, compare=False)

    @property
    def samples(self) -> int:
        """Samples drawn."""
        return len(self.trials)

    @property
    def successes(self) -> int:
        """Samples in which the grasp succeeded."""
        return sum(t.success for t in self.trials)

    @property
    def p(self) -> float:
        """Point estimate of the robust success (0 with no samples)."""
        return self.successes / self.samples if self.trials else 0.0

    @property
    def ci(self) -> tuple[float, float]:
        """Wilson interval of ``p`` at the configured confidence."""
        return wilson_interval(self.successes, self.samples, self.config.z)

    @property
    def mean_score(self) -> float:
        """Mean trial score (paper eq. 1) over the samples, -1 with none: the refinement reward."""
        return float(np.mean([t.score for t in self.trials])) if self.trials else -1.0

    @property
    def score(self) -> float:
        """``mean_score`` under the name :class:`~grasprefine.types.GraspResult` gives it: an estimate reads like
        a grasp result (``rect``, ``world``, ``trials``, ``success``, ``score``) wherever one is ranked."""
        return self.mean_score

    @property
    def decision(self) -> Decision:
        """What the interval says about ``p ≥ target_p``."""
        return self.config.decide(self.successes, self.samples)

    @property
    def success(self) -> bool:
        """Robust success: the point estimate reaches ``target_p``."""
        return bool(self.trials) and self.p >= self.config.target_p

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (the ``"robust"`` entry of ``grasprefine grasp --robust K --json``)."""
        return {
            "samples": self.samples,
            "successes": self.successes,
            "p": self.p,
            "ci": list(self.ci),
            "mean_score": self.mean_score,
            "decision": str(self.decision),
            "success": self.success,
            "target_p": self.config.target_p,
            "first_sample": self.first_sample,
        }


class SampleCache(KeyedCache[TrialResult]):
    """Robust samples by key, in memory, backed by an SQLite file when ``path`` is given.

    A key is (object, rectangle at full float precision, simulator-settings digest, uncertainty-model digest,
    seed, sample index); a cached answer is the complete trial result, equal to a fresh simulation's. Counts
    ``hits`` and ``misses`` of :meth:`get`.
    """

    table = "robust_samples"

    @staticmethod
    def key(sim: Engine, rect: GraspRect, model: UncertaintyModel, seed: int, sample: int) -> str:
        """The key of sample ``sample`` of ``rect`` on ``sim``'s object."""
        rect_repr = [repr(v) for v in rect.as_tuple()]
        return json.dumps([sim.name, rect_repr, sim.config.digest, model.digest, seed, sample])

    @staticmethod
    def encode(value: TrialResult) -> str:
        """The trial result as a JSON record."""
        return json.dumps(dataclasses.asdict(value))

    @staticmethod
    def decode(record: str) -> TrialResult:
        """The trial result of :meth:`encode`, equal to the original."""
        data = json.loads(record)
        return TrialResult(**{**data, "outcome": Outcome(data["outcome"])})


def estimate_robust(
    sim: Engine,
    rect: GraspRect,
    config: RobustConfig | None = None,
    seed: int = 0,
    sample_offset: int = 0,
    *,
    sequential: bool = True,
    cache: SampleCache | None = None,
    workers: int | None = None,
) -> RobustEstimate:
    """The robust success of ``rect`` over samples from ``sample_offset`` on.

    Sequentially (the default), samples are drawn ``batch`` at a time and drawing stops once
    :meth:`RobustConfig.decide` decides or ``max_samples`` are drawn; with ``sequential=False`` all
    ``max_samples`` are drawn. Either way sample ``i`` meets :meth:`Perturbation.draw_robust` of
    ``(seed, i)``, so the two agree on every common prefix. Samples in ``cache`` are not simulated again; new
    ones are stored there. ``workers`` threads run a batch (default: one per core).
    """
    config = config or RobustConfig()
    world = sim.to_world(rect)
    trials: list[TrialResult] = []
    simulated = 0
    end = sample_offset + config.max_samples
    while len(trials) < config.max_samples:
        start = sample_offset + len(trials)
        if not sequential:
            stop = end
        elif not trials:
            stop = min(end, sample_offset + max(config.min_samples, config.batch))
        else:
            stop = min(end, start + config.batch)
        results, new = _samples(sim, rect, world, config.uncertainty, seed, range(start, stop), cache, workers)
        trials += results
        simulated += new
        if sequential and config.decide(sum(t.success for t in trials), len(trials)) != Decision.UNDECIDED:
            break
    return RobustEstimate(rect, world, sample_offset, tuple(trials), config, simulated)


def confirmation_first_sample(rect: GraspRect, max_samples: int) -> int:
    """The first sample of ``rect``'s confirmation block: one of :data:`CONFIRMATION_BLOCKS` blocks of
    ``max_samples`` from :data:`CONFIRMATION_FIRST_SAMPLE` on, chosen by a hash of the rectangle at full
    precision, so that a grasp's confirmation is the same whenever and by whichever search it is asked for,
    and different grasps meet (almost always) different samples."""
    digest = hashlib.sha256(json.dumps([repr(v) for v in rect.as_tuple()]).encode()).digest()
    return CONFIRMATION_FIRST_SAMPLE + int.from_bytes(digest[:4], "big") % CONFIRMATION_BLOCKS * max_samples


def verify_robust(
    sim: Engine,
    rect: GraspRect,
    config: RobustConfig | None = None,
    seed: int = 0,
    *,
    cache: SampleCache | None = None,
    workers: int | None = None,
) -> RobustEstimate:
    """``verify_samples`` fresh samples of ``rect`` (numbered from :data:`VERIFICATION_FIRST_SAMPLE`, never
    drawn by a search), all of them drawn: the verification of a grasp found under the robust objective.

    The estimate's settings are ``config`` with ``max_samples`` and ``min_samples`` set to ``verify_samples``.
    """
    config = config or RobustConfig()
    fixed = dataclasses.replace(config, max_samples=config.verify_samples, min_samples=config.verify_samples)
    return estimate_robust(
        sim, rect, fixed, seed, VERIFICATION_FIRST_SAMPLE, sequential=False, cache=cache, workers=workers
    )


def _samples(
    sim: Engine,
    rect: GraspRect,
    world: WorldGrasp,
    model: UncertaintyModel,
    seed: int,
    indices: range,
    cache: SampleCache | None,
    workers: int | None,
) -> tuple[list[TrialResult], int]:
    """Results of samples ``indices`` of ``rect`` (from the cache where it has them, else simulated) and how
    many were simulated."""
    keys = [SampleCache.key(sim, rect, model, seed, i) for i in indices]
    found = [cache.get(key) for key in keys] if cache is not None else [None] * len(keys)
    missing = [i for i, result in zip(indices, found, strict=True) if result is None]
    perturbations = [Perturbation.draw_robust(model, seed, i) for i in missing]
    simulated = dict(zip(missing, sim.execute_batch([(world, p) for p in perturbations], workers), strict=True))
    results = []
    for i, key, result in zip(indices, keys, found, strict=True):
        if result is None:
            result = dataclasses.replace(simulated[i], seed=seed)
            if cache is not None:
                cache.put(key, result)
        results.append(result)
    return results, len(missing)


@dataclass
class RobustCache:
    """What a robust objective remembers across the evaluations of one object.

    Attributes:
        samples: the uncertainty samples simulated so far (cached samples are free).
        estimates: the estimate a refinement evaluation settled on, per grasp (its confirmation when confirmed).
        confirmations: confirmation estimates made so far.
    """

    samples: SampleCache = field(default_factory=SampleCache)
    estimates: dict[str, RobustEstimate] = field(default_factory=dict)
    confirmations: int = 0


@dataclass(frozen=True)
class RobustObjective:
    """Robust success as the objective (see the module docstring and ``docs/refinement.md``).

    Budget: a new grasp costs the samples its sequential estimate simulated plus, when it is a robust success,
    those of its confirmation (``config.confirm``), and is evaluated only while the budget holds
    ``config.max_evaluation_samples`` more.

    Attributes:
        config: the estimator, confirmation, centre phase and verification settings.
    """

    name: ClassVar[str] = "robust"
    meaning: ClassVar[str] = "robust success under the uncertainty model (docs/robust.md)"
    first_success: ClassVar[str] = "a robust success (on its confirmation samples where the search confirms)"
    candidate_judging: ClassVar[str | None] = "their robust estimates"
    check_first_sample: ClassVar[int] = CHECK_FIRST_SAMPLE
    default_budget: ClassVar[int] = 1000
    """Uncertainty samples of a search (the centre phase and the verification come on top). At 1,000, CEM
    verified 10 of 10 failed starts on unseen objects in a median of 537.5 search samples and the learned refiner
    9 of 10 in 125 (``docs/benchmarks.md``, "Robust refinement on unseen objects", the centre phase off); at the
    paper's 9,000, one refinement of urdfs:100 in a 300-object run took over 17 minutes."""
    budget_unit: ClassVar[str] = "uncertainty samples"
    default_refiners: ClassVar[tuple[str, ...]] = ("learned",)
    """The learned refiner, the one built for a handful of robust estimates (9 of 10 unseen starts verified in a
    median of 125 search samples). The DQN's episodes need thousands of grasps (a random walk at 1,000 samples);
    CEM, the model-free reference, verified 10 of 10 in a median of 537.5 (``--refiners learned,cem`` compares
    them). Where no model ships for the session's world (the paper world, another gripper or robot), the learned
    refiner warns that its model was trained otherwise."""
    config: RobustConfig = field(default_factory=RobustConfig)

    @property
    def min_budget(self) -> int:
        """An estimate and its confirmation: ``max_samples``, twice with ``confirm``."""
        return self.config.max_evaluation_samples

    def new_cache(self) -> RobustCache:
        """An empty :class:`RobustCache`."""
        return RobustCache()

    def judge(
        self, context: TrialContext, rects: Sequence[GraspRect], cache: RobustCache, budget_left: int | None
    ) -> list[Judged]:
        """One sequential estimate after another (each batch of samples on the threads), a success confirmed on
        its own fresh samples (with ``confirm`` and the context's); a grasp estimated before is free."""
        engine, config = context.engine, self.config
        confirm = config.confirm and context.confirm
        room = config.max_evaluation_samples if confirm else config.max_samples
        judged = []
        for rect in rects:
            key = cache_key(engine.name, rect, config.max_samples, context.seed, 0, engine.config.digest)
            known = cache.estimates.get(key)
            if known is not None:
                judged.append(Judged(known, 0))
                continue
            if budget_left is not None and budget_left < room:
                break
            estimate = estimate_robust(engine, rect, config, context.seed, cache=cache.samples, workers=context.workers)
            simulated = estimate.simulated
            if estimate.success and confirm:
                estimate = self.confirmation(context, rect, cache)
                simulated += estimate.simulated
            cache.estimates[key] = estimate
            if budget_left is not None:
                budget_left -= simulated
            judged.append(Judged(estimate, simulated))
        return judged

    def confirmation(self, context: TrialContext, rect: GraspRect, cache: RobustCache) -> RobustEstimate:
        """The sequential estimate of ``rect`` on its confirmation block (fresh samples, the same whoever asks),
        through the sample cache; counted in ``cache.confirmations`` (the caller accounts for ``simulated``)."""
        cache.confirmations += 1
        first = confirmation_first_sample(rect, self.config.max_samples)
        return estimate_robust(
            context.engine, rect, self.config, context.seed, first, cache=cache.samples, workers=context.workers
        )

    def fixed_estimate(
        self, context: TrialContext, rect: GraspRect, samples: int, cache: RobustCache
    ) -> RobustEstimate:
        """The estimate of ``rect`` over exactly the first ``samples`` samples (all drawn, comparable between
        grasps), through the sample cache (the caller accounts for ``simulated``)."""
        config = dataclasses.replace(
            self.config, max_samples=samples, min_samples=min(samples, self.config.min_samples)
        )
        return estimate_robust(
            context.engine, rect, config, context.seed, sequential=False, cache=cache.samples, workers=context.workers
        )

    def screen(
        self,
        context: TrialContext,
        rects: Sequence[GraspRect],
        samples: int,
        cache: RobustCache,
        budget_left: int | None,
    ) -> list[Judged]:
        """Each grasp's estimate on its first ``samples`` samples (:meth:`fixed_estimate`), through the sample
        cache: a search's later estimate of the grasp draws them again for free."""
        looks = []
        for rect in rects:
            if budget_left is not None and budget_left < samples:
                break
            estimate = self.fixed_estimate(context, rect, samples, cache)
            if budget_left is not None:
                budget_left -= estimate.simulated
            looks.append(Judged(estimate, estimate.simulated))
        return looks

    def judge_candidates(self, context: TrialContext, results: Sequence[Any]) -> tuple[RobustEstimate, ...]:
        """Each candidate's sequential estimate (samples ``0 …``), on a sample cache of its own."""
        samples = SampleCache()
        return tuple(
            estimate_robust(context.engine, r.rect, self.config, context.seed, cache=samples, workers=context.workers)
            for r in results
        )

    def rank(self, judgement: Judgement) -> tuple[bool, bool, float]:
        """A robust success beats any grasp that is not; then a confident one (an ``accept`` decision) beats one
        that is not; then the mean score over the samples."""
        return (judgement.success, self.meets_stop(judgement), judgement.score)

    def meets_stop(self, judgement: Judgement) -> bool:
        """A *confident* robust success, the ``accept`` decision (the Wilson lower bound reaches ``p*``: with the
        defaults, no failure in at least 35 samples). Stopping on the point estimate alone ends searches on
        grasps whose true ``p`` is just below ``p*`` as often as just above it: in a 300-object run 5 of 11 DQN
        searches stopped on grasps holding 72–88 % of 50 fresh samples."""
        return isinstance(judgement, RobustEstimate) and judgement.decision is Decision.ACCEPT

    def finish(self, context: TrialContext, lattice: GraspLattice, best: Judgement, cache: RobustCache) -> Finish:
        """The centre phase (:func:`grasprefine.objectives.centre.centre`), unless ``centre_budget`` is 0."""
        if self.config.centre_budget <= 0:
            return Finish(best)
        centred = centre(self, context, lattice, best, cache)
        return Finish(centred.best, centred.trials_used, centred.kept_moves)

    def verify(self, context: TrialContext, rect: GraspRect, cache: RobustCache) -> RobustEstimate:
        """``verify_samples`` fresh samples (:func:`verify_robust`)."""
        return verify_robust(
            context.engine, rect, self.config, context.seed, cache=cache.samples, workers=context.workers
        )

    def candidate_columns(self, judgement: Judgement | None) -> dict[str, Any]:
        """The candidate's sequential estimate: ``robust_samples``, ``robust_successes``, ``robust_p``,
        ``robust_mean_score``."""
        if not isinstance(judgement, RobustEstimate):
            return {}
        return {
            "robust_samples": judgement.samples,
            "robust_successes": judgement.successes,
            "robust_p": judgement.p,
            "robust_mean_score": judgement.mean_score,
        }

    def verification_columns(self, judgement: Judgement) -> dict[str, Any]:
        """The fresh samples: ``verify_samples``, ``verify_successes``, ``verify_p``, ``verify_ci_low``,
        ``verify_ci_high`` (the Wilson interval at ``config.confidence``, 95 % by default)."""
        if not isinstance(judgement, RobustEstimate):
            return {}
        low, high = judgement.ci
        return {
            "verify_samples": judgement.samples,
            "verify_successes": judgement.successes,
            "verify_p": judgement.p,
            "verify_ci_low": low,
            "verify_ci_high": high,
        }

    def describe(self, judgement: Judgement) -> str:
        """Successes of samples and the robust success ``p``."""
        return f"{sum(t.success for t in judgement.trials)}/{len(judgement.trials)} samples, p {judgement.p:.2f}"

    @property
    def stop_rule(self) -> str:
        """The stop rule in words."""
        decided_by = (
            "its confirmation, or of its search estimate where the refiner asks for no confirmation"
            if self.config.confirm
            else "its search estimate"
        )
        return (
            f"a confident robust success (the accept decision of {decided_by}: Wilson lower bound at least "
            f"p* = {self.config.target_p})"
        )
