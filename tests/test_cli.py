"""The command line: render, grasp (JSON and text), excluded objects, errors, demo."""

from __future__ import annotations

import json

import numpy as np
from typer.testing import CliRunner

from grasprefine.cli import app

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
    result = runner.invoke(app, ["grasp", "box:0.04x0.04x0.04", "--rect", "320", "240", "0", "70", "--json"])
    assert result.exit_code == 0, result.output
    payload = json.loads(result.output)
    assert payload["object"] == "box:0.04x0.04x0.04"
    assert payload["rect"] == [320.0, 240.0, 0.0, 70.0]
    assert payload["success"] is True and len(payload["trials"]) == 3
    assert {"success", "outcome", "rotation_deg", "score", "lift_m", "final_opening_m"} <= set(payload["trials"][0])


def test_grasp_accepts_negative_angles_and_trials_option():
    result = runner.invoke(app, ["grasp", "box:0.04x0.04x0.04", "--rect", "320", "240", "-30", "80", "--trials", "2"])
    assert result.exit_code == 0, result.output
    assert "trial 1" in result.output and "trial 2" not in result.output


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
    result = runner.invoke(app, ["demo", "--out", str(tmp_path), "--objects", "2", "--budget", "30"])
    assert result.exit_code == 0, result.output
    assert "report:" in result.output and "success rate" in result.output
    assert (tmp_path / "report.html").is_file() and (tmp_path / "results.sqlite").is_file()
