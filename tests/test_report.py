"""The report's robustness and transfer sections: every cell counts what its header says, rates show their
denominators, missing results are counted and named, and an unchecked section names the command that fills it.

The run is written directly into a results database (no simulation), so every number is known.
"""

from __future__ import annotations

import dataclasses
import json

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from grasprefine.cli import app
from grasprefine.evaluation import ObjectClass
from grasprefine.pipeline import RunConfig
from grasprefine.report import RunSummary, write_report
from grasprefine.report.summary import Table
from grasprefine.stats import wilson_interval
from grasprefine.store import (
    CandidateRow,
    ObjectRecord,
    RefinementErrorRow,
    RefinementRow,
    ResultStore,
    RobustnessRow,
    TransferRow,
    rect_columns,
)
from grasprefine.types import GraspRect

START, BEST = GraspRect(300, 200, 0, 40), GraspRect(302, 201, 5, 42)


def _refinement(name: str, refiner: str, verified: bool) -> RefinementRow:
    return RefinementRow(
        object=name,
        refiner=refiner,
        **rect_columns(START, "start_"),
        **rect_columns(BEST, "best_"),
        start_score=-1.0,
        best_score=0.9,
        solved=verified,
        verified_success=verified,
        verified_score=0.9,
        trials_used=30,
        trials_to_first_success=12 if verified else None,
        evaluations=10,
        cache_hits=0,
        wall_s=1.0,
        episode_rewards=(),
        episode_series={},
        objective="paper",
        centre_trials_used=0,
    )


def _robust(name: str, kind: str, successes: int, samples: int = 10) -> RobustnessRow:
    ci_low, ci_high = wilson_interval(successes, samples)
    return RobustnessRow(name, kind, *START.as_tuple(), samples, successes, successes / samples, ci_low, ci_high, 0)


def _transfer(name: str, refiner: str, grasp: str, mujoco: bool, successes: int) -> TransferRow:
    outcomes = ("lifted_stable",) * successes + ("no_lift",) * (3 - successes)
    return TransferRow(name, refiner, grasp, "pybullet", mujoco, successes, 3, successes == 3, outcomes)


@pytest.fixture
def run_folder(tmp_path):
    """Objects a (cem and dqn refined) and b (cem refined, dqn raised), and c (graspable, not refined)."""
    config = RunConfig(objects=3, refiners=("cem", "dqn"), refine="failed")
    store = ResultStore(tmp_path / "results.sqlite")
    store.set_meta("config", json.dumps(config.to_dict(), sort_keys=True))
    (tmp_path / "config.json").write_text(json.dumps(config.to_dict(), indent=2))
    store.add(
        ObjectRecord(
            "a",
            0,
            ObjectClass.UNGRASPABLE_GEOMETRY,
            refinements=[_refinement("a", "cem", True), _refinement("a", "dqn", True)],
        )
    )
    store.add(
        ObjectRecord(
            "b",
            1,
            ObjectClass.GRASPABLE,
            refinements=[_refinement("b", "cem", False)],
            refinement_errors=[RefinementErrorRow("b", "dqn", "RuntimeError: search diverged")],
        )
    )
    store.add(ObjectRecord("c", 2, ObjectClass.GRASPABLE))
    store.close()
    return tmp_path


def _add(folder, rows) -> None:
    store = ResultStore(folder / "results.sqlite")
    store.put(rows)
    store.close()


def test_a_table_of_records_keeps_each_header_beside_its_value_and_refuses_ragged_rows():
    table = Table.of([{"refiner": "cem", "rescued": "2/4"}, {"refiner": "learned", "rescued": "3/4"}])
    assert table.headers == ["refiner", "rescued"] and table.rows == [["cem", "2/4"], ["learned", "3/4"]]
    assert Table.of([]) == Table([], []) and Table.of([]).markdown() == "" and Table.of([]).html() == ""
    with pytest.raises(ValueError, match=r"a row's columns \['refiner'\] differ from the table's"):
        Table.of([{"refiner": "cem", "rescued": "2/4"}, {"refiner": "learned"}])


