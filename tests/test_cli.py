"""The command line: render, grasp (JSON and text), excluded objects, errors of every command, demo, dataset,
a fast --version."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import DEXNET_KIT
from typer.testing import CliRunner

from grasprefine.agents import REFINERS, CEMConfig, CEMThenScreenConfig, DQNConfig, LearnedConfig, ScreenConfig
from grasprefine.cli import app
from grasprefine.datasets import DATASETS, DatasetError, fetch
from grasprefine.objects.urdfs import URDF_COUNT, urdfs_range
from grasprefine.pipeline import dataset_objects

runner = CliRunner()


def test_render_writes_images_and_camera(tmp_path):
    result = runner.invoke(app, ["render", "box:0.04x0.04x0.04", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    for name in ("rgb.png", "depth.npy", "depth.png", "mask.png", "camera.json"):
        assert (tmp_path / name).is_file()
    depth = np.load(tmp_path / "depth.npy")
    assert depth.shape == (480, 640)
    camera = json.loads((tmp_path / "camera.json").read_text())
    assert camera["width"] == 640 and camera["K"][0][2] == 320.0


def test_grasp_json_reports_every_trial():
    result = runner.invoke(
        app, ["grasp", "--world", "paper", "box:0.04x0.04x0.04", "--rect", "320", "240", "0", "70", "--json"]
    )
    assert result.exit_code == 0, result.output
    payload = json.loads(result.output)
    assert payload["object"] == "box:0.04x0.04x0.04"
    assert payload["rect"] == [320.0, 240.0, 0.0, 70.0]
    assert payload["success"] is True and len(payload["trials"]) == 3
    assert {"success", "outcome", "rotation_deg", "score", "lift_m", "final_opening_m"} <= set(payload["trials"][0])


def test_grasp_accepts_negative_angles_and_trials_option():
    result = runner.invoke(
        app, ["grasp", "--world", "paper", "box:0.04x0.04x0.04", "--rect", "320", "240", "-30", "80", "--trials", "2"]
    )
    assert result.exit_code == 0, result.output
    assert "trial 1" in result.output and "trial 2" not in result.output
    assert result.output.startswith("box:0.04x0.04x0.04 (paper world) rect (320.0, 240.0, -30.0, 80.0)")
    assert "\n  2 trials: " in result.output


def test_grasp_says_which_arm_holds_the_gripper_and_counts_one_trial_as_one():
    one = ["grasp", "--world", "paper", "box:0.04x0.04x0.04", "--rect", "320", "240", "0", "70", "--trials", "1"]
    result = runner.invoke(app, [*one, "--robot", "ur5"])
    assert result.exit_code == 0, result.output
    assert result.output.startswith("box:0.04x0.04x0.04 (paper world, ur5 arm) rect ")
    assert "\n  1 trial: " in result.output


def test_grasp_video(tmp_path):
    video = tmp_path / "grasp.mp4"
    result = runner.invoke(
        app,
        [
            "grasp",
            "box:0.04x0.04x0.04",
            "--rect",
            "320",
            "240",
            "0",
            "70",
            "--trials",
            "1",
            "--video",
            str(video),
            "--world",
            "paper",
        ],
    )
    assert result.exit_code == 0, result.output
    assert video.stat().st_size > 1000


def test_excluded_object_is_reported_not_tried():
    result = runner.invoke(app, ["grasp", "box:0.15x0.15x0.05", "--rect", "320", "240", "0", "90", "--json"])
    assert result.exit_code == 0, result.output
    payload = json.loads(result.output)
    assert payload["excluded"] == "exceeds gripper opening"
    assert "trials" not in payload


def test_bad_object_gives_one_clear_error_line(tmp_path):
    result = runner.invoke(app, ["grasp", str(tmp_path / "missing.obj"), "--rect", "1", "1", "0", "10"])
    assert result.exit_code == 2
    assert "missing.obj" in result.output and "no such file" in result.output
    assert "Traceback" not in result.output


def test_demo_runs_the_pipeline_and_writes_a_report(tmp_path):
    result = runner.invoke(
        app, ["demo", "--world", "paper", "--out", str(tmp_path), "--objects", "2", "--budget", "30", "--json"]
    )
    assert result.exit_code == 0, result.output
    payload = json.loads(result.output)
    assert payload["errors"] == {"objects": 0, "refinements": 0}
    assert payload["report"] == str(tmp_path / "report.html") and (tmp_path / "report.html").is_file()
    counts = {row["objects"]: int(row["count"]) for row in payload["tables"]["objects"]}
    assert counts["objects in the run"] == 2
    assert sum(n for what, n in counts.items() if what != "objects in the run") == 2  # every object in one class
    rescued = payload["tables"]["rescued"]
    assert [row["refiner"] for row in rescued] == ["dqn", "cem", "hill", "random"]
    assert {
        "rescued: verified success / ungraspable by geometry [95 % CI]",
        "verified success / all refined objects (graspable ones included) [95 % CI]",
        "refinement errors",
    } <= set(rescued[0])
    refiners = payload["tables"]["refiners"][0]
    assert {"median trials to first success (verified refinements)", "median trials used (all refinements)"} <= set(
        refiners
    )
    assert any(key.startswith("censored: no verified first success within the budget of 30 trials") for key in refiners)


def test_the_demo_runs_in_the_realistic_world_sized_for_robust_success_unless_told(tmp_path, monkeypatch):
    from grasprefine.cli import runs

    made = []
    monkeypatch.setattr(runs, "_run_and_report", lambda settings, *args, **kwargs: made.append(settings))
    for world in ([], ["--world", "paper"]):
        assert runner.invoke(app, ["demo", "--out", str(tmp_path), *world]).exit_code == 0
    realistic, paper = made
    assert (realistic.sim.world, realistic.objective, realistic.objects, realistic.budget) == (
        "realistic",
        "robust",
        3,
        200,
    )
    assert realistic.refiners == ("learned", "cem", "dqn", "random") and realistic.robust.centre_budget == 0
    assert realistic.refiner_config("dqn").max_steps == 4
    assert dataset_objects(realistic) == ["urdfs:2", "urdfs:213", "urdfs:697"]  # one ungraspable by geometry:
    from grasprefine.evaluation import ObjectClass, evaluate_object

    evaluation, _, _ = evaluate_object(
        "urdfs:2", sim_config=realistic.sim, objective=realistic.make_objective(), workers=2
    )
    assert evaluation.object_class is ObjectClass.UNGRASPABLE_GEOMETRY  # so its report shows the paper's metric
    assert (paper.sim.world, paper.objective, paper.objects, paper.budget) == ("paper", "paper", 12, 300)
    assert paper.refiners == ("dqn", "cem", "hill", "random") and paper.refiner_config("dqn").max_steps == 30


def test_run_without_a_world_runs_in_the_realistic_one_judged_by_robust_success(tmp_path, monkeypatch):
    from grasprefine.cli import runs

    made = []
    monkeypatch.setattr(runs, "_run_and_report", lambda settings, *args, **kwargs: made.append(settings))
    args = ["run", "--out", str(tmp_path), "--objects", "2", "--budget", "100"]
    for extra in ([], ["--world", "paper"], ["--objective", "paper"]):
        assert runner.invoke(app, [*args, *extra]).exit_code == 0
    assert [(s.sim.world, s.objective) for s in made] == [
        ("realistic", "robust"),
        ("paper", "paper"),
        ("realistic", "paper"),
    ]


def test_run_and_refine_without_a_budget_or_refiners_get_their_objectives(tmp_path, monkeypatch):
    from grasprefine.cli import runs

    made = []
    monkeypatch.setattr(runs, "_run_and_report", lambda settings, *args, **kwargs: made.append(settings))
    for extra in ([], ["--world", "paper"], ["--world", "paper", "--objective", "robust"], ["--budget", "300"]):
        assert runner.invoke(app, ["run", "--out", str(tmp_path), "--objects", "2", *extra]).exit_code == 0
    assert [s.budget for s in made] == [1000, 9000, 1000, 300]
    assert [s.refiners for s in made] == [("learned",), ("dqn",), ("learned",), ("learned",)]
    # refine: the session's budget and the refiner, in each world (the refinement itself is not run).
    import grasprefine.agents
    import grasprefine.refinement

    sessions, refiners, configs = [], [], []
    real_session = grasprefine.refinement.RefinementSession

    def recorded_session(*args, **kwargs):
        sessions.append(real_session(*args, **kwargs))
        return sessions[-1]

    def not_run(refiner, session, seed):
        refiners.append(refiner.name)
        configs.append(refiner.config)
        raise KeyboardInterrupt  # the command stops there, as at Ctrl-C

    monkeypatch.setattr(grasprefine.refinement, "RefinementSession", recorded_session)
    monkeypatch.setattr(grasprefine.agents, "run_refiner", not_run)
    refine = ["refine", "box:0.05x0.05x0.05", "--rect", "320", "240", "0", "70"]
    for extra in ([], ["--world", "paper"], ["--budget", "300", "--refiner", "cem"]):
        runner.invoke(app, [*refine, *extra])
    assert [(s.objective.name, s.budget) for s in sessions] == [("robust", 1000), ("paper", 9000), ("robust", 300)]
    assert refiners == ["learned", "dqn", "cem"]
    assert configs == [LearnedConfig(), DQNConfig(), CEMConfig()]
    # --refiner-setting: the refiner's settings on top of its defaults, each pair read as a TOML line.
    model = tmp_path / "my models" / "m=1.pt"
    model.parent.mkdir()
    model.write_bytes(b"")
    for path in (str(model), f'"{model}"'):  # a bare path is text, a quoted one a TOML string
        configs.clear()
        runner.invoke(app, [*refine, *_settings("centre=true", "offset=[10, 10, 30, 10]", f"model_path={path}")])
        assert configs == [LearnedConfig(centre=True, offset=(10.0, 10.0, 30.0, 10.0), model_path=str(model))]
    nested = _settings("cem={samples = 24}", "cem.smoothing=0.5", "screen.look_share=0.5")
    configs.clear()
    runner.invoke(app, [*refine, "--refiner", "cem-screen", *nested])
    assert configs == [
        CEMThenScreenConfig(cem=CEMConfig(samples=24, smoothing=0.5), screen=ScreenConfig(look_share=0.5))
    ]


def _settings(*pairs: str) -> list[str]:
    """``--refiner-setting PAIR`` for each pair."""
    return [word for pair in pairs for word in ("--refiner-setting", pair)]


def test_refine_shows_its_progress_on_a_terminal_and_only_the_result_on_stdout(monkeypatch):
    import grasprefine.cli.common

    refine = ["refine", "--world", "paper", "box:0.05x0.05x0.05", "--rect", "320", "240", "90", "40"]
    refine += ["--refiner", "random", "--budget", "6"]
    to_a_file = runner.invoke(app, refine)
    assert to_a_file.exit_code == 0 and to_a_file.stderr == "", to_a_file.output
    monkeypatch.setattr(grasprefine.cli.common, "stderr_is_terminal", lambda: True)
    result = runner.invoke(app, refine)
    assert result.exit_code == 0, result.output
    assert "search: 0/6 trials" in result.stderr and "verification after 6/6 trials of search" in result.stderr
    wall = re.compile(r"\d+\.\d s$", re.MULTILINE)  # the one figure that differs between two refinements
    assert wall.sub("", result.stdout) == wall.sub("", to_a_file.stdout)  # the bar leaves stdout as it was
    as_json = runner.invoke(app, [*refine, "--json"])
    assert as_json.exit_code == 0 and as_json.stderr == "" and json.loads(as_json.stdout)["trials_used"] == 6
    best = json.loads(as_json.stdout)["best_score"]  # the mean over the best grasp's 3 trials in the search
    assert f"mean score {best:+.3f} over its 3 trials in the search, verified " in to_a_file.stdout.splitlines()[1]


def test_a_warning_logged_under_refine_s_progress_bar_is_written_above_it(monkeypatch, capsys):
    import logging

    import grasprefine.cli.common

    monkeypatch.setattr(grasprefine.cli.common, "stderr_is_terminal", lambda: True)
    monkeypatch.setattr(logging.getLogger(), "handlers", [])  # no logging configured, as in the command
    with grasprefine.cli.common.refinement_progress(10, "trials", disable=False) as show:
        show("search", type("Session", (), {"best": None, "trials_used": 3})())
        logging.getLogger("grasprefine.mujoco").warning("MuJoCo: a warning mid-search")
    assert re.search(r"\r +\rMuJoCo: a warning mid-search\n", capsys.readouterr().err)  # the bar blanked first


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        (["centre"], "write one KEY=VALUE"),
        (["=true"], "write one KEY=VALUE"),
        (["model_path="], "write one KEY=VALUE"),
        (["centre=true\nconfirm=true"], "write one KEY=VALUE"),
        (["centre=true", "centre=false"], "centre is given twice"),
        (['model_path="unclosed'], "is no TOML value"),
        (["cen tre=true"], "'cen tre' is no setting name"),
        (["centred=true"], "unknown setting(s) learned.centred"),
        (["cem.samples=24"], "unknown setting(s) learned.cem"),
        (["centre=maybe"], "learned.centre must be"),
        (["proposals=0"], "learned.proposals must be at least 1"),
        (["elite_fraction=2"], "learned.elite_fraction must be in (0, 1]"),
        (["model_path=no-such.pt"], "model_path=no-such.pt: no such file"),
    ],
)
def test_a_bad_refiner_setting_is_one_line_before_anything_is_loaded(settings, message, monkeypatch):
    import grasprefine.cli.grasps

    def not_loaded(*args, **kwargs):
        raise AssertionError("the object was loaded")

    monkeypatch.setattr(grasprefine.cli.grasps, "make_engine", not_loaded)
    refine = ["refine", "box:0.05x0.05x0.05", "--rect", "320", "240", "0", "70", "--refiner", "learned"]
    for command in (refine, ["plan", "--depth", "d.png", "--camera", "c.json", "--refiner", "learned"]):
        result = runner.invoke(app, [*command, *_settings(*settings)])
        assert result.exit_code == 2, result.output
        lines = result.output.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: --refiner-setting") and message in lines[0], lines


@pytest.mark.parametrize(
    ("world", "budget", "message"),
    [
        ("realistic", "50", "--budget 50: the robust objective needs at least 100 uncertainty samples"),
        ("paper", "2", "--budget 2: the paper objective needs at least 3 trials"),
    ],
)
def test_a_budget_below_one_grasps_cost_is_one_line_before_anything_is_loaded(world, budget, message, monkeypatch):
    import grasprefine.cli.grasps

    def not_loaded(*args, **kwargs):
        raise AssertionError("the object was loaded")

    monkeypatch.setattr(grasprefine.cli.grasps, "make_engine", not_loaded)
    refine = ["refine", "box:0.05x0.05x0.05", "--rect", "320", "240", "0", "70", "--world", world]
    result = runner.invoke(app, [*refine, "--budget", budget])
    assert result.exit_code == 2
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {message}"), lines


def test_runs_budget_below_one_grasps_cost_is_named_as_the_option_or_as_the_files(tmp_path):
    settings = tmp_path / "run.toml"
    settings.write_text("budget = 50\n")
    cases = {
        ("--budget", "50"): "error: --budget 50: the robust objective needs at least 100 uncertainty samples",
        ("--config", str(settings)): f"error: {settings}: budget 50: the robust objective needs at least 100 ",
    }
    for options, message in cases.items():
        result = runner.invoke(app, ["run", "--out", str(tmp_path / "run"), *options])
        assert result.exit_code == 2
        lines = result.output.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(message), lines
    demo = runner.invoke(app, ["demo", "--budget", "50", "--out", str(tmp_path / "run")])
    assert demo.exit_code == 2 and demo.output.startswith(cases["--budget", "50"]), demo.output
    assert not (tmp_path / "run").exists()


def test_an_unknown_refiner_is_one_line_before_anything_is_loaded():
    refine = ["refine", "box:0.05x0.05x0.05", "--rect", "320", "240", "0", "70"]
    for command in (refine, ["plan", "--depth", "d.png", "--camera", "c.json"]):
        result = runner.invoke(app, [*command, "--refiner", "nope"])
        assert result.exit_code == 2, result.output
        assert result.output.strip() == f"error: --refiner 'nope': choose one of {', '.join(REFINERS)}"


def test_dataset_grasps_labels_robust_success_in_a_world_judged_by_it_and_train_learns_it(tmp_path, monkeypatch):
    from grasprefine.learning import dataset, training

    built = []

    def build(out, specs, config, simulation, **kwargs):
        built.append((simulation.world, config.robust is not None))
        raise dataset.DatasetError("stopped here")

    monkeypatch.setattr(dataset, "build_dataset", build)
    for extra in ([], ["--world", "paper"], ["--no-robust"]):
        runner.invoke(app, ["dataset", "grasps", "--out", str(tmp_path / "d"), "--urdfs", "0:1", *extra])
    assert built == [("realistic", True), ("paper", False), ("realistic", False)]
    objectives = []

    def learn(folder, config, seed):
        objectives.append(config.objective)
        raise ValueError("stopped here")

    monkeypatch.setattr(training, "train", learn)
    for robust in (None, {"target_p": 0.9}):
        folder = tmp_path / f"data-{robust is not None}"
        folder.mkdir()
        manifest = {"format": dataset.FORMAT, "dataset_config": {"robust": robust}}
        (folder / "manifest.json").write_text(json.dumps(manifest))
        runner.invoke(app, ["train", "--data", str(folder), "--out", str(tmp_path / "m")])
    assert objectives == ["paper", "robust"]


def _missing(tmp_path):
    return str(tmp_path / "missing.obj")


MISSING_INPUTS = {
    "render": lambda t: ["render", _missing(t), "--out", str(t / "out")],
    "grasp": lambda t: ["grasp", _missing(t), "--rect", "1", "1", "0", "10"],
    "label": lambda t: ["label", _missing(t), "--out", str(t / "out")],
    "evaluate": lambda t: ["evaluate", _missing(t), "--out", str(t / "out")],
    "refine": lambda t: ["refine", _missing(t), "--rect", "1", "1", "0", "10"],
    "run --dataset": lambda t: ["run", "--out", str(t / "run"), "--dataset", str(t / "no-meshes")],
    "run --config": lambda t: ["run", "--out", str(t / "run"), "--config", str(t / "missing.toml")],
    "report": lambda t: ["report", str(t / "no-run")],
    "robustness": lambda t: ["robustness", str(t / "no-run")],
    "transfer": lambda t: ["transfer", str(t / "no-run")],
    "export": lambda t: ["export", str(t / "no-run")],
    "demo": lambda t: ["demo", "--out", str(t / "a-file")],
    "label --depth": lambda t: ["label", "--depth", str(t / "missing.png"), "--camera", str(t / "a-file")],
    "dataset fetch": lambda t: ["dataset", "fetch", "dexnet_kit", "--from", str(t / "no-copy"), "--out", str(t / "d")],
}


@pytest.mark.parametrize("command", MISSING_INPUTS)
def test_every_command_reports_a_missing_file_or_folder_in_one_line(tmp_path, command):
    (tmp_path / "a-file").write_text("not a folder\n")
    result = runner.invoke(app, MISSING_INPUTS[command](tmp_path))
    assert result.exit_code == 2, result.output
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.output
    assert any(name in lines[0] for name in ("missing", "no-", "a-file")), lines[0]
    assert "Traceback" not in result.output


@pytest.mark.parametrize(
    ("args", "named"),
    [
        (["refine", "urdfs:22", "--rect", "1", "2", "3", "4", "--nosuch"], "No such option: --nosuch"),
        (["refine", "urdfs:22"], "Missing option '--rect'"),
        (["refine", "urdfs:22", "--rect", "1", "2", "3", "4", "--budget", "abc"], "Invalid value for '--budget'"),
        (["refine", "urdfs:22", "--rect", "1", "2", "3", "4", "extra"], "unexpected extra argument(s) (extra)"),
        (["nosuch"], "No such command 'nosuch'"),
    ],
)
def test_a_usage_error_is_one_line_like_any_bad_input(args, named):
    result = runner.invoke(app, args)
    assert result.exit_code == 2 and result.stdout == "", result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and named in lines[0], result.stderr


@pytest.mark.parametrize(
    ("args", "line"),
    [
        (
            ["grasp", "urdfs:22", "--rect", "361.1", "224", "77.3", "-22.3"],
            "--rect 361.1 224 77.3 -22.3: a grasp rectangle's opening w must be > 0 pixels, got -22.3",
        ),
        (
            ["refine", "urdfs:22", "--rect", "361.1", "224", "nan", "22"],
            "--rect 361.1 224 nan 22: a grasp rectangle's x, y, theta and w must be finite, got (361.1, 224.0, nan, "
            "22.0)",
        ),
        (
            ["grasp", "urdfs:22", "--rect", "361.1", "224", "77.3", "22", "--grip-force", "-5"],
            "--grip-force must be positive (N), got -5.0",
        ),
    ],
)
def test_a_value_its_type_allows_but_the_setting_refuses_is_one_line_naming_the_option(args, line):
    result = runner.invoke(app, args)
    assert result.exit_code == 2, result.output
    assert result.output.strip().splitlines() == [f"error: {line}"]


def test_a_run_option_naming_no_choice_is_one_line_naming_the_option_and_makes_no_run_folder(tmp_path):
    out = tmp_path / "run"
    cases = {
        ("--refiners", "foo,cem"): "--refiners foo: unknown refiner(s); choose from dqn, hill, cem, random, learned, ",
        ("--refine", "maybe"): "--refine must be one of ungraspable, failed, got 'maybe'",
        ("--robot", "ur9"): "--robot 'ur9': choose one of floating, ur5",
    }
    for options, line in cases.items():
        result = runner.invoke(app, ["run", "--objects", "1", "--out", str(out), *options])
        assert result.exit_code == 2, result.output
        lines = result.output.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"error: {line}"), lines
    assert not out.exists()
    grasp = runner.invoke(app, ["grasp", "urdfs:22", "--rect", "1", "2", "3", "4", "--robot", "ur9"])
    assert grasp.output.strip().splitlines() == ["error: --robot 'ur9': choose one of floating, ur5"]
    settings = tmp_path / "run.toml"
    settings.write_text('[sim]\nrobot = "ur9"\n')
    in_file = runner.invoke(app, ["run", "--config", str(settings), "--out", str(out)])
    assert in_file.output.strip().splitlines() == [
        f"error: {settings}: sim.robot must be one of 'floating', 'ur5', got 'ur9'"
    ]


def test_the_app_or_a_group_without_a_command_shows_its_help_and_help_exits_0():
    for args in ([], ["dataset"]):
        result = runner.invoke(app, args)
        assert result.exit_code == 2 and result.stderr == "", result.output
        assert "Usage: " in result.stdout and "Commands" in result.stdout and "error" not in result.stdout
    for args in (["--help"], ["refine", "--help"], ["--version"]):
        result = runner.invoke(app, args)
        assert result.exit_code == 0 and result.stderr == "" and result.stdout, args


def test_every_command_has_json_output():
    for name in ("render", "grasp", "label", "evaluate", "refine", "run", "report", "robustness", "transfer"):
        assert "--json" in runner.invoke(app, [name, "--help"]).output, name
    assert "--json" in runner.invoke(app, ["export", "--help"]).output
    assert "--json" in runner.invoke(app, ["demo", "--help"]).output
    assert "--json" in runner.invoke(app, ["dataset", "fetch", "--help"]).output


def test_label_json_is_one_object():
    result = runner.invoke(app, ["label", "box:0.04x0.04x0.04", "--json"])
    assert result.exit_code == 0, result.output
    payload = json.loads(result.output)
    assert payload["object"] == "box:0.04x0.04x0.04" and payload["candidates"] and payload["reason"] == ""


def test_without_out_each_world_and_engine_gets_its_own_folder(tmp_path, monkeypatch):
    """``--world paper`` must not overwrite the realistic world's overlay of the same object."""
    monkeypatch.chdir(tmp_path)
    cube = "box:0.04x0.04x0.04"
    overlays = []
    for world in ("realistic", "paper"):
        result = runner.invoke(app, ["label", cube, "--world", world, "--json"])
        assert result.exit_code == 0, result.output
        overlays.append(json.loads(result.output)["overlay"])
    assert overlays == [f"runs/label/{world}/box_0.04x0.04x0.04/overlay.png" for world in ("realistic", "paper")]
    assert all((tmp_path / overlay).is_file() for overlay in overlays)
    evaluated = runner.invoke(app, ["evaluate", cube, "--world", "paper", "--trials", "1", "--json"])
    assert evaluated.exit_code == 0, evaluated.output
    assert json.loads(evaluated.output)["overlay"] == "runs/evaluate/paper/box_0.04x0.04x0.04/overlay.png"
    assert runner.invoke(app, ["render", cube, "--out", "r"]).exit_code == 0
    captured = runner.invoke(app, ["label", "--depth", "r/depth.npy", "--camera", "r/camera.json", "--json"])
    assert json.loads(captured.output)["overlay"] == "runs/label/capture/depth/overlay.png"  # a capture: no world
    from grasprefine.cli.common import default_folder
    from grasprefine.sim import SimConfig

    in_pybullet = SimConfig(world="paper", engine="pybullet")
    assert default_folder("evaluate", in_pybullet, "box") == Path("runs/evaluate/paper-pybullet/box")


