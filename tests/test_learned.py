"""The learned refiner: training is seeded, the model file round-trips, the shipped model refines the bar, the
refiner keeps the budget rule and warns under other physics, and the environment's crop observation."""

from __future__ import annotations

import dataclasses
import json
import os
import warnings

import numpy as np
import pytest
import torch

from grasprefine.agents import REFINERS, LearnedConfig, LearnedRefiner, RefinementResult, make_refiner, run_refiner
from grasprefine.agents.learned import ObjectiveMismatchWarning, PhysicsMismatchWarning, check_physics
from grasprefine.envs import DEFAULT_OBJECT, DEFAULT_START, EnvConfig, GraspRefineEnv
from grasprefine.learning.config import TrainConfig
from grasprefine.learning.crop import grasp_crop
from grasprefine.learning.dataset import DatasetConfig, build_dataset, load_split
from grasprefine.learning.model import (
    ModelError,
    default_model_path,
    load_model,
    loaded_once,
    save_model,
    shipped_model_path,
)
from grasprefine.learning.training import auc, calibration, flip, train, write_training
from grasprefine.objectives import PaperObjective, RobustObjective
from grasprefine.objectives.robust import RobustConfig
from grasprefine.refinement import Action, RefinementSession
from grasprefine.sim import SimConfig

QUICK = TrainConfig(epochs=2, batch_size=4)


@pytest.fixture(scope="module")
def tiny_data(tmp_path_factory):
    """One training and one validation object, 2 candidates × 3 grasps each."""
    folder = tmp_path_factory.mktemp("learned") / "data"
    config = DatasetConfig(candidates_per_object=2, grasps_per_candidate=3)
    build_dataset(folder, ["urdfs:0", "urdfs:700"], config, seed=0, progress=False)
    return folder


@pytest.fixture(scope="module")
def tiny_model(tiny_data, tmp_path_factory):
    """A model trained for two epochs on :func:`tiny_data`, written to a folder."""
    result = train(tiny_data, QUICK, seed=1, progress=False)
    return result, write_training(result, tmp_path_factory.mktemp("model"))


def test_training_is_reproducible_by_seed_and_validates_on_held_out_objects(tiny_data, tiny_model):
    first, _ = tiny_model
    again = train(tiny_data, QUICK, seed=1, progress=False)
    other = train(tiny_data, QUICK, seed=2, progress=False)
    for key, value in first.model.net.state_dict().items():
        assert torch.equal(value, again.model.net.state_dict()[key])
    assert any(not torch.equal(v, other.model.net.state_dict()[k]) for k, v in first.model.net.state_dict().items())
    assert len(first.history["train_loss"]) == len(first.history["val_loss"]) == 2
    assert np.isfinite(first.history["val_loss"]).all()
    record = first.model.training
    assert record["dataset_objects"] == {"train": 1, "val": 1} and record["grasps"] == {"train": 6, "val": 6}
    assert record["best_epoch"] == int(np.argmin(first.history["val_loss"]))