def test_the_stage_table_says_where_objects_did_not_record_the_objectives_judging(run_folder):
    judging = "the objective's judging of the candidates (robust: their estimates)"
    summary = RunSummary.read(run_folder)
    assert summary.objective == "paper"
    assert dict(summary.stage_table().rows)[judging] == "none: the paper objective judges by the trials alone"
    robust = dataclasses.replace(summary, config=dataclasses.replace(summary.config, objective="robust", budget=1000))
    assert dict(robust.stage_table().rows)[judging] == "not recorded: a run older than schema version 6"
    timed = [dataclasses.replace(o, seconds_trials=1.0, seconds_judge=10.0) for o in summary.objects]
    resumed = [*timed[:-1], dataclasses.replace(timed[-1], seconds_judge=None)]  # one object from before the upgrade
    assert dict(dataclasses.replace(summary, objects=timed).stage_table().rows)[judging] == 10.0 * len(timed)
    assert dict(dataclasses.replace(summary, objects=resumed).stage_table().rows)[judging] == (
        f"{10 * (len(timed) - 1)} (1 object from before schema version 6 not timed)"
    )


def test_unchecked_sections_name_the_command_that_fills_them(run_folder):
    markdown = write_report(run_folder)[0].read_text()
    assert "Not checked (2 refined objects): `grasprefine robustness RUN_DIR` fills this section." in markdown
    assert "Not checked (2 refined objects): `grasprefine transfer RUN_DIR [--to pybullet|ur5]` fills it." in markdown
    assert "Objective `paper`" in markdown


def test_the_first_screen_names_the_world_counts_objects_once_and_gives_each_refiners_rescues(run_folder):
    markdown = write_report(run_folder)[0].read_text()
    assert markdown.splitlines()[0] == "# grasprefine report: world `paper`, objective `paper`"
    summary = RunSummary.read(run_folder)
    assert summary.objects_table().rows == [
        ["objects in the run", 3],
        ["excluded: wider than the gripper opens", 0],
        ["errors: could not be loaded or simulated (see Errors)", 0],
        ["no candidates from the labeller", 0],
        ["graspable by geometry: some candidate succeeded", 2],
        ["ungraspable by geometry: candidates, none succeeded (the refiners' task)", 1],
    ]
    rescued = summary.rescue_table()
    # refiner, rescued / ungraspable, verified / all refined, errors, median trials, robust, transfer
    assert rescued.rows == [
        ["cem", "1/1 = 100 % [21, 100]", "1/2 = 50 % [9, 91]", 0, 30.0, "not checked", "not checked"],
        ["dqn", "1/1 = 100 % [21, 100]", "1/2 = 50 % [9, 91]", 1, 30.0, "not checked", "not checked"],
    ]
    html = (run_folder / "report.html").read_text()
    assert html.index("Objects") < html.index("What the refiners rescued") < html.index("Refiners at equal budget")
    assert html.count("objects in the run") == 1
    title = html.split("<title>")[1].split("</title>")[0]  # a browser tab shows it as it is: no markdown
    assert title == f"grasprefine report: world {summary.config.sim.world}, objective {summary.objective}"


