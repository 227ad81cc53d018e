"""The experiment pipeline: an end-to-end run, resume after SIGKILL, local vs Ray, broken meshes, config."""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import os
import re
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import pytest
import trimesh
from typer.testing import CliRunner

from grasprefine.cli import app
from grasprefine.evaluation import Judging, ObjectClass, ObjectEvaluation, drawn_order
from grasprefine.objectives import RobustConfig
from grasprefine.pipeline import RunConfig, RunFolderError, dataset_objects, load_config, open_run, run_experiment
from grasprefine.pipeline.executors import LocalExecutor
from grasprefine.pipeline.folder import RESULTS_FILE
from grasprefine.pipeline.run import PHYSICS_KEY
from grasprefine.pipeline.tasks import START_DRAW, object_rng, process_object, refine_start, start_candidate
from grasprefine.report import RunSummary, wilson_interval, write_report
from grasprefine.sim import make_engine
from grasprefine.store import ObjectRow, RefinementErrorRow, RefinementRow, ResultStore
from grasprefine.types import GraspRefineError

SMALL = {"objects": 3, "refiners": ("dqn", "cem"), "refine": "failed", "budget": 60}
CHEAP = RobustConfig(max_samples=30)
"""Robust settings whose estimate and confirmation fit SMALL's budget (2 × 30 samples)."""


def _content(run_dir: Path) -> dict:
    store = ResultStore(run_dir / "results.sqlite")
    try:
        return store.content()
    finally:
        store.close()


def test_small_run_end_to_end(tmp_path):
    config = RunConfig(**SMALL)
    run_experiment(config, tmp_path, workers=1, echo=lambda _: None)
    write_report(tmp_path)
    content = _content(tmp_path)
    assert [o["name"] for o in content["objects"]] == dataset_objects(config)
    candidates = content["candidates"]
    assert candidates and len(content["trials"]) == 3 * len(candidates)
    refined = {
        o["name"] for o in content["objects"] if any(not c["success"] for c in candidates if c["object"] == o["name"])
    }
    assert {(r["object"], r["refiner"]) for r in content["refinements"]} == {
        (n, r) for n in refined for r in ("dqn", "cem")
    }
    assert len(content["verification_trials"]) == 3 * len(content["refinements"])
    with open_run(tmp_path) as run:
        refinements = run.store.read(RefinementRow)
    assert refinements and all(r.trials_used <= 60 for r in refinements)
    # The DQN trains at least one episode on every object; CEM is not episodic.
    assert all(len(r.episode_rewards) >= 1 for r in refinements if r.refiner == "dqn")
    assert all(r.episode_rewards == () for r in refinements if r.refiner == "cem")
    html = (tmp_path / "report.html").read_text()
    assert "data:image/png;base64," in html and "rescued: verified success / ungraspable by geometry [95 % CI]" in html
    assert (tmp_path / "report.md").is_file() and list((tmp_path / "report_files").glob("*.png"))
    assert (tmp_path / "config.json").is_file()


def test_differing_settings_are_named_top_level_first_and_counted_beyond_three():
    from grasprefine.differences import differing_settings

    kept = {"objective": "paper", "budget": 60, "sim": {"world": "paper", "physics": {"impratio": 10.0}}}
    asked = {"objective": "robust", "budget": 60, "sim": {"world": "realistic", "physics": {"impratio": 100.0}}}
    assert differing_settings(kept, {**asked, "seed": 1}, "in the run") == (
        'objective: "paper" in the run, "robust" asked; seed: unset in the run, 1 asked; '
        'sim.world: "paper" in the run, "realistic" asked; 1 more'
    )
    assert differing_settings(kept, kept, "in the run") == ""