def test_model_file_round_trips_with_its_curves_and_record(tiny_model):
    result, paths = tiny_model
    assert paths["curves"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    record = json.loads(paths["record"].read_text())
    assert record["settings_digest"] == SimConfig().digest == result.model.settings_digest
    assert record["history"] == result.history
    loaded = load_model(paths["model"])
    assert loaded.settings_digest == SimConfig().digest and loaded.net.crop == result.model.net.crop
    rng = np.random.default_rng(0)
    crops, openings = rng.uniform(0, 0.05, (5, 64, 64)), rng.uniform(0.02, 0.1, 5)
    for a, b in zip(loaded.net.predict(crops, openings), result.model.net.predict(crops, openings), strict=True):
        np.testing.assert_array_equal(a, b)


def test_calibration_bins_predictions_and_weighs_each_bins_gap_by_its_grasps():
    record = calibration(np.array([0.05, 0.15, 0.95, 1.0]), np.array([0.0, 1.0, 1.0, 0.0]))
    assert [(b["low"], b["grasps"]) for b in record["bins"]] == [(0.0, 1), (0.1, 1), (0.9, 2)]  # 1.0: last bin
    assert record["bins"][2]["predicted"] == pytest.approx(0.975) and record["bins"][2]["observed"] == 0.5
    assert record["ece"] == pytest.approx((0.05 + 0.85 + 2 * 0.475) / 4)
    assert calibration(np.zeros(0), np.zeros(0)) == {"bins": [], "ece": None}


def test_a_robust_model_learns_the_robust_rate_and_records_its_objective_and_calibration(tmp_path, tiny_data):
    folder = tmp_path / "robust"
    labels = RobustConfig(min_samples=5, max_samples=5, batch=5)
    config = DatasetConfig(candidates_per_object=1, grasps_per_candidate=3, robust=labels)
    build_dataset(folder, ["urdfs:0", "urdfs:700"], config, seed=0, progress=False)
    result = train(folder, dataclasses.replace(QUICK, objective="robust"), seed=1, progress=False)
    record = result.model.training
    assert record["objective"] == result.model.objective == "robust" and result.model.world == "paper"
    validation = load_split(folder, "val")
    assert validation.robust_p is not None
    assert np.allclose(validation.robust_p * 5, np.round(validation.robust_p * 5))  # successes of 5 samples
    bins = record["calibration"]["bins"]
    assert sum(b["grasps"] for b in bins) == len(validation) == 3
    observed = sum(b["observed"] * b["grasps"] for b in bins) / 3
    assert observed == pytest.approx(float(validation.robust_p.mean()), abs=1e-6)  # the rate, not the 0/1 label
    paths = write_training(result, tmp_path / "model")
    assert paths["calibration"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ValueError, match="has no robust labels: build it with `grasprefine dataset grasps --robust`"):
        train(tiny_data, dataclasses.replace(QUICK, objective="robust"), progress=False)
    with pytest.raises(ValueError, match="objective must be one of 'paper', 'robust', got 'other'"):
        TrainConfig(objective="other")


def test_the_refiner_takes_the_model_of_its_world_and_objective_or_says_it_has_none(bar_sim):
    assert shipped_model_path("paper", "paper") == default_model_path()
    assert shipped_model_path("paper", "robust") is None  # none registered
    realistic = shipped_model_path("realistic", "robust")
    assert realistic is not None and realistic.name == "realistic-robust.pt"
    refiner = LearnedRefiner()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # each world and objective finds its own model, silently
        assert refiner.model_for("paper", "paper") is refiner.model  # the shipped one, loaded once
        model = refiner.model_for("realistic", "robust")
    assert (model.world, model.objective) == ("realistic", "robust") and model is not refiner.model
    assert refiner.model_for("realistic", "robust") is model  # loaded once
    assert refiner.model.objective == "paper"
    session = RefinementSession(bar_sim, DEFAULT_START, RobustObjective(RobustConfig(max_samples=10)), budget=20)
    with pytest.warns(ObjectiveMismatchWarning) as caught:
        run_refiner(refiner, session, seed=0, verify=False)
    assert [str(w.message).split(":")[0] for w in caught] == [
        "no learned model ships for the paper world and the robust objective"
    ]
    configured = LearnedRefiner(LearnedConfig(model_path=str(default_model_path())))
    with pytest.warns(ObjectiveMismatchWarning) as caught:
        configured.model_for("paper", "robust")
    assert [str(w.message).split(":")[0] for w in caught] == [
        "the refiner's model learned the paper objective, this search is for the robust objective"
    ]


CHEAP_ROBUST = RobustConfig(max_samples=10, min_samples=5, target_p=0.7, verify_samples=10, centre_samples=5)
"""A cheap robust estimator under which the bar's searches accept and stop within a few grasps."""


def _refine_the_bar(bar_sim, robust: RobustConfig, **settings) -> tuple[RefinementSession, RefinementResult]:
    """The learned refiner, with the paper world's model and ``settings``, from the bar's bad start under
    ``robust``: its session and result (not verified)."""
    session = RefinementSession(bar_sim, DEFAULT_START, RobustObjective(robust), budget=120, workers=1)
    refiner = LearnedRefiner(LearnedConfig(model_path=str(default_model_path()), **settings))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ObjectiveMismatchWarning)  # the paper world's model: any ranks here
        return session, run_refiner(refiner, session, seed=0, verify=False)


def test_the_network_search_asks_for_no_confirmation_unless_configured(bar_sim):
    uncentred = dataclasses.replace(CHEAP_ROBUST, centre_budget=0)
    default, _ = _refine_the_bar(bar_sim, uncentred)
    confirmed, _ = _refine_the_bar(bar_sim, uncentred, confirm=True)
    assert not LearnedConfig().confirm
    assert any(e.result.success for e in default.history)  # it found successes, and none was confirmed
    assert default.cache.confirmations == 0 and {e.result.first_sample for e in default.history} == {0}
    assert confirmed.cache.confirmations > 0  # the same search with the confirmation asked for