def test_output_into_a_closed_pipe_ends_quietly_and_is_no_bad_input(tmp_path):
    """As `grasprefine label … | head -1` once the reader has gone: status 1 and no `error:` line (2 means bad
    input)."""
    command = [sys.executable, "-m", "grasprefine", "label", "box:0.04x0.04x0.04", "--out", str(tmp_path)]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    process.stdout.close()  # the reader is gone before anything is written
    _, err = process.communicate(timeout=120)
    assert process.returncode == 1 and b"error:" not in err, err.decode()


@pytest.mark.parametrize("stdout_closed", [True, False])
def test_a_broken_pipe_is_quiet_only_where_it_is_the_output_s(stdout_closed, monkeypatch):
    import grasprefine.cli.common
    import grasprefine.cli.grasps

    def broken(*args, **kwargs):
        raise BrokenPipeError(32, "Broken pipe")

    monkeypatch.setattr(grasprefine.cli.grasps, "make_engine", broken)
    monkeypatch.setattr(grasprefine.cli.common, "stdout_has_no_reader", lambda: stdout_closed)
    result = runner.invoke(app, ["label", "box:0.04x0.04x0.04"])
    if stdout_closed:
        assert result.exit_code == 1 and "error:" not in result.output
    else:  # another pipe (a worker's, a socket): an error like any other
        assert result.exit_code == 2 and result.output.strip() == "error: [Errno 32] Broken pipe"