def test_rerun_skips_finished_objects_and_refuses_other_settings(tmp_path):
    config = RunConfig(**{**SMALL, "objects": 2, "refiners": ("cem",)})
    run_experiment(config, tmp_path, workers=1, echo=lambda _: None)
    first = _content(tmp_path)
    messages = []
    run_experiment(config, tmp_path, workers=1, echo=messages.append)
    assert _content(tmp_path) == first and "already stored" in messages[0]
    named = r'other settings \(budget: 60 in the run, 99 asked; refiners: \["cem"\] in the run, \["dqn", "cem"\]'
    with pytest.raises(ValueError, match=named):  # the settings that differ, top-level ones first
        run_experiment(RunConfig(**{**SMALL, "objects": 2, "budget": 99}), tmp_path, workers=1)
    store = ResultStore(tmp_path / RESULTS_FILE)
    store.set_meta(PHYSICS_KEY, "0123456789abcdef")  # as if the world's definition had changed since
    store.close()
    with pytest.raises(ValueError, match="was simulated under other physics \\(simulator digest 0123456789abcdef"):
        run_experiment(config, tmp_path, workers=1, echo=lambda _: None)
    with pytest.raises(ValueError, match="other settings"):  # another objective is another setting
        robust = RunConfig(
            **{
                **SMALL,
                "objects": 2,
                "refiners": ("cem",),
                "objective": "robust",
                "objective_settings": {"robust": CHEAP},
            }
        )
        run_experiment(robust, tmp_path, workers=1)


def _run_command(out: Path) -> list[str]:
    return [
        sys.executable,
        "-m",
        "grasprefine",
        "run",
        "--out",
        str(out),
        "--objects",
        "4",
        "--refiners",
        "cem,dqn",
        "--refine",
        "failed",
        "--budget",
        "60",
        "--workers",
        "1",
        "--world",
        "paper",
    ]