def test_the_network_search_is_not_centred_unless_configured(bar_sim):
    _, default = _refine_the_bar(bar_sim, CHEAP_ROBUST)
    _, centred = _refine_the_bar(bar_sim, CHEAP_ROBUST, centre=True)
    assert not LearnedConfig().centre
    assert default.solved and default.centre_trials_used == 0
    assert centred.solved and centred.centre_trials_used > 0  # the centre phase after the search
    # The same search's evaluations and samples either way: the setting acts only after it.
    assert centred.history == default.history and centred.trials_used == default.trials_used


def test_model_errors_are_one_clear_line(tmp_path):
    with pytest.raises(ModelError, match="no model file"):
        load_model(tmp_path / "missing.pt")
    torch.save({"format": "something else"}, tmp_path / "other.pt")
    with pytest.raises(ModelError, match="is not a grasprefine-gqnet/1 model"):
        load_model(tmp_path / "other.pt")


def test_a_model_file_is_read_once_per_process_and_again_when_it_changes(tmp_path):
    reads = []

    def read(path):
        reads.append(path)
        return path.read_text()

    cached = loaded_once(read)
    model = tmp_path / "model.pt"
    model.write_text("first")
    assert cached(model) == "first" and cached(tmp_path / "." / "model.pt") == "first" and len(reads) == 1
    model.write_text("second, longer")
    assert cached(model) == "second, longer" and len(reads) == 2
    model.write_text("third, longer!")  # the same size: told apart by the modification time
    os.utime(model, ns=(model.stat().st_atime_ns, model.stat().st_mtime_ns + 1_000_000))
    assert cached(model) == "third, longer!" and len(reads) == 3
    assert reads[-1] == model  # the loader gets the path as given (its errors name it)
    with pytest.raises(FileNotFoundError):
        cached(tmp_path / "missing.pt")
    assert LearnedRefiner().model_for("realistic", "robust") is LearnedRefiner().model_for("realistic", "robust")


def test_auc_and_flips():
    labels = np.array([1.0, 0.0, 1.0, 0.0])
    assert auc(labels, np.array([0.9, 0.1, 0.8, 0.3])) == 1.0
    assert auc(labels, np.array([0.1, 0.9, 0.2, 0.8])) == 0.0
    assert auc(labels, np.zeros(4)) == 0.5
    assert np.isnan(auc(np.ones(3), np.zeros(3)))
    crop = torch.arange(9, dtype=torch.float32).reshape(3, 3)
    flipped = flip(crop.repeat(40, 1, 1), np.random.default_rng(0))
    variants = [crop, crop.flip(0), crop.flip(1), crop.flip(0).flip(1)]  # all four differ
    assert {next(j for j, v in enumerate(variants) if torch.equal(f, v)) for f in flipped} == {0, 1, 2, 3}


def test_shipped_model_is_small_and_records_what_it_was_trained_on():
    path = default_model_path()
    assert path.is_file() and path.stat().st_size < 5_000_000
    model = load_model()
    assert len(model.settings_digest) == 16 and model.sim_config["physics"]["timestep"] > 0
    assert model.training["dataset_objects"]["train"] > 0 and model.training["dataset_objects"]["val"] > 0
    assert model.settings_digest == SimConfig().digest  # trained under the default world
    with pytest.warns(PhysicsMismatchWarning):
        check_physics(model.settings_digest, SimConfig(world="realistic").digest)


def test_the_realistic_model_records_its_world_objective_and_calibration():
    model = load_model(shipped_model_path("realistic", "robust"))
    assert model.settings_digest == SimConfig(world="realistic").digest  # no PhysicsMismatchWarning there
    assert (model.world, model.objective) == ("realistic", "robust")
    record = model.training
    assert record["dataset_objects"]["train"] > 0 and record["dataset_objects"]["val"] > 0
    calibration = record["calibration"]  # on the validation objects, against their robust success rates
    assert sum(b["grasps"] for b in calibration["bins"]) == record["grasps"]["val"] > 0
    assert 0.0 <= calibration["ece"] <= 1.0
    assert all(b["low"] <= b["predicted"] <= b["high"] and 0.0 <= b["observed"] <= 1.0 for b in calibration["bins"])