def test_label_of_a_capture_matches_the_rendered_object(tmp_path):
    """A render's depth as a 16-bit millimetre PNG with its camera.json labels like the object itself, and each
    candidate gets its place in the camera frame: on top of the 3 cm bar, 0.67 m from the camera."""
    import cv2

    bar = "box:0.2x0.03x0.03"
    assert runner.invoke(app, ["render", "--world", "paper", bar, "--out", str(tmp_path / "r")]).exit_code == 0
    depth = np.load(tmp_path / "r" / "depth.npy")
    cv2.imwrite(str(tmp_path / "depth.png"), np.round(depth * 1000).astype(np.uint16))
    captured = runner.invoke(
        app,
        ["label", "--depth", str(tmp_path / "depth.png"), "--camera", str(tmp_path / "r" / "camera.json"), "--json"],
    )
    assert captured.exit_code == 0, captured.output
    rendered = json.loads(
        runner.invoke(app, ["label", "--world", "paper", bar, "--json", "--out", str(tmp_path / "l")]).output
    )
    candidates = json.loads(captured.output)["candidates"]
    assert len(candidates) == len(rendered["candidates"]) > 0
    for seen, exact in zip(candidates, rendered["candidates"], strict=True):
        assert np.allclose(seen["rect"], exact["rect"], atol=1.0)  # millimetre rounding of the PNG
        assert seen["camera"]["centre_m"][2] == pytest.approx(0.67, abs=0.002)
        assert abs(seen["camera"]["closing_axis"][1]) > 0.99  # across the bar: along image rows