def test_resume_after_sigkill_gives_the_uninterrupted_result(tmp_path):
    reference, killed = tmp_path / "reference", tmp_path / "killed"
    subprocess.run(_run_command(reference), check=True, capture_output=True, timeout=600)
    process = subprocess.Popen(_run_command(killed), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    database = killed / "results.sqlite"
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline:
        if database.exists():
            with sqlite3.connect(database) as db:
                try:
                    if db.execute("SELECT COUNT(*) FROM objects").fetchone()[0] >= 1:
                        break
                except sqlite3.OperationalError:
                    pass
        time.sleep(0.2)
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    partial = _content(killed)
    assert 1 <= len(partial["objects"]) < 4
    subprocess.run(_run_command(killed), check=True, capture_output=True, timeout=600)
    assert _content(killed) == _content(reference)


def test_an_unusable_dataset_is_refused_before_the_run_folder_is_made(tmp_path):
    """So that the command, its ``--dataset`` fixed, runs into the same folder instead of being refused as
    another run's."""
    out = tmp_path / "run"
    with pytest.raises(ValueError, match=f"^dataset '{tmp_path / 'nope'}': neither 'urdfs' nor a folder$"):
        run_experiment(RunConfig(**{**SMALL, "dataset": str(tmp_path / "nope")}), out, workers=1)
    (tmp_path / "empty").mkdir()
    with pytest.raises(GraspRefineError, match="holds no URDF objects"):
        run_experiment(RunConfig(**{**SMALL, "dataset": str(tmp_path / "empty")}), out, workers=1)
    assert not out.exists()


def test_a_run_asking_for_more_objects_than_its_dataset_holds_takes_them_all_and_says_so(tmp_path):
    meshes = tmp_path / "meshes"
    meshes.mkdir()
    trimesh.creation.box((0.04, 0.03, 0.02)).export(meshes / "box.stl")
    said = []
    config = RunConfig(**{**SMALL, "dataset": str(meshes), "objects": 3, "refiners": ("cem",)})
    run_experiment(config, tmp_path / "run", workers=1, echo=lambda _: None, warn=said.append)
    assert said == [f"dataset '{meshes}' holds 1 object(s), fewer than the 3 asked: the run takes them all"]
    assert [o["name"] for o in _content(tmp_path / "run")["objects"]] == [str(meshes / "box.stl")]


@pytest.mark.skipif(
    importlib.util.find_spec("ray") is None, reason="Ray is not installed (pip install 'grasprefine[ray]')"
)
def test_ray_executor_gives_the_same_results_as_local(tmp_path):
    config = RunConfig(**{**SMALL, "objects": 2})
    run_experiment(config, tmp_path / "local", workers=1, echo=lambda _: None)
    run_experiment(config, tmp_path / "ray", workers=2, executor="ray", echo=lambda _: None)
    assert _content(tmp_path / "ray") == _content(tmp_path / "local")


def test_broken_mesh_is_recorded_and_the_run_goes_on(tmp_path):
    meshes = tmp_path / "meshes"
    meshes.mkdir()
    trimesh.creation.box([0.04, 0.04, 0.04]).export(meshes / "cube.stl")
    trimesh.creation.box([0.03, 0.05, 0.02]).export(meshes / "slab.stl")
    (meshes / "broken.obj").write_text("this is not a mesh\n")
    config = RunConfig(dataset=str(meshes), objects=None, refiners=("cem",), budget=30)
    run_experiment(config, tmp_path / "run", workers=1, echo=lambda _: None)
    write_report(tmp_path / "run")
    objects = {Path(o["name"]).name: o for o in _content(tmp_path / "run")["objects"]}
    assert set(objects) == {"broken.obj", "cube.stl", "slab.stl"}
    assert objects["broken.obj"]["class"] == ObjectClass.ERROR and "broken.obj" in objects["broken.obj"]["reason"]
    assert objects["cube.stl"]["class"] == ObjectClass.GRASPABLE
    assert "broken.obj" in (tmp_path / "run" / "report.md").read_text()


def test_the_pipeline_imports_neither_the_report_nor_fidelity():
    """The report and the fidelity checks read finished runs through the pipeline; it never calls up into them."""
    import ast

    import grasprefine.pipeline

    for path in Path(grasprefine.pipeline.__file__).parent.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            else:
                continue
            for name in names:
                assert name.split(".")[:2] not in (["grasprefine", "report"], ["grasprefine", "fidelity"]), (
                    f"{path.name} imports {name}"
                )


def test_config_from_toml_with_overrides(tmp_path):
    path = tmp_path / "run.toml"
    path.write_text(
        'objects = 5\nrefiners = ["cem", "hill"]\n\n[sim.gripper]\ngrip_force = 30.0\n\n[dqn]\ngamma = 0.8\n'
    )
    config = load_config(path, objects=7)
    assert config.objects == 7 and config.refiners == ("cem", "hill")
    assert config.sim.gripper.grip_force == 30.0 and config.refiner_config("dqn").gamma == 0.8
    as_float = tmp_path / "as_float.toml"
    as_float.write_text("[sim.gripper]\ngrip_force = 30.0\n")
    path.write_text("[sim.gripper]\ngrip_force = 30\n")  # an integer in a float setting is that float
    assert load_config(path).sim.digest == load_config(as_float).sim.digest != RunConfig().sim.digest
    with pytest.raises(ValueError, match="unknown refiner"):
        RunConfig(refiners=("dqn", "ppo"))


BAD_SETTINGS = {
    "unknown key": (
        "[sim.gripper]\ngrip_strength = 1\n",
        r"^unknown setting\(s\) sim\.gripper\.grip_strength \(\[sim\.gripper\] takes closing_speed, .*grip_force, ",
    ),
    "refused value": ("[robust]\ntarget_p = 2\n", r"^robust\.target_p must be in \(0, 1\], got 2\.0$"),
    "string for an integer": (
        '[learned]\ntorch_threads = "two"\n',
        r"^learned\.torch_threads must be an integer, got 'two'$",
    ),
    "integer for a bool": ("[robust]\nconfirm = 1\n", r"^robust\.confirm must be true or false, got 1$"),
    "quoted bool": (
        '[robust]\nconfirm = "true"\n',
        r"^robust\.confirm must be true or false, got 'true' \(a string: write it without the quotes\)$",
    ),
    "quoted number": ('[dqn]\ngamma = "0.9"\n', r"^dqn\.gamma must be a number, got '0\.9' \(a string: write it"),
    "bool for an integer": ("budget = true\n", r"^budget must be an integer, got True$"),
    "fraction for an optional integer": ("objects = 300.5\n", r"^objects must be an integer, got 300\.5$"),
    "number for a table": ("robust = 0.9\n", r"^robust must be a table of settings, got 0\.9$"),
    "number for a list": ("[hill]\nrestart_radius = 12\n", r"^hill\.restart_radius must be a list, got 12$"),
    "number in a list of names": ('refiners = ["dqn", 3]\n', r"^refiners\[1\] must be a string, got 3$"),
}


@pytest.mark.parametrize("case", BAD_SETTINGS)
def test_a_bad_setting_is_one_error_naming_it(tmp_path, case):
    text, message = BAD_SETTINGS[case]
    path = tmp_path / "run.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=f"^{re.escape(str(path))}: {message.removeprefix('^')}"):
        load_config(path)  # the file named first: its own settings are refused


def test_an_option_the_config_file_does_not_cause_is_not_blamed_on_it(tmp_path):
    from grasprefine.pipeline import command_config

    path = tmp_path / "run.toml"
    path.write_text("objects = 3\n")
    with pytest.raises(ValueError, match=r"^refiners ppo: unknown refiner\(s\)"):
        load_config(path, refiners=("ppo",))
    path.write_text("trials = 0\n")  # refused too, but not for what the command line gets wrong
    with pytest.raises(ValueError, match=r"^refiners ppo: unknown refiner\(s\)"):
        load_config(path, refiners=("ppo",), trials=3)
    path.write_text("budget = 50\n")  # too small for the robust objective of the command's default world
    with pytest.raises(
        ValueError, match=rf"^{re.escape(str(path))}: budget 50: the robust objective needs at least 100 "
    ):
        command_config(path)
    assert command_config(path, world="paper").budget == 50  # the paper world's objective takes it


def test_wilson_interval():
    assert wilson_interval(0, 0) == (0.0, 0.0)
    low, high = wilson_interval(38, 38)
    assert high == 1.0 and low == pytest.approx(0.908, abs=1e-3)
    low, high = wilson_interval(5, 10)
    assert (low, high) == pytest.approx((0.2366, 0.7634), abs=1e-4)


def test_report_cells_keep_their_digits():
    from grasprefine.report.summary import cell, rate

    assert [cell(v) for v in (196.5, 999.5, 1500.0, 6.0, 1.354, None)] == ["196.5", "999.5", "1,500", "6", "1.35", "–"]
    assert rate(2, 2) == "2/2 = 100 % [34, 100]" and rate(0, 0) == "0/0"


def test_report_command_needs_a_run_folder(tmp_path):
    result = CliRunner().invoke(app, ["report", str(tmp_path)])
    assert result.exit_code == 2 and "not a run folder" in result.output


def test_a_refinement_made_again_from_the_runs_start_and_seeds_is_the_runs_own(small_run):
    with open_run(small_run) as run:
        config, rows = run.config, run.store.read(RefinementRow)
    assert rows and config.refiners == ("cem",)
    row = rows[0]
    again = refine_start(
        make_engine(row.object, config.sim), row.object, row.start, config, config.make_objective(), "cem", 1
    )
    assert dataclasses.replace(RefinementRow.of(again), wall_s=row.wall_s) == row
    other_place = refine_start(
        make_engine(row.object, config.sim), row.object, row.start, config, config.make_objective(), "cem", 2
    )
    assert RefinementRow.of(other_place).best != row.best  # the refiner's seed follows its place in the list


def test_open_run_refuses_a_missing_or_mismatched_configuration(tmp_path, small_run):
    with pytest.raises(RunFolderError, match="no such run folder"):
        open_run(tmp_path / "missing")
    with open_run(small_run) as run:
        # Compared as saved: the run writes its world's impratio out, a fresh config leaves it to the world.
        assert run.config.to_dict() == RunConfig(objects=2, refiners=("cem",), refine="failed", budget=30).to_dict()
        assert run.config.sim.physics.impratio == 10.0 and RunConfig().sim.physics.impratio is None
    ResultStore(tmp_path / "results.sqlite").close()
    with pytest.raises(RunFolderError, match="no saved configuration"):
        open_run(tmp_path)
    store = ResultStore(tmp_path / "results.sqlite")
    store.set_meta("config", '{"objects": 2, "grip_strength": 1}')
    store.close()
    with pytest.raises(RunFolderError, match="grip_strength"):
        open_run(tmp_path)
    store = ResultStore(tmp_path / "results.sqlite")
    store.set_meta("config", '{"objects": 2}')
    store.close()
    (tmp_path / "config.json").write_text('{"objects": 3}')
    with pytest.raises(RunFolderError, match="differs"):
        open_run(tmp_path)


def test_a_failing_refiner_is_recorded_against_itself(tmp_path, monkeypatch):
    from grasprefine.agents import baselines

    def broken(self, session, rng, episode_rewards):
        raise RuntimeError("search diverged")

    monkeypatch.setattr(baselines.CEMRefiner, "search", broken)
    options = ["--objects", "2", "--refiners", "dqn,cem", "--refine", "failed", "--budget", "60", "--workers", "1"]
    options += ["--world", "paper"]
    result = CliRunner().invoke(app, ["run", "--out", str(tmp_path), *options])
    with open_run(tmp_path) as run:
        errors = run.store.read(RefinementErrorRow)
        refinements = run.store.read(RefinementRow)
        objects = run.store.read(ObjectRow)
    assert errors and {e.refiner for e in errors} == {"cem"} and "search diverged" in errors[0].error
    assert {r.refiner for r in refinements} == {"dqn"} and len(refinements) == len(errors)
    assert all(o.object_class is not ObjectClass.ERROR for o in objects)
    summary = RunSummary.read(tmp_path)
    cem = next(row for row in summary.rescue_table().rows if row[0] == "cem")
    # refiner, rescued, verified / all refined, refinement errors, …: errored refinements count as failures
    assert cem[3] == len(errors) and cem[2].startswith(f"0/{len(errors)} ")
    assert result.exit_code == 1, result.output  # the run finished, with errors
    assert result.output.rstrip().endswith(f"errors: 0 object(s) and {len(errors)} refinement(s) errored")
    assert "search diverged" in (tmp_path / "report.md").read_text()


def crash_on_second(position: int, name: str, config: RunConfig):
    """A per-object task whose worker dies hard (SIGSEGV) on the object at position 1."""
    if position == 1:
        os.kill(os.getpid(), signal.SIGSEGV)
    return process_object(position, name, config)


def test_a_crashing_worker_is_recorded_against_its_object_and_the_run_goes_on(tmp_path):
    config = RunConfig(objects=4, refiners=("cem",), budget=30)
    names = dataset_objects(config)
    records = list(LocalExecutor(2, task=crash_on_second).run(list(enumerate(names)), config))
    by_position = {r.position: r for r in records}
    assert sorted(by_position) == [0, 1, 2, 3]
    assert by_position[1].object_class is ObjectClass.ERROR and "worker process died" in by_position[1].reason
    assert all(by_position[p].object_class is not ObjectClass.ERROR for p in (0, 2, 3))


def test_the_start_is_the_first_failure_of_the_drawn_order_where_candidates_were_judged_in_it():
    def judged(*successes: bool | None, seed: int = 0) -> ObjectEvaluation:
        """The evaluation judging in the drawn order of ``lazily`` at ``seed`` stores (the judged, in that order)."""
        judgements = tuple(None if s is None else SimpleNamespace(success=s) for s in successes)
        drawn = drawn_order(len(successes), object_rng(dataclasses.replace(lazily, seed=seed), "urdfs:1", START_DRAW))
        order = tuple(i for i in drawn if judgements[i] is not None)
        return ObjectEvaluation(
            "urdfs:1", ObjectClass.GRASPABLE, "", objective="robust", judgements=judgements, judged_order=order
        )

    lazily = RunConfig(refine="failed", objective="robust", budget=200)
    assert lazily.judging is Judging.UNTIL_SUCCESS_AND_FAILURE
    fully = dataclasses.replace(lazily, judge_every_candidate=True)
    differs = 0
    for seed in range(40):
        evaluation = judged(False, False, True, False, True, seed=seed)
        order = drawn_order(5, object_rng(dataclasses.replace(lazily, seed=seed), "urdfs:1", START_DRAW))
        first = next(i for i in order if i in (0, 1, 3))
        assert start_candidate(evaluation, dataclasses.replace(lazily, seed=seed), "urdfs:1") == first
        old = (0, 1, 3)[int(object_rng(dataclasses.replace(fully, seed=seed), "urdfs:1", START_DRAW).integers(3))]
        assert start_candidate(evaluation, dataclasses.replace(fully, seed=seed), "urdfs:1") == old
        differs += first != old
    assert differs  # the two rules are two different uniform draws
    # Where every candidate failed both rules make the same draw; unjudged candidates are never the start.
    assert start_candidate(judged(False, False, False), lazily, "urdfs:1") == start_candidate(
        judged(False, False, False), dataclasses.replace(lazily, judge_every_candidate=True), "urdfs:1"
    )
    assert start_candidate(judged(True, None, None), lazily, "urdfs:1") is None
    for seed in range(10):
        assert (
            start_candidate(judged(None, False, True, seed=seed), dataclasses.replace(lazily, seed=seed), "urdfs:1")
            == 1
        )


def test_progress_line_gives_the_robust_success_under_the_robust_objective():
    from grasprefine.pipeline.run import summary_line
    from grasprefine.store import CandidateRow, ObjectRecord, TrialRow

    def candidate(p: float | None) -> CandidateRow:
        samples = None if p is None else 20
        return CandidateRow("a", 0, 1, 1, 0, 10, {}, True, 0.9, samples, None if p is None else 18, p, 0.8)

    def trials(candidates: int, per_candidate: int) -> list[TrialRow]:
        return [
            TrialRow("a", c, t, True, "lifted_stable", 0.0, 0.9, 0.1, None)
            for c in range(candidates)
            for t in range(per_candidate)
        ]

    robust = ObjectRecord(
        "a", 0, ObjectClass.GRASPABLE, candidates=[candidate(0.9), candidate(0.55)], trials=trials(2, 3)
    )
    paper = ObjectRecord("a", 0, ObjectClass.GRASPABLE, candidates=[candidate(None)], trials=trials(1, 5))
    assert summary_line(robust) == "a: graspable, 2/2 candidates succeed in all 3 trials, best robust success p = 0.90"
    assert summary_line(paper) == "a: graspable, 1/1 candidates succeed"


def test_a_run_stored_before_a_setting_existed_resumes_with_its_default(tmp_path):
    config = RunConfig(**{**SMALL, "objects": 1, "refiners": ("cem",)})
    run_experiment(config, tmp_path, workers=1, echo=lambda _: None)
    store = ResultStore(tmp_path / "results.sqlite")
    saved = json.loads(store.meta("config"))
    del saved["robust"]["confirm"]  # as an older version wrote it, in both places
    store.set_meta("config", json.dumps(saved, sort_keys=True))
    store.close()
    (tmp_path / "config.json").write_text(json.dumps(saved, indent=2))
    messages = []
    run_experiment(config, tmp_path, workers=1, echo=messages.append)
    assert "already stored" in messages[0]


def test_a_run_records_its_versions_names_them_in_the_report_and_warns_when_resumed_under_others(tmp_path):
    from grasprefine.versions import RESULT_PACKAGES, versions, versions_text

    config = RunConfig(**{**SMALL, "objects": 1, "refiners": ("cem",)})
    run_experiment(config, tmp_path, workers=1, echo=lambda _: None)
    store = ResultStore(tmp_path / "results.sqlite")
    recorded = json.loads(store.meta("versions"))
    assert recorded == versions() and set(RESULT_PACKAGES) < set(recorded)
    markdown, _ = write_report(tmp_path)
    assert f"Library versions when the run started: {versions_text()}." in markdown.read_text()
    store.set_meta("versions", json.dumps(recorded | {"mujoco": "3.3.0"}))  # as if started under another mujoco
    store.close()
    messages, warnings = [], []
    run_experiment(config, tmp_path, workers=1, echo=messages.append, warn=warnings.append)
    assert "already stored" in messages[0] and warnings == [
        f"warning: this run started under other versions (mujoco 3.3.0 → {recorded['mujoco']}); "
        "its stored trials are from those"
    ]
    with open_run(tmp_path) as run:
        assert json.loads(run.store.meta("versions"))["mujoco"] == "3.3.0"  # what it started with stays recorded