def test_shipped_model_refines_the_bars_bad_start_within_30_trials(bar_sim):
    session = RefinementSession(bar_sim, DEFAULT_START, PaperObjective(trials=3), seed=0, budget=30)
    result = run_refiner(make_refiner("learned"), session, seed=0)
    assert not result.start_result.success  # 15 px off the centre line, 30° off perpendicular
    assert result.verified_success and result.trials_used <= 30
    assert result.trials_to_first_success is not None and result.trials_to_first_success <= 30


def test_refiner_keeps_the_budget_is_deterministic_and_warns_under_other_physics(tiny_model, bar_sim, tmp_path):
    result, paths = tiny_model
    config = LearnedConfig(model_path=str(paths["model"]), proposals=64)

    def refine(refiner):
        session = RefinementSession(bar_sim, DEFAULT_START, PaperObjective(1, stop_score=1.01), seed=0, budget=7)
        return run_refiner(refiner, session, seed=3, verify=False)

    first, second = refine(LearnedRefiner(config)), refine(make_refiner("learned", config))
    assert first.trials_used == 7 and first.history == second.history and len(first.history) == 7
    assert len({h[0] for h in first.history}) == 7  # never the same grasp twice
    other = tmp_path / "other.pt"
    save_model(other, dataclasses.replace(result.model, settings_digest="0123456789abcdef"))
    with pytest.warns(PhysicsMismatchWarning, match="0123456789abcdef"):
        refine(LearnedRefiner(dataclasses.replace(config, model_path=str(other))))


def test_after_fallback_after_samples_the_rest_of_the_budget_is_cem_s(bar_sim):
    # With fallback_after=1 the start's own trial already reaches it: the network picks nothing and the
    # refinement is CEM's, grasp for grasp, from the same seed. With 4 the network's first three picks come
    # first (as without a fallback), then CEM's grasps.
    def refine(config=None, name="learned"):
        session = RefinementSession(bar_sim, DEFAULT_START, PaperObjective(1, stop_score=1.01), seed=0, budget=20)
        return run_refiner(make_refiner(name, config), session, seed=3, verify=False)

    cem, network = refine(name="cem"), refine()
    handed_over = refine(LearnedConfig(fallback_after=1))
    assert handed_over.history == cem.history and handed_over.trials_used == 20
    later = refine(LearnedConfig(fallback_after=4))
    assert later.history[:4] == network.history[:4] and later.history[4:] != network.history[4:]
    assert later.trials_used == network.trials_used == 20
    with pytest.raises(ValueError, match="fallback_after"):
        LearnedConfig(fallback_after=0)


def test_a_search_that_met_the_stop_rule_hands_nothing_over_when_it_searches_on(bar_sim):
    # Without the early stop the network searches on after meeting the stop rule; fallback_after is for a
    # search that has not met it, so a solved search keeps the network's picks to the end of the budget.
    def refine(config):
        session = RefinementSession(bar_sim, DEFAULT_START, PaperObjective(1), seed=0, budget=20)
        return run_refiner(make_refiner("learned", config), session, seed=3, verify=False)

    network = refine(LearnedConfig(early_stop=False))
    assert network.solved and network.trials_to_first_success < 19 and network.trials_used == 20
    kept = refine(LearnedConfig(early_stop=False, fallback_after=19))
    assert kept.history == network.history


def test_refiner_scores_with_its_own_torch_threads_and_restores_the_setting(bar_sim, monkeypatch, two_torch_threads):
    refiner = LearnedRefiner(LearnedConfig(torch_threads=3))
    predict, threads_seen = refiner.model.net.predict, []

    def recording_predict(*args, **kwargs):
        threads_seen.append(torch.get_num_threads())
        return predict(*args, **kwargs)

    monkeypatch.setattr(refiner.model.net, "predict", recording_predict)
    session = RefinementSession(bar_sim, DEFAULT_START, PaperObjective(1, stop_score=1.01), seed=0, budget=3)
    run_refiner(refiner, session, seed=0, verify=False)
    assert threads_seen and set(threads_seen) == {3}
    assert torch.get_num_threads() == 2
    with pytest.raises(ValueError, match="torch_threads must be at least 1, got 0"):
        LearnedConfig(torch_threads=0)


def test_registry_entry():
    entry = REFINERS["learned"]
    assert entry.refiner is LearnedRefiner and entry.config is LearnedConfig
    assert LearnedConfig().model_path is None  # the shipped model
    with pytest.raises(TypeError, match="LearnedConfig"):
        make_refiner("learned", TrainConfig())