def test_robustness_tables_count_every_grasp_and_every_missing_one(run_folder):
    _add(
        run_folder,
        [
            _robust("a", "start", 1),
            _robust("a", "geometric", 9),
            _robust("a", "refined:cem", 10),
            _robust("a", "refined:dqn", 6),
            _robust("b", "start", 0),
            _robust("b", "geometric", 8),
        ],
    )
    summary = RunSummary.read(run_folder)
    table = summary.robustness_table()
    assert table.headers == [
        "object",
        "start (failed candidate): successes / perturbed executions = p [95 % CI]",
        "best geometric candidate: successes / perturbed executions = p [95 % CI]",
        "cem: successes / perturbed executions = p [95 % CI]",
        "dqn: successes / perturbed executions = p [95 % CI]",
    ]
    assert table.rows == [
        ["a", "1/10 = 10 % [2, 40]", "9/10 = 90 % [60, 98]", "10/10 = 100 % [72, 100]", "6/10 = 60 % [31, 83]"],
        ["b", "0/10 = 0 % [0, 28]", "8/10 = 80 % [49, 94]", "not checked", "refiner raised: no grasp"],
    ]
    per_refiner = summary.robustness_summary_table()
    assert per_refiner.headers[2] == "checked: objects with refined and geometric robust success / refined objects"
    # refiner, refined objects, checked / refined, raised, not checked, median refined, median geometric, +/=/-
    assert per_refiner.rows == [
        ["cem", 2, "1/2", 0, 1, 1.0, 0.9, "1/0/0"],
        ["dqn", 2, "1/2", 1, 0, 0.6, 0.9, "0/0/1"],
    ]
    cem_row = summary.rescue_table().rows[0]
    assert cem_row[0] == "cem" and cem_row[5] == "1.00 vs 0.90 (1 object)"
    markdown = write_report(run_folder)[0].read_text()
    assert "| b | 0/10 = 0 % [0, 28] | 8/10 = 80 % [49, 94] | not checked | refiner raised: no grasp |" in markdown
    assert "| dqn | 2 | 1/2 | 1 | 0 | 0.6 | 0.9 | 0/0/1 |" in markdown
    assert "same 10 samples of the uncertainty model (seed 0" in markdown
    assert summary.to_dict()["robustness_refiners"][0]["refiner"] == "cem"


def test_transfer_table_gives_the_rate_over_verified_grasps_and_counts_the_rest(run_folder):
    _add(
        run_folder,
        [
            _transfer("a", "cem", "start", False, 1),
            _transfer("a", "cem", "refined", True, 3),
            _transfer("a", "dqn", "start", False, 1),
            _transfer("a", "dqn", "refined", True, 2),
            _transfer("b", "cem", "start", False, 3),
            _transfer("b", "cem", "refined", False, 3),
        ],
    )
    table = RunSummary.read(run_folder).transfer_table()
    assert table.headers[2] == (
        "transfer rate: verified refined grasps holding (all trials) / verified in MuJoCo [95 % CI]"
    )
    # refiner, model, rate over verified, unverified held / unverified, starts failing / starts, not checked, raised
    assert table.rows == [
        ["cem", "pybullet", "1/1 = 100 % [21, 100]", "1/1", "1/2", 0, 0],
        ["dqn", "pybullet", "0/1 = 0 % [0, 79]", "0/0", "1/1", 0, 1],
    ]
    assert [row[-1] for row in RunSummary.read(run_folder).rescue_table().rows] == [
        "1/1 = 100 % [21, 100]",
        "0/1 = 0 % [0, 79]",
    ]
    markdown = write_report(run_folder)[0].read_text()
    assert "| dqn | pybullet | 0/1 = 0 % [0, 79] | 0/0 | 1/1 | 0 | 1 |" in markdown
    assert "refined grasps verified in MuJoCo that hold / refined grasps verified in MuJoCo" in markdown