def test_label_needs_an_object_or_a_whole_capture(tmp_path):
    for args in ([], ["box:0.04x0.04x0.04", "--depth", "d.png"], ["--depth", "d.png"]):
        result = runner.invoke(app, ["label", *args])
        assert result.exit_code == 2 and result.output.startswith("error: give either OBJECT"), result.output


def test_label_overlay_is_magnified_around_the_object(tmp_path):
    import cv2

    result = runner.invoke(app, ["label", "box:0.04x0.04x0.04", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    overlay = cv2.imread(str(tmp_path / "overlay.png"))
    # The 4 cm cube is ≈ 35 px wide in the 640×480 frame; the overlay is its neighbourhood, magnified.
    assert overlay.shape[0] >= 480 and overlay.shape[1] < 2 * overlay.shape[0]
    object_share = (np.abs(overlay.astype(int) - overlay[0, 0].astype(int)).sum(axis=2) > 30).mean()
    assert object_share > 0.05


@pytest.mark.skipif(not DEXNET_KIT.is_dir(), reason="no offline copy of the Dex-Net KIT meshes")
def test_dataset_fetch_from_an_offline_copy_checks_every_file(tmp_path):
    result = runner.invoke(app, ["dataset", "fetch", "dexnet_kit", "--from", str(DEXNET_KIT), "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    files = DATASETS["dexnet_kit"].files
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(files)
    again = fetch("dexnet_kit", tmp_path, source=DEXNET_KIT)
    assert (again.fetched, again.present) == (0, len(files))


@pytest.mark.skipif(not DEXNET_KIT.is_dir(), reason="no offline copy of the Dex-Net KIT meshes")
def test_dataset_download_path_checks_checksums(tmp_path):
    mirror = tmp_path / "mirror"
    fetch("dexnet_kit", mirror, source=DEXNET_KIT)
    result = fetch("dexnet_kit", tmp_path / "downloaded", base_url=mirror.as_uri())
    assert result.fetched == len(DATASETS["dexnet_kit"].files) and result.source == mirror.as_uri()
    victim = sorted(mirror.iterdir())[0]
    victim.write_text("tampered\n")
    with pytest.raises(DatasetError, match=f"{victim.name}: SHA-256"):
        fetch("dexnet_kit", tmp_path / "again", base_url=mirror.as_uri())
    assert not (tmp_path / "again" / victim.name).exists()


def test_world_option_sets_materials_and_the_sensed_depth(tmp_path):
    cube = "box:0.04x0.04x0.04"
    paper = json.loads(
        runner.invoke(app, ["render", "--world", "paper", cube, "--out", str(tmp_path / "i"), "--json"]).output
    )
    realistic = runner.invoke(app, ["render", cube, "--out", str(tmp_path / "r"), "--world", "realistic", "--json"])
    assert realistic.exit_code == 0, realistic.output
    realistic = json.loads(realistic.output)
    assert (paper["material"]["world"], paper["material"]["friction"]) == ("paper", 1.0)
    assert paper["material"]["mass_kg"] == pytest.approx(500.0 * 0.04**3)
    assert (realistic["material"]["world"], realistic["material"]["friction"]) == ("realistic", 0.5)
    assert realistic["material"]["mass_kg"] == pytest.approx(1000.0 * 0.04**3)
    assert "sensed_depth" not in paper["files"]
    exact, sensed = np.load(realistic["files"]["depth"]), np.load(realistic["files"]["sensed_depth"])
    assert np.isnan(sensed).any() and np.nanmax(np.abs(sensed - exact)) > 0.001  # missing pixels and noise
    grasp = ["grasp", cube, "--rect", "320", "240", "0", "70", "--json", "--world", "realistic"]
    assert json.loads(runner.invoke(app, grasp).output)["material"]["friction"] == 0.5
    bad = runner.invoke(app, ["evaluate", cube, "--world", "bogus"])
    assert bad.exit_code == 2 and bad.output.strip() == "error: --world 'bogus': choose one of paper, realistic"


def test_commands_simulate_in_the_realistic_world_judged_by_robust_success_unless_told(tmp_path):
    cube = "box:0.04x0.04x0.04"
    evaluated = runner.invoke(app, ["evaluate", cube, "--trials", "1", "--threads", "1", "--out", str(tmp_path)])
    assert evaluated.exit_code == 0, evaluated.output
    assert evaluated.output.startswith(f"{cube} (realistic world, robust objective): graspable")
    assert "robust 35/35 samples, p 1.00" in evaluated.output  # every candidate's sequential estimate
    grasp = ["grasp", cube, "--rect", "320", "240", "0", "70", "--trials", "1", "--json"]
    default = json.loads(runner.invoke(app, grasp).output)
    assert default["world"] == "realistic" and default["robust"]["samples"] >= 10
    assert "robust" not in json.loads(runner.invoke(app, [*grasp, "--robust", "0"]).output)
    paper = json.loads(runner.invoke(app, [*grasp, "--world", "paper"]).output)
    assert paper["world"] == "paper" and "robust" not in paper
    # An objective asked for is kept in either world.
    asked = runner.invoke(app, ["evaluate", cube, "--trials", "1", "--objective", "paper", "--out", str(tmp_path)])
    assert asked.output.startswith(f"{cube} (realistic world, paper objective): graspable"), asked.output
    rendered = runner.invoke(app, ["render", cube, "--out", str(tmp_path / "render")])
    assert rendered.output.startswith(f"{cube} (realistic world): settled in "), rendered.output
    labelled = runner.invoke(app, ["label", cube, "--out", str(tmp_path / "label")])
    assert labelled.output.startswith(f"{cube} (realistic world, sensed depth): "), labelled.output
    in_paper = runner.invoke(app, ["label", cube, "--world", "paper", "--out", str(tmp_path / "label"), "--json"])
    assert json.loads(in_paper.stdout)["world"] == "paper"


def test_evaluate_under_robust_marks_and_colours_each_candidate_by_its_robust_verdict(tmp_path):
    """urdfs:22: every candidate holds in its 3 trials, two of them fall short of robust success."""
    from PIL import Image

    from grasprefine.viz import VERDICT_COLOURS

    result = runner.invoke(app, ["evaluate", "urdfs:22", "--threads", "1", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    rows = [line for line in result.output.splitlines() if " samples, p " in line]
    assert rows and all(line[-1] in "✓✗" for line in rows), result.output  # the objective's verdict, each
    verdicts = [line.endswith("✓") for line in rows]
    assert all("score" in line and "✓  robust" in line for line in rows)  # held in all 3 trials
    assert verdicts.count(False) == 2 and verdicts.count(True) == len(rows) - 2, result.output
    for line, verdict in zip(rows, verdicts, strict=True):
        p = float(line.split(" p ")[1].split()[0])
        assert (p >= 0.9) == verdict, line
    pixels = np.asarray(Image.open(tmp_path / "overlay.png").convert("RGB")).reshape(-1, 3)
    drawn = {
        colour: bool((pixels == colour).all(axis=1).any()) for colour in (VERDICT_COLOURS[True], VERDICT_COLOURS[False])
    }
    assert all(drawn.values()), drawn  # failures in red, though their trials' outcomes were all lifted_stable


def test_labeller_sees_the_sensed_depth_under_realistic():
    from grasprefine.evaluation import label_simulator_image
    from grasprefine.sim import GraspSimulator, SimConfig

    sim = GraspSimulator("box:0.2x0.03x0.03", SimConfig(world="realistic"))
    first, again, other = (label_simulator_image(sim, seed=s) for s in (0, 0, 1))
    assert first.candidates and [c.rect for c in first.candidates] == [c.rect for c in again.candidates]
    assert np.array_equal(sim.sensed_depth(0), sim.sensed_depth(0), equal_nan=True)
    assert not np.array_equal(sim.sensed_depth(0), sim.sensed_depth(1), equal_nan=True)
    assert other.candidates  # another noise draw still gives candidates


FALLBACK_OBJECT = "urdfs:36"
"""An object on which the published checks find no near-antipodal contact pair: no candidate without the fallback."""


def test_label_fallback_lists_fallback_candidates_where_the_published_checks_find_none(tmp_path):
    strict = json.loads(
        runner.invoke(app, ["label", "--world", "paper", FALLBACK_OBJECT, "--json", "--out", str(tmp_path)]).output
    )
    assert strict["candidates"] == [] and "no near-antipodal contact pair" in strict["reason"]
    result = runner.invoke(
        app, ["label", "--world", "paper", FALLBACK_OBJECT, "--fallback", "--json", "--out", str(tmp_path)]
    )
    assert result.exit_code == 0, result.output
    payload = json.loads(result.output)
    assert 1 <= len(payload["candidates"]) <= 10 and payload["reason"] == strict["reason"]
    assert {c["provenance"] for c in payload["candidates"]} == {"fallback"}
    # The same on the object's capture files: the fallback works from a depth image alone.
    assert (
        runner.invoke(
            app, ["render", "--world", "paper", FALLBACK_OBJECT, "--out", str(tmp_path / "capture")]
        ).exit_code
        == 0
    )
    files = tmp_path / "capture"
    capture = ["--depth", str(files / "depth.npy"), "--camera", str(files / "camera.json")]
    from_files = json.loads(runner.invoke(app, ["label", *capture, "--fallback", "--json"]).output)
    assert [c["rect"] for c in from_files["candidates"]] == [c["rect"] for c in payload["candidates"]]
    assert all("camera" in c for c in from_files["candidates"])


def test_evaluate_fallback_tries_every_fallback_candidate(tmp_path):
    args = [
        "evaluate",
        "--world",
        "paper",
        FALLBACK_OBJECT,
        "--fallback",
        "--json",
        "--threads",
        "1",
        "--out",
        str(tmp_path),
    ]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    payload = json.loads(result.output)
    assert payload["candidates"] and payload["reason"].startswith("fallback candidates only")
    assert all(c["provenance"] == "fallback" and len(c["outcomes"]) == 3 for c in payload["candidates"])
    assert payload["class"] in {"graspable", "ungraspable_geometry"}


def test_run_fallback_is_a_saved_setting(tmp_path):
    args = ["run", "--out", str(tmp_path), "--objects", "1", "--refiners", "random", "--budget", "6", "--workers", "1"]
    args += ["--world", "paper"]
    result = runner.invoke(app, [*args, "--fallback", "--json"])
    assert result.exit_code in {0, 1}, result.output
    assert json.loads((tmp_path / "config.json").read_text())["labeler"]["fallback"] is True
    refused = runner.invoke(app, [*args, "--no-fallback"])
    assert refused.exit_code == 2 and "other settings" in refused.output


def test_run_judge_every_candidate_is_a_saved_setting(tmp_path):
    args = ["run", "--out", str(tmp_path), "--objects", "1", "--refiners", "random", "--budget", "6", "--workers", "1"]
    args += ["--world", "paper"]
    result = runner.invoke(app, [*args, "--judge-every-candidate", "--json"])
    assert result.exit_code in {0, 1}, result.output
    assert json.loads((tmp_path / "config.json").read_text())["judge_every_candidate"] is True
    refused = runner.invoke(app, [*args, "--judge-until-success"])
    assert refused.exit_code == 2 and "judge_every_candidate" in refused.output


def test_version_loads_no_command_and_none_of_their_libraries():
    code = (
        "import sys\n"
        "from grasprefine.cli import main\n"
        "sys.argv = ['grasprefine', '--version']\n"
        "try:\n    main()\nexcept SystemExit as end:\n    assert not end.code, end.code\n"
        "heavy = ('mujoco', 'torch', 'grasprefine.pipeline', 'grasprefine.sim', 'grasprefine.cli.common')\n"
        "print(sorted(m for m in sys.modules if m.startswith(heavy)))\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60)
    version, loaded = result.stdout.splitlines()
    assert version.startswith("grasprefine ") and "mujoco " in version and loaded == "[]"


def test_urdfs_range_names_the_objects_or_refuses_the_text():
    assert urdfs_range("3:5") == ["urdfs:3", "urdfs:4"] and urdfs_range("") == []
    assert urdfs_range(f"0:{URDF_COUNT}")[-1] == f"urdfs:{URDF_COUNT - 1}"
    for text in ("5:3", "4:4", "abc", "3", "1:2:3", "-1:4", f"0:{URDF_COUNT + 1}", "²:5", " 1:2"):
        with pytest.raises(ValueError, match=rf"^{re.escape(repr(text))}: expected FIRST:STOP with 0 ≤ FIRST < STOP"):
            urdfs_range(text)
    result = runner.invoke(app, ["dataset", "grasps", "--out", "unused", "--urdfs", "5:3"])
    assert result.exit_code == 2
    assert result.output == f"error: --urdfs '5:3': expected FIRST:STOP with 0 ≤ FIRST < STOP ≤ {URDF_COUNT}\n"