def test_environment_observes_the_state_and_the_grasp_aligned_crop(bar_sim):
    from gymnasium.utils.env_checker import check_env

    env = GraspRefineEnv(simulator=bar_sim, trials=1, config=EnvConfig(observation="state+crop"))
    check_env(env)
    observation, _ = env.reset(seed=0)
    assert set(observation) == {"state", "crop"} and observation["crop"].shape == (64, 64)
    np.testing.assert_array_equal(observation["state"], np.zeros(4, np.float32))
    np.testing.assert_array_equal(observation["crop"], grasp_crop(bar_sim.image.depth, DEFAULT_START, bar_sim.camera))
    observation, *_ = env.step(Action.THETA_PLUS)
    np.testing.assert_allclose(observation["state"], [0, 0, 0.1, 0], atol=1e-7)
    np.testing.assert_array_equal(observation["crop"], grasp_crop(bar_sim.image.depth, env.rect, bar_sim.camera))
    assert env.observation_space.contains(observation)
    with pytest.raises(ValueError, match="state\\+crop"):
        EnvConfig(observation="image")


def test_cli_builds_a_dataset_trains_a_model_and_refines_with_it(tmp_path, bar_sim):
    from typer.testing import CliRunner

    from grasprefine.cli import app

    runner = CliRunner()
    data, folder = tmp_path / "data", tmp_path / "model"
    build = [
        "dataset",
        "grasps",
        "--world",
        "paper",
        "--urdfs",
        "0:1",
        "--object",
        "urdfs:700",
        "--candidates",
        "2",
        "--grasps",
        "3",
    ]
    build += ["--workers", "1", "--out", str(data), "--json"]
    first = runner.invoke(app, build)
    assert first.exit_code == 0, first.output
    payload = json.loads(first.stdout)
    assert payload["splits"] == {"train": 1, "val": 1, "test": 0} and payload["grasps"] == 12
    assert payload["settings_digest"] == SimConfig().digest
    again = json.loads(runner.invoke(app, build).stdout)  # resumed: nothing rebuilt, the same counts
    assert {k: v for k, v in again.items() if k != "seconds"} == {k: v for k, v in payload.items() if k != "seconds"}
    trained = runner.invoke(app, ["train", "--data", str(data), "--out", str(folder), "--epochs", "1", "--json"])
    assert trained.exit_code == 0, trained.output
    record = json.loads(trained.stdout)
    assert record["grasps"] == {"train": 6, "val": 6} and record["best_epoch"] == 1
    assert load_model(folder / "model.pt").settings_digest == SimConfig().digest
    assert (folder / "curves.png").is_file() and (folder / "training.json").is_file()
    rect = [str(v) for v in DEFAULT_START.as_tuple()]
    refined = runner.invoke(
        app,
        [
            "refine",
            "--world",
            "paper",
            DEFAULT_OBJECT,
            "--rect",
            *rect,
            "--refiner",
            "learned",
            "--budget",
            "30",
            "--json",
        ],
    )
    assert refined.exit_code == 0, refined.output
    result = json.loads(refined.stdout)
    assert result["refiner"] == "learned" and result["verified_success"] and result["trials_used"] <= 30


def test_cli_errors_are_one_line(tmp_path):
    from typer.testing import CliRunner

    from grasprefine.cli import app

    runner = CliRunner()
    for args, message in [
        (["dataset", "grasps", "--urdfs", "5:2", "--out", str(tmp_path / "d")], "--urdfs '5:2'"),
        (["dataset", "grasps", "--urdfs", "", "--out", str(tmp_path / "d")], "no objects"),
        (["train", "--data", str(tmp_path / "missing"), "--out", str(tmp_path / "m")], "not a grasp dataset"),
    ]:
        result = runner.invoke(app, args)
        assert result.exit_code == 2 and message in result.output, result.output
        assert len(result.output.strip().splitlines()) == 1 and "Traceback" not in result.output


def test_a_run_refines_with_the_learned_refiner(tmp_path):
    from grasprefine.pipeline import RunConfig, open_run, run_experiment
    from grasprefine.store import RefinementRow

    config = RunConfig(objects=2, refiners=("learned",), refine="failed", budget=30)
    run_experiment(config, tmp_path, workers=1, echo=lambda _: None)
    with open_run(tmp_path) as run:
        refinements = run.store.read(RefinementRow)
    assert refinements and {r.refiner for r in refinements} == {"learned"}
    assert all(r.trials_used <= 30 for r in refinements)