def test_report_compares_runs_per_refiner_with_denominators(run_folder, tmp_path_factory):
    other = tmp_path_factory.mktemp("other")
    (other / "results.sqlite").write_bytes((run_folder / "results.sqlite").read_bytes())
    (other / "config.json").write_bytes((run_folder / "config.json").read_bytes())
    _add(other, [_robust("a", "geometric", 9), _robust("a", "refined:cem", 10)])
    _add(other, [_transfer("a", "cem", "refined", True, 3)])
    result = CliRunner().invoke(app, ["report", str(run_folder), "--compare", str(other)])
    assert result.exit_code == 0, result.output
    markdown = (run_folder / "report.md").read_text()
    assert "## Runs compared" in markdown
    assert "| objects with refined and geometric robust success / refined objects |" in markdown
    assert f"| {run_folder} | paper | cem | 1/2 | 0/2 | not checked | not checked | not checked |" in markdown
    assert f"| {other} | paper | cem | 1/2 | 1/2 | 1 | 0.9 | pybullet: 1/1 = 100 % [21, 100] |" in markdown
    assert f"| {other} | paper | dqn | 1/2 | 0/2 | not checked | not checked | pybullet: 0/0 |" in markdown
    missing = CliRunner().invoke(app, ["report", str(run_folder), "--compare", str(tmp_path_factory.mktemp("empty"))])
    assert missing.exit_code == 2 and "not a run folder" in missing.output


def test_objects_labelled_by_the_fallback_are_counted_apart():
    """The paper's "no candidates" class stays visible when the fallback proposed the candidates that were tried."""
    from grasprefine.evaluation import evaluate_object
    from grasprefine.labeling import LabelerConfig
    from grasprefine.report.summary import fallback_only

    strict, _, _ = evaluate_object("urdfs:36", labeler_config=LabelerConfig())
    rescued, _, _ = evaluate_object("urdfs:36", labeler_config=LabelerConfig(fallback=True))
    assert strict.object_class is ObjectClass.NO_CANDIDATES
    assert rescued.candidates and rescued.reason.startswith("fallback candidates only")

    def row(name: str, idx: int, provenance: str) -> CandidateRow:
        features = {"provenance": provenance}
        return CandidateRow(name, idx, *START.as_tuple(), features, False, -1.0, None, None, None, None)

    rows = [row("a", 0, "fallback"), row("a", 1, "fallback"), row("b", 0, "strict"), row("c", 0, "strict")]
    assert fallback_only([*rows, row("c", 1, "fallback")]) == {"a"}


def test_the_views_of_one_objects_grasps_show_the_same_part_of_its_image_at_the_same_scale(tmp_path):
    rows, cols = np.mgrid[0:480, 0:640]
    gradient = np.dstack([cols % 256, rows % 256, (cols // 256) * 100]).astype(np.uint8)  # a pixel names its place
    png = cv2.imencode(".png", gradient)[1].tobytes()
    config = RunConfig(objects=3, refiners=("cem", "dqn"), refine="failed")
    store = ResultStore(tmp_path / "results.sqlite")
    store.set_meta("config", json.dumps(config.to_dict(), sort_keys=True))
    (tmp_path / "config.json").write_text(json.dumps(config.to_dict(), indent=2))
    far = dataclasses.replace(_refinement("a", "dqn", False), **rect_columns(GraspRect(420, 300, 40, 60), "best_"))
    store.add(
        ObjectRecord(
            "a", 0, ObjectClass.UNGRASPABLE_GEOMETRY, image_png=png, refinements=[_refinement("a", "cem", True), far]
        )
    )
    store.add(ObjectRecord("b", 1, ObjectClass.GRASPABLE, image_png=png, refinements=[_refinement("b", "cem", True)]))
    store.add(ObjectRecord("c", 2, ObjectClass.GRASPABLE, refinements=[_refinement("c", "cem", True)]))  # no image
    store.close()
    markdown = write_report(tmp_path)[0].read_text()
    views = {}
    for line in markdown.splitlines():
        if line.startswith("![") and " · " in line:
            caption, file = line[2:].split("](")
            image = cv2.imread(str(tmp_path / file.rstrip(")")))
            views[tuple(caption.split(" · ")[:2])] = (image.shape, image[0, 0].tolist())
    assert set(views) == {("a", "cem"), ("a", "dqn"), ("b", "cem")}
    assert views["a", "cem"] == views["a", "dqn"]  # the same size, from the same corner of the image
    assert views["b", "cem"] != views["a", "cem"]  # b's view holds only its own grasps: a smaller part
