"""Recorded results a user relies on (``tests/golden/*.json``, compared within stated tolerances) and exact replay of
the same seed on one machine."""

from __future__ import annotations

import json

import pytest
from golden import CASES, TOLERANCES, differences, load

from grasprefine.evaluation import evaluate_object
from grasprefine.sim import GraspSimulator
from grasprefine.types import GraspRect


@pytest.mark.parametrize("name", sorted(CASES))
def test_results_match_the_golden_file(name):
    actual = json.loads(json.dumps(CASES[name]()))  # as it would be written
    assert differences(actual, load(name)) == []


def test_golden_cases_cover_outcomes_classes_and_counts():
    # What the files pin exactly: a failed grasp's outcomes, a class whose candidates end in three outcomes (one
    # candidate in two), the realistic world's candidates, and a robust estimate's sample count and decision.
    failed, robust = load("grasp_urdfs22"), load("robust_bar")
    assert not failed["success"] and {t["outcome"] for t in failed["trials"]} == {"no_lift"}
    for name in ("evaluation_urdfs22", "evaluation_realistic_urdfs22"):
        evaluation = load(name)
        assert evaluation["class"] == "graspable" and len(evaluation["candidates"]) >= 5
    outcomes = [set(c["outcomes"]) for c in load("evaluation_urdfs22")["candidates"]]
    assert set().union(*outcomes) == {"no_lift", "lifted_rotated", "lifted_stable"} and max(map(len, outcomes)) == 2
    assert robust["decision"] == "accept" and robust["samples"] == len(robust["outcomes"]) >= 35


GOLDEN = {"score": -0.5, "outcomes": ["no_lift", "lifted_stable"], "rect": [320.0, 240.0, 90.0, 50.0], "n": 3}


@pytest.mark.parametrize(
    ("change", "found"),
    [
        ({}, []),
        ({"score": -0.5 + 1e-9}, []),  # last-digit drift of another physics build
        ({"score": -0.5 + 0.9 * TOLERANCES["score"]}, []),
        ({"score": -0.5 + 2 * TOLERANCES["score"]}, [".score"]),
        ({"rect": [320.01, 240.0, 90.0, 50.0]}, []),
        ({"rect": [320.5, 240.0, 90.0, 50.0]}, [".rect[0]"]),
        ({"outcomes": ["no_lift", "lifted_rotated"]}, [".outcomes[1]"]),
        ({"outcomes": ["no_lift"]}, [".outcomes"]),
        ({"n": 4}, [".n"]),  # counts are exact
        ({"n": 3.0}, [".n"]),
        ({"extra": 1}, ["."]),
    ],
)
def test_golden_comparison_tolerates_drift_but_not_a_change(change, found):
    lines = differences(GOLDEN | change, GOLDEN)
    assert [line.split(":")[0] for line in lines] == found


def test_a_grasp_replays_bit_for_bit_on_this_machine():
    rect = GraspRect(309.3, 224.3, 14.0, 39.2)
    first = GraspSimulator("urdfs:22").evaluate(rect, trials=3, seed=0)
    again = GraspSimulator("urdfs:22").evaluate(rect, trials=3, seed=0)
    assert json.dumps(first.to_dict()) == json.dumps(again.to_dict())


def test_a_grasp_replays_bit_for_bit_in_fresh_processes_whatever_their_hash_seed():
    import os
    import subprocess
    import sys

    command = [sys.executable, "-m", "grasprefine", "grasp", "urdfs:22", "--rect", "309.3", "224.3", "14.0", "39.2"]
    command += ["--world", "paper"]
    outputs = {
        subprocess.run(
            [*command, "--json"], capture_output=True, text=True, check=True, env=os.environ | {"PYTHONHASHSEED": seed}
        ).stdout
        for seed in ("0", "1")
    }
    assert len(outputs) == 1 and json.loads(outputs.pop())["trials"]


def test_candidate_evaluation_replays_bit_for_bit_on_this_machine():
    def payload() -> str:
        evaluation, _, _ = evaluate_object("urdfs:22", workers=1)
        result = evaluation.to_dict()
        result.pop("seconds")
        return json.dumps(result)

    assert payload() == payload()
